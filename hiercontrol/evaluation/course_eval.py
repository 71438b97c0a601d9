"""The course floor as a rate: one policy on the course of Sec. 3.2 from many starts.

A start is ``hiercontrol run --seed N``: its own initial joint perturbation and draw of the
course's random ground. A run *meets the floor* when it finishes without a fall, passes every
segment, never leaves the course sideways and averages at least ``floor`` m/s. One course run
at 2.2 m/s is a chaotic episode, so a policy is judged by this rate with its Wilson interval,
never by one run; every miss is kept with the segment where it ended and why.
"""

from __future__ import annotations

import multiprocessing as mp
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from typing import Any

from hiercontrol.deploy.compose import policy_sha256
from hiercontrol.evaluation.run_setup import RunSetup

#: m/s: the paper's headline floor at the 2.2 m/s command
FLOOR = 1.8
#: what a supervised run's record keeps of its ``supervisor`` record
SUPERVISOR_RECORD = ("fired", "reason", "detail", "time")
#: what each run's record keeps of its ``hiercontrol run --json`` summary
RECORD = ("seed", "mean_forward_velocity", "sim_time", "fell", "finished", "stuck", "diverged",
          "max_lateral_offset")  # fmt: skip


def wilson(ok: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of ``ok`` successes in ``n`` trials."""
    if n <= 0:
        return (0.0, 1.0)
    p = ok / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * (p * (1 - p) / n + z * z / (4 * n * n)) ** 0.5
    return (max(0.0, centre - half), min(1.0, centre + half))


def parse_starts(text: str) -> tuple[int, ...]:
    """``100-149`` or ``0,3,7`` or ``5`` -> the start seeds."""
    out: list[int] = []
    try:
        for part in text.split(","):
            a, _, b = part.strip().partition("-")
            out.extend(range(int(a), int(b) + 1) if b else [int(a)])
    except ValueError as e:
        raise ValueError(f"--starts: expected A-B or N,N,..., got {text!r}") from e
    if not out or min(out) < 0:
        raise ValueError(f"--starts: expected non-negative seeds, got {text!r}")
    return tuple(out)


def verdict(
    run: dict, floor: float = FLOOR, half_width: float | None = None, per_segment: bool = False
) -> tuple[bool, str]:
    """(meets the floor, why not): ``fell``, ``diverged``, ``stuck``, ``off course`` (beyond
    ``half_width`` sideways), ``segment not passed``, ``not finished``, ``slow`` (the run's mean
    below ``floor``) or ``slow segment`` (``per_segment``: any segment's mean below it)."""
    if run.get("diverged"):
        return False, "diverged"
    if run.get("fell"):
        return False, "fell"
    if run.get("stuck"):
        return False, "stuck"
    if half_width is not None and run.get("max_lateral_offset", 0.0) > half_width:
        return False, "off course"
    if not all(s["passed"] for s in run.get("segments", [])):
        return False, "segment not passed"
    if not run.get("finished"):
        return False, "not finished"
    if run["mean_forward_velocity"] < floor:
        return False, "slow"
    if per_segment and any(s["mean_forward_velocity"] < floor for s in run.get("segments", [])):
        return False, "slow segment"
    return True, ""


def where(run: dict) -> str:
    """The segment a run ended in (or the first it did not pass)."""
    segs = run.get("segments", [])
    t_end = run.get("sim_time", 0.0)
    for s in segs:
        if not s["passed"] and s.get("t_enter") is not None:
            return s["name"]
    for s in segs:
        if s.get("t_enter") is not None and (s.get("t_exit") is None or s["t_exit"] >= t_end):
            return s["name"]
    return "finish" if run.get("finished") else (segs[-1]["name"] if segs else "start")


@dataclass(frozen=True)
class CourseEval:
    """``hiercontrol eval course``: ``setup`` is the run of each start but its seed."""

    setup: RunSetup
    starts: tuple[int, ...]
    floor: float = FLOOR
    #: m sideways from the centre line beyond which a run left the course (None: half its width)
    lateral_bound: float | None = None
    #: the floor holds for every segment's mean, not only the run's
    per_segment: bool = False


def _say(total: int):
    """One stderr line per finished start (the JSON stays alone on stdout)."""
    import sys

    done = [0]

    def say(seed: int) -> None:
        done[0] += 1
        print(f"course: start {seed} done, {done[0]}/{total}", file=sys.stderr, flush=True)

    return say


def _one(setup: RunSetup) -> dict:
    from hiercontrol.evaluation.run_setup import run

    return run(setup).summary


def evaluate_course(spec: CourseEval, workers: int = 1, progress: bool = False) -> dict:
    """Run every start (``workers`` processes), return the rate, its interval, the misses
    table and every run's record; the same for any ``workers``."""
    from hiercontrol.evaluation.run_setup import course_config

    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    cfg = course_config(spec.setup)
    half = spec.lateral_bound or (cfg.width / 2 if cfg is not None else None)
    setups = [replace(spec.setup, seed=s) for s in spec.starts]
    runs: list[dict] = [{} for _ in setups]
    say = _say(len(setups)) if progress else (lambda seed: None)
    if workers == 1:
        for i, s in enumerate(setups):
            runs[i] = _one(s)
            say(s.seed)
    else:
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
            futures = {ex.submit(_one, s): i for i, s in enumerate(setups)}
            for fut in as_completed(futures):
                runs[futures[fut]] = fut.result()
                say(setups[futures[fut]].seed)
    records: list[dict[str, Any]] = []
    for r in runs:
        met, why = verdict(r, spec.floor, half, spec.per_segment)
        rec: dict[str, Any] = {k: r.get(k) for k in RECORD}
        if why == "fell" and r.get("fall"):
            why = f"fell ({r['fall']['cause']})"
        rec.update(meets_floor=met, miss=why, ended_in=where(r) if not met else None)
        for k in ("fall", "drift", "estimator_velocity_rmse", "estimator_height_rmse"):
            if k in r:
                rec[k] = r[k]
        if r.get("supervisor") is not None:
            rec["supervisor"] = {k: r["supervisor"].get(k) for k in SUPERVISOR_RECORD}
        rec["segments"] = [{k: s.get(k) for k in ("name", "passed", "mean_forward_velocity")}
                           for s in r.get("segments", [])]  # fmt: skip
        records.append(rec)
    ok = sum(bool(r["meets_floor"]) for r in records)
    n = len(records)
    lo, hi = wilson(ok, n)
    misses = Counter((r["ended_in"], r["miss"]) for r in records if not r["meets_floor"])
    vs = [r["mean_forward_velocity"] for r in records
          if not r["diverged"] and r["mean_forward_velocity"] is not None]  # fmt: skip
    s = spec.setup
    trips = dict(Counter(r["supervisor"]["reason"] for r in records
                         if r.get("supervisor") and r["supervisor"]["fired"]))  # fmt: skip
    return {
        "policy": s.policy,
        "policy_sha256": policy_sha256(s.policy),
        "course": "custom" if s.course_config else s.course,
        "estimator": s.estimator,
        "cmd_vel": runs[0]["cmd_vel"] if runs else s.cmd_vel,
        **({"perturbation": s.perturb} if s.perturb else {}),
        **({"ekf": s.ekf} if s.ekf else {}),
        "floor": spec.floor,
        "lateral_bound": half,
        "per_segment": spec.per_segment,
        "starts": f"{min(spec.starts)}-{max(spec.starts)}" if n else "",
        "n": n,
        "meets_floor": ok,
        "rate": ok / n if n else None,
        "interval": [lo, hi],
        "misses": [
            {"segment": seg, "why": why, "count": c} for (seg, why), c in misses.most_common()
        ],  # fmt: skip
        **(
            {"supervisor": s.supervisor, "supervisor_config": s.supervisor_config, "trips": trips}
            if s.supervisor != "none"
            else {}
        ),  # fmt: skip
        # a diverged run has no velocity: it is counted, never averaged in
        "diverged": sum(bool(r["diverged"]) for r in records),
        "mean_forward_velocity": sum(vs) / len(vs) if vs else None,
        "runs": records,
    }


def report(res: dict) -> str:
    """The rate line and the misses table, for people."""
    lo, hi = res["interval"]
    lines = [
        f"{res['policy']} on the {res['course']} course at {res['cmd_vel']} m/s "
        f"({res['estimator']}{', ' + res['perturbation'] if 'perturbation' in res else ''}), "
        f"starts {res['starts']}:",
        f"meets the floor (>= {res['floor']} m/s{' in every segment' if res['per_segment'] else ''}"
        f", no fall, every segment passed, within {res['lateral_bound']} m of the centre line): "
        f"{res['meets_floor']}/{res['n']} = {res['rate']:.0%} [{lo:.0%}, {hi:.0%}]",
    ]
    if "trips" in res:
        trips = ", ".join(f"{k} {v}" for k, v in res["trips"].items()) or "none"
        lines.append(f"supervisor {res['supervisor']}: tripped in {sum(res['trips'].values())} "
                     f"of {res['n']} runs ({trips})")  # fmt: skip
    if res["misses"]:
        lines += ["", "| segment | why | runs |", "| --- | --- | --- |"]
        lines += [f"| {m['segment']} | {m['why']} | {m['count']} |" for m in res["misses"]]
    falls = [r for r in res["runs"] if r.get("fall")]
    if falls:
        lines += ["", "| start | segment | time (s) | first body down | before it (ms in the last "
                  "0.3 s) |", "| --- | --- | --- | --- | --- |"]  # fmt: skip
        for r in falls:
            f = r["fall"]
            ev = "; ".join(f"{k} {sum(v.values())}" for k, v in f["events"].items()) or "-"
            lines.append(f"| {r['seed']} | {r['ended_in']} | {f['time']} | {f['body']} | {ev} |")
    return "\n".join(lines)
