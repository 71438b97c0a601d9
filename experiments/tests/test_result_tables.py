"""The result-table scripts read what the evaluation commands write: experiments/lever_tables.py on
a synthetic docs/results/levers/ with known numbers."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def _run(course: str, v: float, fell: bool = False, t: float = 10.0) -> dict:
    return {"course": course, "cmd_vel": v, "mean_forward_velocity": v - 0.01, "fell": fell,
            "sim_time": t, "finished": not fell, "diverged": False}  # fmt: skip


def _lever(out: Path, name: str, successes: int, v_cmd: list[float], fall: bool) -> None:
    runs = [_run("flat", v) for v in (1.0, 2.0)] + [_run("flat", 2.2, fall, 3.4)]
    runs.append(_run("paper", 2.2))
    (out / f"{name}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in runs))
    cells = [{"cmd_vel": 2.2, "height": 0.06, "success_rate": successes / 20, "episodes": 20}]
    (out / f"{name}_grid.json").write_text(json.dumps({"cells": cells}))
    with open(out / f"{name}_metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["iteration", "sim_seconds", "curriculum_v_cmd", "curriculum_h"])
        for i, v in enumerate(v_cmd):
            w.writerow([i, 43200.0 * (i + 1), v, 0.02])


def test_lever_table_rows(tmp_path):
    _lever(tmp_path, "base", 10, [0.5, 1.0, 1.2], fall=False)
    _lever(tmp_path, "bias_init", 0, [0.2, 0.3, 0.4], fall=True)
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "lever_tables.py"),
                           str(tmp_path)], capture_output=True, text=True, check=True)  # fmt: skip
    header, _, base, lever = proc.stdout.splitlines()
    assert "2.2 m/s, 6 cm" in header
    assert base.startswith("| base |") and "| 50 % [30, 70] |" in base
    assert "| 0.90 m/s, 2.0 cm | 1.00 |" in base  # last-10 mean; day 1 is iteration 1
    assert "2.19, falls at 3.4 s" in lever and "| 0 % [0, 16] |" in lever
    assert "0/20, z = -3.65" in lever and "| not reached |" in lever


def test_lever_table_of_another_preset(tmp_path):
    _lever(tmp_path, "base", 20, [1.0], fall=False)  # the default preset's: not read
    _lever(tmp_path, "a1_pd_lat20-base", 5, [0.5], fall=False)
    _lever(tmp_path, "a1_pd_lat20-offsets_std", 10, [0.5], fall=False)
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "lever_tables.py"),
                           str(tmp_path), "--preset", "a1_pd_lat20"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    rows = proc.stdout.splitlines()[2:]
    assert [r.split(" | ")[0] for r in rows] == ["| base", "| offsets_std"]
    assert "5/20 |" in rows[0] and "10/20, z = " in rows[1]


def test_lever_table_needs_base(tmp_path):
    _lever(tmp_path, "bias_init", 0, [0.2], fall=False)
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "lever_tables.py"),
                           str(tmp_path)], capture_output=True, text=True)  # fmt: skip
    assert proc.returncode != 0 and "no results for base" in proc.stderr


def test_every_lever_arm_is_a_valid_change_of_the_recipe():
    """Each arm of experiments/levers.tsv sets real config keys to valid values and changes the
    recipe (a typo would otherwise surface only when its training starts)."""
    from hiercontrol.joint_laws import make_law
    from hiercontrol.overrides import override_model
    from hiercontrol.training.config import TrainConfig

    lines = (ROOT / "experiments" / "levers.tsv").read_text().splitlines()
    rows = [line.split("\t") for line in lines]
    arms = {r[0]: r for r in rows if not r[0].startswith("#")}
    # three fields, none empty (bash's read merges empty tab-separated fields: "-" is none)
    assert list(arms)[0] == "base" and all(len(r) == 3 and all(r) for r in arms.values())
    vi = TrainConfig.from_yaml(ROOT / "configs" / "a1_vi_lat20.yaml")
    pd = TrainConfig.from_yaml(ROOT / "configs" / "a1_pd_lat20.yaml")
    assert arms["base"][1] == "-"
    for name, (_, overrides, _) in arms.items():
        if name == "base":
            continue
        base = pd if name == "offsets_std" else vi
        changed = override_model(base, overrides.split())
        assert changed != base, name
        # a std group the recipe does not name must be one of the arm's law (the config accepts
        # any name; a misspelt one would fail only when training starts)
        groups = make_law(changed.env.law, np.full(12, 30.0)).action_groups()
        for group in set(changed.actor.std_groups) - set(base.actor.std_groups):
            assert group in groups, f"{name}: {group!r} is no action group of {changed.env.law}"


def test_lever_table_update_rewrites_only_its_block(tmp_path):
    _lever(tmp_path, "base", 10, [0.5, 1.0, 1.2], fall=False)
    doc = tmp_path / "training.md"
    old = "<!-- lever-table -->\n| stale |\n<!-- /lever-table -->\n\nArms not run yet: `x`.\n"
    doc.write_text("# before\n\n" + old + "\nafter\n")
    script = str(ROOT / "experiments" / "lever_tables.py")
    subprocess.run([sys.executable, script, str(tmp_path), "--update", str(doc)], check=True)
    text = doc.read_text()
    assert text.startswith("# before\n\n<!-- lever-table -->\n| lever |") and "stale" not in text
    assert text.endswith("<!-- /lever-table -->\n\nArms not run yet: `bias_init`, `adaptive_lr`, "
                         "`reward_scale`, `pending_action`, `std_groups`, `envs_1024`, "
                         "`symmetry`, `h_survival`.\n\nafter\n")  # fmt: skip
    doc.write_text("no markers\n")
    proc = subprocess.run([sys.executable, script, str(tmp_path), "--update", str(doc)],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode != 0 and "no <!-- lever-table -->" in proc.stderr


def test_lever_table_update_of_another_preset_writes_its_own_block(tmp_path):
    _lever(tmp_path, "base", 20, [1.0], fall=False)
    _lever(tmp_path, "a1_pd_lat20-base", 5, [0.5], fall=False)
    doc = tmp_path / "results.md"
    vi = "<!-- lever-table -->\n| vi |\n<!-- /lever-table -->\n\nArms not run yet: `x`.\n"
    pd = "<!-- lever-table a1_pd_lat20 -->\n| pd |\n<!-- /lever-table -->\n\n"
    pd += "Arms not run yet: `y`.\n"
    doc.write_text(vi + "\n" + pd)
    script = str(ROOT / "experiments" / "lever_tables.py")
    cmd = [sys.executable, script, str(tmp_path), "--preset", "a1_pd_lat20", "--update", str(doc)]
    subprocess.run(cmd, check=True)
    text = doc.read_text()
    assert text.startswith(vi) and "| pd |" not in text and "5/20 |" in text
    assert text.endswith("Arms not run yet: `offsets_std`, `adaptive_lr`.\n")


def _grid(cells: list[tuple[float, float, int]]) -> dict:
    return {"cells": [{"cmd_vel": v, "height": h, "success_rate": k / 20, "episodes": 20}
                      for v, h, k in cells]}  # fmt: skip


def test_latency_cross_table_pairs_each_policy_with_its_own_hard_region(tmp_path):
    hard = [(2.8, h, 0) for h in (0.02, 0.04, 0.06, 0.08, 0.10)]
    hard += [(v, h, 0) for v in (1.0, 1.6, 2.2) for h in (0.08, 0.10)]
    for preset, own_k, cross_k in (("a1_vi_lat0", 20, 10), ("a1_pd_lat0", 10, 10)):
        easy = [(1.0, 0.02, 20)]  # outside the hard region: left out of the comparison
        own = [(v, h, own_k) for v, h, _ in hard] + easy
        (tmp_path / f"fig11_{preset}_it750.json").write_text(json.dumps(_grid(own)))
        (tmp_path / "latency_cross").mkdir(exist_ok=True)
        fast = [(v, h, cross_k) for v, h, _ in hard[:5]]
        high = [(v, h, cross_k) for v, h, _ in hard[5:]]
        for part, cells in (("fast", fast), ("high", high)):
            path = tmp_path / "latency_cross" / f"{preset}_{part}.json"
            path.write_text(json.dumps(_grid(cells)))
    flat = [{"latency_ms": lat, "cmd_vel": v, "mean_forward_velocity": v / 2, "fell": lat == 20,
             "sim_time": 0.5} for lat in (0, 20) for v in (1.0, 2.0, 2.8)]  # fmt: skip
    flat_path = tmp_path / "latency_cross" / "a1_vi_lat0_flat.jsonl"
    flat_path.write_text("".join(json.dumps(r) + "\n" for r in flat))
    script = str(ROOT / "experiments" / "latency_cross.py")
    proc = subprocess.run([sys.executable, script, "table", "--dir", str(tmp_path)],
                          capture_output=True, text=True, check=True)  # fmt: skip
    vi, pd = [line for line in proc.stdout.splitlines() if "/220 = " in line]
    assert "220/220 = 100%" in vi and "20 ms: 110/220 = 50%" in vi
    assert "| -50% [" in vi and "110/220 = 50%" in pd and "| +0% [" in pd
    assert "variable impedance's change minus fixed PD's = -50%" in proc.stdout
    assert "| variable impedance, 0 ms | 0.50 | 1.00 | 1.40 | 0.50, fell at 0.5 s |" in proc.stdout
    # other cells than the policy's own grid's hard region: refused, not compared
    path = tmp_path / "latency_cross" / "a1_pd_lat0_high.json"
    path.write_text(json.dumps(_grid([(v, 0.06, k) for v, h, k in hard[5:]])))
    proc = subprocess.run([sys.executable, script, "table", "--dir", str(tmp_path)],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode != 0 and "a1_pd_lat0: the cells" in proc.stderr


def test_training_summary_sums_resumed_segments(tmp_path):
    """wall_seconds restarts at a resume: the summary sums the segments and names where."""
    cols = ["iteration", "env_steps", "sim_seconds", "wall_seconds", "collect_s", "update_s",
            "learning_rate", "episode_return", "episode_length_s", "mean_forward_velocity",
            "episode_forward_velocity", "curriculum_v_cmd", "curriculum_h"]  # fmt: skip
    walls = [10.0, 20.0, 30.0, 12.0, 24.0]  # resumed before iteration 3
    path = tmp_path / "metrics.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for i, wall in enumerate(walls):
            w.writerow([i, 100 * (i + 1), 43200.0 * (i + 1), wall, 5 + i, 2.0, 3e-4, 1, 1, 1, 1,
                        0.5, 0.02])  # fmt: skip
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "training_summary.py"),
                           str(path)], capture_output=True, text=True, check=True)  # fmt: skip
    out = json.loads(proc.stdout)
    assert out["resumed_at"] == [3] and out["wall_hours_total"] == round(54.0 / 3600, 3)
    assert out["iterations"] == 5 and out["simulated_days"] == 2.5
    assert out["median_collect_s"] == 7.0 and out["median_update_s"] == 2.0


def _ablation_seed(
    out: Path, ok_of: dict[str, int], dv: float = 0.0, spec_episodes: int = 4
) -> None:
    """One seed's ablation folder: the four presets on one hard cell (2.8 m/s, 8 cm) and one
    easy one, ``ok_of[preset]`` successes of ``spec_episodes`` in the hard cell."""
    from hiercontrol.evaluation.grid import Episode, GridSpec, cell_stats

    out.mkdir()
    for preset, ok in ok_of.items():
        name = f"a1_{preset}_it750"
        spec = GridSpec(velocities=(1.0, 2.8), heights=(0.02, 0.08), episodes=spec_episodes)
        n = range(spec_episodes)
        grid = [(v, h, e) for v in spec.velocities for h in spec.heights for e in n]
        eps = [Episode(v, h, 10000 + e, success=(e < ok if v == 2.8 else True), velocity=v + dv,
                       fell=False, sim_time=10.0) for v, h, e in grid]  # fmt: skip
        cells = [cell_stats([e for e in eps if (e.cmd_vel, e.height) == (v, h)], v, h, spec)
                 for v in spec.velocities for h in spec.heights]  # fmt: skip
        doc = {"spec": spec.model_dump(mode="json"), "cells": cells}  # as `--json` writes it
        for fig in ("fig11", "fig12"):
            (out / f"{fig}_{name}.json").write_text(json.dumps(doc))
        for what in ("flat", "course"):
            run = {"cmd_vel": 2.2, "mean_forward_velocity": 2.0, "fell": False, "sim_time": 10.0}
            (out / f"{what}_{name}.jsonl").write_text(json.dumps(run) + "\n")


def test_ablation_tables_pool_the_seeds_from_their_cells(tmp_path):
    presets = ("vi_lat20", "pd_lat20", "vi_lat0", "pd_lat0")
    _ablation_seed(tmp_path / "s0", dict(zip(presets, (4, 0, 4, 2), strict=True)))
    _ablation_seed(tmp_path / "s1", dict(zip(presets, (2, 0, 4, 2), strict=True)), dv=-0.2)
    script = str(ROOT / "experiments" / "ablation_tables.py")
    proc = subprocess.run([sys.executable, script, str(tmp_path / "s0"), str(tmp_path / "s1")],
                          capture_output=True, text=True, check=True)  # fmt: skip
    lines = proc.stdout.splitlines()
    # 2.8 m/s, 8 cm over both seeds' 8 episodes: VI 20 ms 6 of 8
    cell = next(r for r in lines if r.startswith("| 2.8 | 8 |"))
    assert cell.split(" | ")[2].startswith("75% [")
    # the hard region: 2.8 m/s on 2 and 8 cm (ok of 4 each) and 1.0 m/s on 8 cm (4 of 4)
    vi = next(r for r in lines if r.startswith("- VI 20 ms: >= 2.4"))
    assert "(3 cells): 20/24 = 83%" in vi and vi.endswith("per seed 100%, 67%")
    assert sum("flat 2.2 m/s (s" in r for r in lines) == 2  # single runs are listed per seed
    # Fig. 12 over both seeds' 8 episodes per cell: 4 at 1.0 m/s, 4 at 0.8: 0.90 +- 0.10
    assert any(r.startswith("| 1.0 | 0.90 ± 0.10 (100%) |") for r in lines)
    (tmp_path / "s1" / "fig11_a1_pd_lat0_it750.json").unlink()
    proc = subprocess.run([sys.executable, script, str(tmp_path / "s0"), str(tmp_path / "s1")],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode != 0 and "every seed needs every preset" in proc.stderr
    # --presets pools those present in every seed; the 0 ms law effect has no PD column then
    proc = subprocess.run([sys.executable, script, str(tmp_path / "s0"), str(tmp_path / "s1"),
                           "--presets", "vi_lat20,pd_lat20,vi_lat0"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    lines = proc.stdout.splitlines()
    assert lines[0] == ("| cmd (m/s) | height (cm) | VI 20 ms success [95 %] | "
                        "PD 20 ms success [95 %] | VI 0 ms success [95 %] |")  # fmt: skip
    assert any(r.startswith("- VI against PD at 20 ms") for r in lines)
    assert not any(r.startswith("- VI against PD at 0 ms") for r in lines)
    assert any(r.startswith("- all 20 cells: VI loses") for r in lines)
    assert not any("PD's loss minus VI's" in r for r in lines)
    proc = subprocess.run([sys.executable, script, str(tmp_path / "s0"), "--presets", "vi_lat5"],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode != 0 and "--presets: vi_lat5 not in" in proc.stderr


def _course(
    train_seed: int,
    seed: int,
    v: float,
    fell: bool = False,
    stuck: bool = False,
    entered: int = 8,
    passed: int = 8,
) -> dict:
    segs = [{"kind": k, "t_enter": 1.0 * i if i < entered else None, "passed": i < passed}
            for i, k in enumerate(("stairs", "obstacles", "lateral_stairs", "uneven", "seesaw",
                                   "seesaw", "floating_blocks", "slippery"))]  # fmt: skip
    return {"train_seed": train_seed, "seed": seed, "checkpoint_sha256": "0" * 16,
            "mean_forward_velocity": v, "fell": fell, "stuck": stuck, "sim_time": 4.0,
            "segments": segs, "versions": {"cpu": "x86_64 (avx2)"}}  # fmt: skip


def test_course_rate_table_counts_the_floor_and_places_each_end(tmp_path):
    rows = [_course(0, 0, 2.1), _course(0, 1, 1.79),  # too slow: no fall, but under 1.8
            _course(0, 2, 1.9, fell=True, entered=2, passed=1),  # fell on the obstacles
            _course(1, 0, 2.0), _course(1, 1, 0.3, stuck=True, entered=2, passed=1),
            _course(1, 2, 1.9, fell=True, entered=7, passed=7)]  # fmt: skip
    (tmp_path / "a1_vi_lat20.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    script = str(ROOT / "experiments" / "course_rate.py")
    proc = subprocess.run([sys.executable, script, "--out", str(tmp_path), "table"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    lines = proc.stdout.splitlines()
    s0, s1, both = (r for r in lines if r.startswith("| variable impedance, 20 ms |"))
    assert "| 0 | 1/3 = 33% [" in s0 and s0.endswith("| obstacles (fell) 1 |")
    assert "| 1 | 1/3 = 33% [" in s1
    assert "gap after floating_blocks (fell) 1" in s1 and "obstacles (stuck) 1" in s1
    assert "| both | 2/6 = 33% [" in both and "obstacles (fell) 1" in both
    assert not any("fixed PD" in r for r in lines)  # presets without runs are left out
    assert lines[-1] == "machines: x86_64 (avx2)"
    # the obstacles alone: crossed = at the finish without a fall, per command
    probe = [{**_course(0, s, v, fell=s == 1), "cmd_vel": v, "finished": s != 1}
             for v in (1.6, 2.2) for s in (0, 1)]  # fmt: skip
    # 2.2 m/s with the bars 0.8 m apart: its own column, not pooled into the 1 m one
    probe.append({**_course(0, 0, 2.1), "cmd_vel": 2.2, "finished": True, "obstacle_spacing": 0.8})
    (tmp_path / "obstacles_a1_vi_lat20.jsonl").write_text(
        "".join(json.dumps(r) + "\n" for r in probe)
    )
    proc = subprocess.run([sys.executable, script, "--out", str(tmp_path), "table"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    row = next(
        r for r in proc.stdout.splitlines() if r.startswith("| variable impedance, 20 ms | 0 | 1/2")
    )
    cells = "1/2, 1.60 m/s | - | 1/2, 2.20 m/s | - | - | 1/1, 2.10 m/s | -"
    assert row == f"| variable impedance, 20 ms | 0 | {cells} |"


def test_course_rate_tables_a_named_checkpoint_after_the_presets(tmp_path):
    # a --policy NAME=CKPT run writes NAME.jsonl and obstacles_NAME.jsonl; the tables add it
    for name in ("a1_vi_lat20", "ft-paper"):
        rows = [_course(1, 0, 2.0), _course(1, 1, 1.7)]
        (tmp_path / f"{name}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
        probe = [{**_course(1, 0, 2.2), "cmd_vel": 2.2, "finished": True}]
        (tmp_path / f"obstacles_{name}.jsonl").write_text(json.dumps(probe[0]) + "\n")
    (tmp_path / "flat_ft-paper.jsonl").write_text('{"cmd_vel": 1.0}\n')  # other runs: not a policy
    script = str(ROOT / "experiments" / "course_rate.py")
    out = subprocess.run([sys.executable, script, "--out", str(tmp_path), "table"],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    rows = [r for r in out.splitlines() if r.startswith("| ") and "| 1 |" in r]
    assert [r.split(" | ")[0] for r in rows] == ["| variable impedance, 20 ms", "| ft-paper"] * 2
    assert rows[1].startswith("| ft-paper | 1 | 1/2 = 50% [")
    bad = subprocess.run([sys.executable, script, "run", "--policy", "x=/no/such.pt"],
                         capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 2 and "want NAME=CKPT" in bad.stderr


def test_finetune_table_rows_and_z_against_the_paper_arm(tmp_path, monkeypatch):
    import torch

    monkeypatch.syspath_prepend(str(ROOT / "experiments"))
    import finetune_tables as ft

    arms = {}
    for arm, ok in (("paper", 15), ("survival", 19)):
        arms[arm] = tmp_path / f"{arm}.pt"
        cur = {"v_cmd": [1.0, 2.0, 2.5, 0.5], "h": [0.04, 0.02, 0.04, 0.10],
               "h_max_j": [0.1, 0.05, 0.1, 0.1]}  # fmt: skip
        torch.save({"curriculum": cur}, arms[arm])
        runs = [_course(1, s, 2.0 if s < 2 else 1.0) for s in range(3)]  # 2 of 3 meet the floor
        (tmp_path / f"ft-{arm}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in runs))
        probe = [{**_course(1, s, 2.1), "cmd_vel": v, "finished": s == 0}
                 for v in (2.2, 2.4) for s in range(2)]  # fmt: skip
        (tmp_path / f"obstacles_ft-{arm}.jsonl").write_text(
            "".join(json.dumps(r) + "\n" for r in probe)
        )
        flat = [{"cmd_vel": v, "mean_forward_velocity": v - 0.01, "fell": v == 3.0}
                for v in (1.0, 2.0, 2.2, 3.0)]  # fmt: skip
        (tmp_path / f"flat_ft-{arm}.jsonl").write_text("".join(json.dumps(r) + "\n" for r in flat))
        cells = [{"cmd_vel": v, "height": h, "success_rate": (ok // 4 + (i < ok % 4)) / 20,
                  "episodes": 20} for i, (v, h) in enumerate(ft.CELLS)]  # fmt: skip
        (tmp_path / f"grid_ft-{arm}.json").write_text(json.dumps({"cells": cells}))
    lines = ft.table(tmp_path, arms)
    paper, survival = lines[2:4]
    assert paper.startswith("| paper | 2/3 = 67% [") and "| 1/2 / 1/2 |" in paper
    assert "| 1.99 / 2.19 / 2.99 (fell) |" in paper
    assert "| 15/80 |" in paper and "| 19/80, z = +" in survival
    z = ft.z_score((19, 80), (15, 80))
    assert f"z = {z:+.2f}" in survival
    assert paper.endswith("| 1.50 m/s, 5.0 cm; >= 2 m/s: 2 envs at 3.0 cm |")
    # the fast envs: 2, at 3.0 cm, one capped below 10 cm (caps 5 and 10: 7.5), the other at 4 cm
    assert "| paper | 2 | 3.0 cm | 50% | 7.5 cm | 4.0 cm | 4.0 cm |" in lines


def _course_eval(ok: int, n: int, falls: list[tuple[str, str, str]]) -> dict:
    runs = [{"fell": True, "mean_forward_velocity": 1.0, "ended_in": seg,
             "fall": {"cause": cause, "body": body}} for seg, cause, body in falls]  # fmt: skip
    runs += [{"fell": False, "mean_forward_velocity": 2.3, "ended_in": None}] * (n - len(runs))
    return {"meets_floor": ok, "n": n, "rate": ok / n, "interval": [ok / n - 0.1, ok / n + 0.1],
            "floor": 2.2, "runs": runs}  # fmt: skip


def test_actuator_tables_read_the_arms(tmp_path):
    on = tmp_path / "on"
    on.mkdir()
    (tmp_path / "base").mkdir()  # an arm without results yet: its cells "-"; no folder: no row
    falls = [("stairs", "toe catch", "FL_hip"), ("stairs", "foot slip", "trunk"),
             ("slippery", "foot slip", "RR_thigh")]  # fmt: skip
    (on / "course_gt_100-149.json").write_text(json.dumps(_course_eval(40, 50, falls)))
    (on / "course_2.5_100-103.json").write_text(json.dumps(_course_eval(3, 4, falls[:1])))
    cell = {"mean_velocity": 1.9, "no_fall_rate": 0.8, "episodes": 10, "success_rate": 0.8}
    (on / "model_2.0_joint_damping_2.json").write_text(json.dumps({"cells": [cell]}))
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "actuator_tables.py"),
                           str(tmp_path)], capture_output=True, text=True, check=True)  # fmt: skip
    lines = proc.stdout.splitlines()
    target = next(x for x in lines if x.startswith("| on |") and "%" in x)
    assert "40/50 = 80 % [70, 90]" in target and "| 3/4 (1.00f, 2.30, 2.30, 2.30) |" in target
    assert "| damping 2 | - | 1.90 (2 fell) |" in lines
    falls_row = [x for x in lines if x.startswith("| on | 3/50 |")][0]
    assert "stairs 2, slippery 1" in falls_row and "foot slip 2, toe catch 1" in falls_row
    assert "hip 1" in falls_row and "trunk 1" in falls_row and "thigh 1" in falls_row
    assert "| base | - | - | - | - |" in lines
    assert not any(x.startswith("| off |") for x in lines)
    assert "| model (flat, 2.0 m/s, 10 episodes) | base | on |" in lines
