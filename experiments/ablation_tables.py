"""Markdown tables of the equal-budget ablation (experiments/ablation_equal_budget.sh).

.venv/bin/python experiments/ablation_tables.py [docs/results/ablation_523 | ablation_750]
.venv/bin/python experiments/ablation_tables.py DIR DIR_SEED1 ...   (seeds pooled)
.venv/bin/python experiments/ablation_tables.py DIR DIR_SEED1 --presets vi_lat20,pd_lat20

Prints each preset's Fig. 11 grid with 95 % Wilson intervals, the pooled success where the paper
says variable impedance leads (>= 2.4 m/s or >= 8 cm) with a two-proportion z test per latency,
the latency effect (success at 0 ms minus at 20 ms, per law, and the difference of the two with
its normal-approximation interval), Fig. 12 and the flat and course runs. Several folders (one
per training seed, the same evaluation) are pooled: each cell over all seeds' episodes, and the
hard region's success is also given per seed, since the intervals count episodes, not seeds,
and so leave out the seed-to-seed spread.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from _common import hard_region, rate_difference, rate_text, successes, wilson, z_score

PRESETS = (("vi", "20"), ("pd", "20"), ("vi", "0"), ("pd", "0"))  # the tables' column order
NAMES: dict[str, str] = {}  # result name (a1_vi_lat20_it523) -> label, filled from the folder


def discover(out: Path, only: set[str] | None = None) -> list[str]:
    """The presets with a Fig. 11 result in ``out``, one budget each (``_it<iterations>``);
    ``only``: these presets (``vi_lat20``, ...) and no others."""
    for law, lat in PRESETS:
        if only is not None and f"{law}_lat{lat}" not in only:
            continue
        found = sorted(out.glob(f"fig11_a1_{law}_lat{lat}_it*.json"))
        if len(found) > 1:
            raise SystemExit(f"{out}: more than one budget for {law} {lat} ms: {found}")
        if found:
            NAMES[found[0].stem.removeprefix("fig11_")] = f"{law.upper()} {lat} ms"
    return list(NAMES)


def _key(law: str, lat: str) -> str:
    """The result name of a preset."""
    return next((n for n in NAMES if n.startswith(f"a1_{law}_lat{lat}_it")), "")


def cells(path: Path) -> dict:
    return {(c["cmd_vel"], c["height"]): c for c in json.loads(path.read_text())["cells"]}


def pooled_cells(paths: list[Path]) -> dict:
    """The cells of one preset's grids over several seeds (the same evaluation spec): the rates
    from the pooled episode counts, the velocity's mean and (population) std from each seed's
    moments over its non-diverged episodes, as the evaluation computes them for one seed."""
    if len(paths) == 1:
        return cells(paths[0])
    docs = [json.loads(p.read_text()) for p in paths]
    specs = [{k: v for k, v in d["spec"].items() if k != "policy"} for d in docs]
    if any(s != specs[0] for s in specs[1:]):
        raise SystemExit(f"{[str(p) for p in paths]}: not the same evaluation (their specs differ)")
    grids = [{(c["cmd_vel"], c["height"]): c for c in d["cells"]} for d in docs]
    out = {}
    for k in grids[0]:
        cs = [g[k] for g in grids]
        cell = {"cmd_vel": k[0], "height": k[1], "episodes": successes(cs)[1]}
        for rate in ("success_rate", "no_fall_rate", "diverged_rate"):
            ok, n = successes(cs, rate)
            cell[rate] = ok / n
        m = [(c["episodes"] * (1 - c["diverged_rate"]), c["mean_velocity"], c["std_velocity"])
             for c in cs if c["mean_velocity"] is not None]  # fmt: skip
        w = sum(x[0] for x in m)
        mean = sum(x[0] * x[1] for x in m) / w if w else None
        sq = sum(x[0] * (x[2] ** 2 + x[1] ** 2) for x in m) / w if w else None
        cell["mean_velocity"] = mean
        cell["std_velocity"] = None if mean is None else math.sqrt(max(sq - mean**2, 0.0))
        out[k] = cell
    return out


def pooled(grid: dict, keys: list) -> tuple[int, int]:
    """(successes, episodes) over the cells ``keys``."""
    return successes([grid[k] for k in keys])


def z_test(a: tuple[int, int], b: tuple[int, int]) -> str:
    """Two-proportion z test of a's rate against b's."""
    z = z_score(a, b)
    if z is None:
        return "z undefined (both 0 % or both 100 %)"
    return f"z = {z:.2f}, two-sided p = {math.erfc(abs(z) / math.sqrt(2)):.3f}"


def grid_table(fig11: dict, names: list, keys: list) -> None:
    head = " | ".join(f"{NAMES[n]} success [95 %]" for n in names)
    print(f"| cmd (m/s) | height (cm) | {head} |")
    print("| --- | --- |" + " --- |" * len(names))
    for k in keys:
        row = []
        for n in names:
            c = fig11[n][k]
            lo, hi = wilson(c["success_rate"], c["episodes"])
            row.append(f"{c['success_rate']:.0%} [{lo:.0%}, {hi:.0%}]")
        print(f"| {k[0]} | {k[1] * 100:.0f} | " + " | ".join(row) + " |")
    print()


def law_effect(fig11: dict, names: list, keys: list, seeds: dict | None = None) -> None:
    """The hard region's pooled success per preset (and per seed: ``seeds[name]`` holds each
    seed's cells) and VI against PD at each latency."""
    region = [k for k in keys if hard_region(*k)]
    pool = {n: pooled(fig11[n], region) for n in names}
    for n in names:
        ok, total = pool[n]
        each = ""
        if seeds and len(seeds[n]) > 1:
            rates = [pooled(g, region) for g in seeds[n]]
            each = "; per seed " + ", ".join(f"{a / b:.0%}" for a, b in rates)
        print(f"- {NAMES[n]}: >= 2.4 m/s or >= 8 cm ({len(region)} cells): "
              f"{rate_text(ok, total)}{each}")  # fmt: skip
    for lat in ("20", "0"):
        vi, pd = _key("vi", lat), _key("pd", lat)
        if vi in pool and pd in pool:
            print(f"- VI against PD at {lat} ms in that region: {z_test(pool[vi], pool[pd])}")
    print()


def latency_effect(fig11: dict, names: list, keys: list) -> None:
    """Success lost to 20 ms latency, per law, over all cells and over the hard region."""
    region = [k for k in keys if hard_region(*k)]
    for label, ks in (("all 20 cells", keys), (">= 2.4 m/s or >= 8 cm", region)):
        losses = {}
        for law in ("vi", "pd"):
            a, b = _key(law, "0"), _key(law, "20")
            if a in names and b in names:
                pa, pb = pooled(fig11[a], ks), pooled(fig11[b], ks)
                d, var = rate_difference(pa, pb)
                losses[law] = (d, var)
                half = 1.96 * math.sqrt(var)
                print(f"- {label}: {law.upper()} loses {d:+.0%} [{d - half:+.0%}, {d + half:+.0%}] "
                      f"success from 0 to 20 ms ({z_test(pa, pb)})")  # fmt: skip
        if len(losses) == 2:
            d = losses["pd"][0] - losses["vi"][0]
            half = 1.96 * math.sqrt(losses["pd"][1] + losses["vi"][1])
            print(f"- {label}: PD's loss minus VI's = {d:+.0%} [{d - half:+.0%}, {d + half:+.0%}] "
                  "(> 0: variable impedance loses less to latency)")  # fmt: skip
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dirs", nargs="*", type=Path, default=[Path("docs/results/ablation_523")],
                    help="one results folder per training seed (pooled)")  # fmt: skip
    ap.add_argument("--presets", help="comma-separated, e.g. vi_lat20,pd_lat20 (default: all)")
    args = ap.parse_args()
    dirs = args.dirs
    only = None
    if args.presets:
        only = set(args.presets.split(","))
        allowed = {f"{law}_lat{lat}" for law, lat in PRESETS}
        if not only <= allowed:
            ap.error(f"--presets: {', '.join(sorted(only - allowed))} not in {sorted(allowed)}")
    names = discover(dirs[0], only)
    if not names:
        raise SystemExit(f"{dirs[0]}: no Fig. 11 result of {args.presets or 'any preset'}")
    for d in dirs[1:]:
        missing = [n for n in names if not (d / f"fig11_{n}.json").is_file()]
        if missing:
            raise SystemExit(f"{d}: no {', '.join(missing)} (every seed needs every preset; "
                             "--presets picks fewer)")  # fmt: skip
    fig11 = {n: pooled_cells([d / f"fig11_{n}.json" for d in dirs]) for n in names}
    seeds = {n: [cells(d / f"fig11_{n}.json") for d in dirs] for n in names}
    keys = sorted(fig11[names[0]], key=lambda k: (k[1], k[0]))
    grid_table(fig11, names, keys)
    law_effect(fig11, names, keys, seeds)
    latency_effect(fig11, names, keys)
    fig12 = {n: pooled_cells([d / f"fig12_{n}.json" for d in dirs]) for n in names}
    print("| cmd (m/s) | " + " | ".join(f"{NAMES[n]} achieved (no fall)" for n in names) + " |")
    print("| --- |" + " --- |" * len(names))
    for k in sorted(fig12[names[0]]):
        row = [f"{fig12[n][k]['mean_velocity']:.2f} ± {fig12[n][k]['std_velocity']:.2f} "
               f"({fig12[n][k]['no_fall_rate']:.0%})" for n in names]  # fmt: skip
        print(f"| {k[0]} | " + " | ".join(row) + " |")
    print()
    print("| run | " + " | ".join(NAMES[n] for n in names) + " |")
    print("| --- |" + " --- |" * len(names))
    for what in ("flat", "course"):
        for out in dirs:  # one row per seed: single runs are not pooled
            runs = {n: [json.loads(x) for x in (out / f"{what}_{n}.jsonl").read_text().splitlines()]
                    for n in names}  # fmt: skip
            tag = f" ({out.name})" if len(dirs) > 1 else ""
            for i, r in enumerate(runs[names[0]]):
                row = []
                for n in names:
                    d = runs[n][i]
                    end = f"fell at {d['sim_time']:.1f} s" if d["fell"] else "no fall"
                    row.append(f"{d['mean_forward_velocity']:.2f} m/s, {end}")
                print(f"| {what} {r['cmd_vel']} m/s{tag} | " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
