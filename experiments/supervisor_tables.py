"""docs/robustness.md's tables with and without the safety supervisor, from
experiments/supervisor_tables.sh's results.

.venv/bin/python experiments/supervisor_tables.py [docs/results/robustness_supervisor]

For every fault, push and model-error row (ROW_none.json against ROW_default.json, `eval grid
--episodes-json` output): the outcomes (no fall, controlled stop, uncontrolled fall), the
fastest ground impact of the trunk or hips, the thighs and the shanks (max / median over the
episodes in which that part touched, their count in brackets), the supervisor's trips, false
alarms and detection latency (trip time minus the onset: median [min, max]). "a → b" is
without → with the supervisor. Then the clean runs (clean_*_default.json) with their false
alarms, and the latency distribution of the encoder faults.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

DIRECTIONS = {0.0: "forward", 90.0: "lateral (left)", 180.0: "backward"}


def load(path: Path) -> dict | None:
    return json.loads(path.read_text()) if path.is_file() else None


def pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.0f} %"


def impact(s: dict | None) -> str:
    """``max/median (n)`` m/s, or ``none`` when that part never touched."""
    if s is None:
        return "n/a"
    return "none" if not s["n"] else f"{s['max']:.2f}/{s['median']:.2f} ({s['n']})"


def pair(a: str, b: str) -> str:
    return f"{a} → {b}"


def trips(c: dict | None) -> str:
    if c is None:
        return "n/a"
    s = c["supervisor"]
    why = ", ".join(f"{k} {v}" for k, v in sorted(s["reasons"].items()))
    return f"{s['fired']}" + (f" ({why})" if why else "")


def latency(c: dict | None) -> str:
    if c is None or not c["supervisor"]["latencies_ms"]:
        return "-"
    lat = c["supervisor"]["latencies_ms"]
    return f"{c['supervisor']['latency_ms']['median']:g} [{min(lat):g}, {max(lat):g}]"


def stopped_but_fell(res: dict | None, v: float | None = None) -> int:
    """Controlled stops the run's own rule called a fall (a contact while tilted past 30°)."""
    if res is None:
        return 0
    eps = [e for e in res.get("episode_results", []) if v is None or e["cmd_vel"] == v]
    return sum(e["outcome"] == "controlled stop" and e["fell"] for e in eps)


def row(label: list[str], off: dict | None, on: dict | None) -> str:
    """One markdown row of the cells without (``off``) and with (``on``) the supervisor."""
    o0 = off["outcomes"] if off else None
    o1 = on["outcomes"] if on else None

    def rate(o: dict | None, k: str) -> str:
        return "n/a" if o is None else pct(o[k])

    n = {c["episodes"] for c in (off, on) if c}
    imp = [
        pair(impact(off["impacts"][k] if off else None), impact(on["impacts"][k] if on else None))
        for k in ("trunk_hip", "thigh", "shank")
    ]
    cols = [*label, "/".join(str(x) for x in sorted(n)),
            pair(rate(o0, "no fall"), rate(o1, "no fall")), rate(o1, "controlled stop"),
            pair(rate(o0, "uncontrolled fall"), rate(o1, "uncontrolled fall")), *imp,
            trips(on), "n/a" if on is None else str(on["supervisor"]["false_alarms"]),
            latency(on)]  # fmt: skip
    return "| " + " | ".join(cols) + " |"


HEAD = (
    "episodes | no fall | controlled stop | uncontrolled fall | trunk or hip impact (m/s) | "
    "thigh impact (m/s) | shank impact (m/s) | trips | false alarms | detection (ms) |"
)


def fault_label(res: dict) -> str:
    (f,) = res["spec"]["faults"]
    label = f["kind"] + (f"={f['scale']}" if f["kind"] == "torque_limit" else "")
    label += f":{f['joint']}" if f["joint"] else ""
    return f"`{label}`" + (f" for {f['duration']} s" if f["duration"] else "")


def pairs(out: Path, prefix: str) -> list[tuple[str, dict | None, dict | None]]:
    """(row name, without, with) for every row with either file, in name order."""
    names = sorted({p.name.rsplit("_", 1)[0] for p in out.glob(f"{prefix}_*.json")})
    return [(n, load(out / f"{n}_none.json"), load(out / f"{n}_default.json")) for n in names]


def cells(res: dict | None) -> dict[float, dict]:
    return {} if res is None else {c["cmd_vel"]: c for c in res["cells"]}


def tables(out: Path) -> str:
    lines: list[str] = []
    notes: list[str] = []
    faults = pairs(out, "fault")
    if faults:
        lines += ["| fault (from 2.0 s, 1.0 m/s) | " + HEAD,
                  "|---" * (1 + HEAD.count("|")) + "|"]  # fmt: skip
        for _, off, on in faults:
            ref = off or on
            assert ref is not None
            (c0,), (c1,) = (off or {"cells": [None]})["cells"], (on or {"cells": [None]})["cells"]
            lines.append(row([fault_label(ref)], c0, c1))
            if k := stopped_but_fell(on):
                notes.append(f"{fault_label(ref)}: {k} controlled stop(s) the run called a fall")
        lines.append("")
    pushes = pairs(out, "push")
    if pushes:
        lines += ["| push (0.1 s at 2.0 s) | direction | cmd (m/s) | " + HEAD,
                  "|---" * (3 + HEAD.count("|")) + "|"]  # fmt: skip
        for name, off, on in sorted(pushes, key=lambda p: tuple(map(float, p[0].split("_")[1:]))):
            force, deg = name.split("_")[1:3]
            c0, c1 = cells(off), cells(on)
            for v in sorted(set(c0) | set(c1)):
                d = DIRECTIONS.get(float(deg), f"{deg}°")
                lines.append(row([f"{force} N", d, f"{v:g}"], c0.get(v), c1.get(v)))
                if k := stopped_but_fell(on, v):
                    notes.append(f"{force} N {d} at {v:g} m/s: {k} controlled stop(s) the run "
                                 "called a fall")  # fmt: skip
        lines.append("")
    models = pairs(out, "model")
    if models:
        lines += ["| model (1.0 m/s) | " + HEAD, "|---" * (1 + HEAD.count("|")) + "|"]
        for _, off, on in models:
            ref = off or on
            assert ref is not None
            pert = ref["spec"]["perturbation"] or {}
            label = ", ".join(f"{k}={v}" for k, v in pert.items() if v is not None) or "nominal"
            (c0,), (c1,) = (off or {"cells": [None]})["cells"], (on or {"cells": [None]})["cells"]
            lines.append(row([label], c0, c1))
        lines.append("")
    clean = sorted(out.glob("clean_*_default.json"))
    if clean:
        lines += ["| clean run (supervisor default) | height (m) | cmd (m/s) | episodes | no fall "
                  "| trips | false alarms | trunk or hip impact (m/s) | shank impact (m/s) |",
                  "|---" * 9 + "|"]  # fmt: skip
        total = false = 0
        for p in clean:
            res = load(p)
            assert res is not None
            for c in res["cells"]:
                s = c["supervisor"]
                total, false = total + c["episodes"], false + s["false_alarms"]
                lines.append(f"| {p.name.split('_')[1]} | {c['height']:g} | {c['cmd_vel']:g} | "
                             f"{c['episodes']} | {pct(c['outcomes']['no fall'])} | "
                             f"{trips(c)} | {s['false_alarms']} | "
                             f"{impact(c['impacts']['trunk_hip'])} | "
                             f"{impact(c['impacts']['shank'])} |")  # fmt: skip
        lines += ["", f"False alarms on the clean runs: {false} of {total} episodes.", ""]
    encoder = [(off, on) for _, off, on in faults
               if on and on["spec"]["faults"][0]["kind"].startswith("encoder")]  # fmt: skip
    if encoder:
        lines += ["| encoder fault | trips | detection latency (ms): episodes | median | max |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for _, on in encoder:
            (c,) = on["cells"]
            lat = c["supervisor"]["latencies_ms"]
            dist = ", ".join(f"{v:g} ms × {lat.count(v)}" for v in sorted(set(lat))) or "-"
            m = c["supervisor"]["latency_ms"]
            lines.append(f"| {fault_label(on)} | {c['supervisor']['fired']} of {c['episodes']} | "
                         f"{dist} | {m['median'] if m['n'] else '-'} | "
                         f"{m['max'] if m['n'] else '-'} |")  # fmt: skip
        lines.append("")
    lines += notes
    return "\n".join(lines).rstrip() + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="docs/results/robustness_supervisor")
    args = ap.parse_args()
    out = Path(args.out)
    if not out.is_dir() or not any(out.glob("*.json")):
        raise SystemExit(f"no results in {out}")
    print(tables(out), end="")


if __name__ == "__main__":
    main()
