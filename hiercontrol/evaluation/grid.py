"""Success rate and achieved velocity over (command velocity, terrain height) on random uneven
ground: Fig. 11 and Fig. 12 of the paper.

An episode spawns on a flat run-up (``RUN_UP`` m) before ``length`` m of random uneven ground
of the given maximum height (4 cm sampling, a fresh map per episode) and runs the deployed
controller at a constant forward command; it ends at the finish line, 0.5 m past the uneven
ground. **Success**: the base reaches the finish line with no termination (a trunk/hip/thigh
contact or a diverged simulation) within the time limit, 2 s plus twice the time the command
needs to the finish line (so a robot averaging under ~45 % of the command fails).
``no_fall_rate``: the share of episodes without a termination (a slow but upright robot
counts). **Velocity**: the mean forward velocity
over the uneven ground (over the part covered, when the episode stopped inside it; an episode
that ended on the run-up counts its whole-run velocity).
Evaluation seeds are ``seed0 + episode`` with ``seed0 = 10_000``, disjoint from the training
seeds (0 ..).

**Divergence** is an outcome, never a number: an episode whose physics blew up (see
``Simulation.divergence``) is ``diverged`` with its step and reason, its velocity is null, it
is a failure (no success) and counts in ``diverged_rate``; the cell's velocity mean and std are
over the other episodes (null when all diverged). With ``pushes``/``faults`` (see
:mod:`hiercontrol.sim.faults`) or a model ``perturbation`` (:mod:`hiercontrol.sim.perturb`)
every episode of the grid gets them; ``up_at_onset_rate`` is the share of (non-diverged)
episodes still up when the first disturbance starts and ``survival_rate`` the share of those
still up ``SURVIVAL_WINDOW`` s after the last one started (a push: ended), or that finished.

**Supervision and impacts.** ``supervisor`` (``default`` or ``none``) watches every episode as
in ``hiercontrol run --supervisor``. Every episode, with a supervisor or not, records its
ground impacts (:class:`~hiercontrol.evaluation.impacts.ImpactMonitor`, followed
``AFTER_FALL`` s past a fall) and its outcome (:func:`~hiercontrol.evaluation.impacts.outcome`:
no fall, controlled stop, uncontrolled fall); a cell adds the outcomes' rates, the impacts'
max and median over the episodes in which that part touched, and with a supervisor how often
it fired, why, its false alarms (fired on a cell with no push, fault or model error, or before
the first disturbance) and its detection latency (trip time minus the first onset).
"""

from __future__ import annotations

import csv
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from hiercontrol.evaluation.impacts import OUTCOMES, outcome, trunk_hip_speed
from hiercontrol.sim.faults import Fault, Push
from hiercontrol.sim.perturb import ModelPerturbation
from hiercontrol.supervisor import SUPERVISORS

RUN_UP = 1.5
EVAL_SEED0 = 10_000
SURVIVAL_WINDOW = 1.0  # s after the last disturbance's onset (a push's end)
#: a fallen episode's impacts are followed this long past the fall, s (a body tipping over
#: from standing reaches the ground in about 0.3 s)
AFTER_FALL = 1.0


class GridSpec(BaseModel):
    """What to evaluate; every field is range-checked."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    policy: str = "default"
    law: str = "auto"
    latency_ms: float | None = Field(None, ge=0, le=100)
    velocities: tuple[float, ...] = Field((1.0, 1.6, 2.2, 2.8), min_length=1)
    heights: tuple[float, ...] = Field((0.02, 0.04, 0.06, 0.08, 0.10), min_length=1)
    episodes: int = Field(10, ge=1, le=10_000)
    length: float = Field(10.0, gt=0, le=50, description="uneven ground, m")
    seed0: int = Field(EVAL_SEED0, ge=0)
    robot: str = "a1"
    kp: float | None = Field(None, gt=0, description="fixed-pd gains (the law's default: 28)")
    kd: float | None = Field(None, ge=0)
    pushes: tuple[Push, ...] = ()
    faults: tuple[Fault, ...] = ()
    perturbation: ModelPerturbation | None = None
    supervisor: str = "none"
    #: SupervisorConfig fields, ``FIELD=V[,...]`` (None: the defaults)
    supervisor_config: str | None = None

    def disturbed(self) -> bool:
        """A push with a force, a fault or a model error acts on every episode."""
        return any(p.force > 0 for p in self.pushes) or bool(self.faults) or (
            self.perturbation is not None)  # fmt: skip

    def disturbance_window(self) -> tuple[float, float] | None:
        """(first onset, the time survival is judged at), or None without disturbances."""
        if not self.pushes and not self.faults:
            return None
        onsets = [p.time for p in self.pushes] + [f.time for f in self.faults]
        last = [p.time + p.duration for p in self.pushes] + [f.time for f in self.faults]
        return min(onsets), max(last) + SURVIVAL_WINDOW

    @field_validator("velocities")
    @classmethod
    def _vel(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        bad = [x for x in v if not 0 < x <= 3.0]
        if bad:
            raise ValueError(f"velocities must be in (0, 3] m/s (the reference's range), got {bad}")
        return v

    @field_validator("supervisor")
    @classmethod
    def _sup(cls, v: str) -> str:
        if v not in SUPERVISORS:
            raise ValueError(f"supervisor must be one of {', '.join(SUPERVISORS)}, got {v!r}")
        return v

    @field_validator("supervisor_config")
    @classmethod
    def _sup_config(cls, v: str | None) -> str | None:
        from hiercontrol.supervisor.config import parse_supervisor_config

        parse_supervisor_config(v)  # a bad field is refused before any episode runs
        return v

    @field_validator("heights")
    @classmethod
    def _h(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        bad = [x for x in v if not 0 <= x <= 0.2]
        if bad:
            raise ValueError(f"heights must be in [0, 0.2] m, got {bad}")
        return v


@dataclass
class Episode:
    """One grid episode's outcome."""

    cmd_vel: float
    height: float
    seed: int
    success: bool
    velocity: float | None  # None when diverged
    fell: bool
    sim_time: float
    finished: bool = False
    diverged: bool = False
    diverged_step: int | None = None
    diverged_reason: str | None = None
    #: one of ``impacts.OUTCOMES``
    outcome: str | None = None
    #: the ImpactMonitor's summary: per part, the fastest impact or None
    impacts: dict | None = None
    #: the supervisor's record (None without one)
    supervisor: dict | None = None

    def judged(self) -> str:
        """The outcome, classified from the fields when it was not recorded."""
        fired = bool(self.supervisor and self.supervisor.get("fired"))
        return self.outcome or outcome(self.fell, fired, self.impacts, self.diverged)


def uneven_course(height: float, length: float = 10.0, seed: int = EVAL_SEED0):
    """The course of one grid episode: the run-up, ``length`` m of uneven ground, the finish."""
    from hiercontrol.terrains.course import CourseConfig, Segment

    seg = Segment(kind="uneven", length=length, height=height)
    return CourseConfig(segments=(seg,), start=RUN_UP, finish=1.0, seed=seed)


_CACHE: dict = {}


def _deployment(spec: GridSpec):
    key = (spec.policy, spec.law, spec.latency_ms, spec.robot, spec.kp, spec.kd)
    if key not in _CACHE:
        import torch

        from hiercontrol.deploy import load_deployment

        torch.set_num_threads(1)
        _CACHE.clear()
        _CACHE[key] = load_deployment(
            spec.policy,
            robot=spec.robot,
            law=spec.law,
            latency_ms=spec.latency_ms,
            kp=spec.kp,
            kd=spec.kd,
        )
    return _CACHE[key]


def run_one(spec: GridSpec, cmd_vel: float, height: float, episode: int) -> Episode:
    """One episode of the grid (same arguments, same result)."""
    from hiercontrol.estimators import GroundTruthEstimator
    from hiercontrol.evaluation.course_run import run_course
    from hiercontrol.evaluation.impacts import ImpactMonitor
    from hiercontrol.evaluation.supervision import supervision
    from hiercontrol.sim.faults import Faults, Pushes

    dep = _deployment(spec)
    seed = spec.seed0 + episode
    cfg = uneven_course(height, spec.length, seed)
    supervisor, watch = supervision(spec.supervisor, dep.robot, spec.supervisor_config)
    run = run_course(
        dep.robot,
        GroundTruthEstimator(),
        dep.reference("trot", cmd_vel),
        dep.law,
        dep.policy,
        cmd_vel,
        cfg,
        seed=seed,
        rates=dep.rates,
        disturbances=[d for d in (Pushes(spec.pushes), Faults(spec.faults)) if d.summary()],
        perturbation=spec.perturbation,
        monitors=[ImpactMonitor(), *watch],
        supervisor=supervisor,
        after_fall_s=AFTER_FALL,
    )
    r = run.result
    seg = r.extra["segments"][0]
    v = seg["mean_forward_velocity"]
    rec = r.extra.get("supervisor")
    fired = bool(rec and rec["fired"])
    return Episode(
        cmd_vel=cmd_vel,
        height=height,
        seed=seed,
        success=bool(seg["passed"]) and not r.fell,
        velocity=None if r.diverged else float(r.mean_forward_velocity if v is None else v),
        fell=r.fell,
        sim_time=r.sim_time,
        finished=bool(r.extra.get("finished", False)) and not r.fell,
        diverged=r.diverged,
        diverged_step=r.diverged_step,
        diverged_reason=r.diverged_reason,
        outcome=outcome(r.fell, fired, r.extra.get("impacts"), r.diverged),
        impacts=r.extra.get("impacts"),
        supervisor=rec,
    )


def _progress(total: int):
    """A counter on stderr: a tqdm bar on a terminal, else a line every tenth of the work (a
    log file or a pipe gets no carriage returns)."""
    import sys

    if sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=total, file=sys.stderr)
        return lambda: bar.update(1)
    done, every = [0], max(1, total // 10)

    def tick() -> None:
        done[0] += 1
        if done[0] % every == 0 or done[0] == total:
            print(f"grid: {done[0]}/{total} episodes", file=sys.stderr, flush=True)

    return tick


def run_grid(spec: GridSpec, workers: int = 1, progress: bool = False) -> dict:
    """Every (velocity, height) cell over ``spec.episodes`` episodes; returns ``cells`` (each
    with ``cmd_vel``, ``height``, ``success_rate``, ``no_fall_rate``, ``mean_velocity``,
    ``std_velocity``, ``episodes``) and the raw ``episode_results``. Same spec, same result,
    for any ``workers``.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    jobs = [(v, h, e) for v in spec.velocities for h in spec.heights for e in range(spec.episodes)]
    tick = _progress(len(jobs)) if progress else (lambda: None)
    eps = []
    if workers == 1:
        for v, h, e in jobs:
            eps.append(run_one(spec, v, h, e))
            tick()
    else:
        import multiprocessing as mp

        # one job per episode (each worker keeps its deployment), so progress can be counted
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
            for fut in as_completed([ex.submit(run_one, spec, *job) for job in jobs]):
                eps.append(fut.result())
                tick()
    cells = [
        cell_stats([e for e in eps if e.cmd_vel == v and e.height == h], v, h, spec)
        for v in spec.velocities
        for h in spec.heights
    ]
    eps.sort(key=lambda e: (e.cmd_vel, e.height, e.seed))
    from hiercontrol.deploy.compose import policy_sha256

    return {
        "policy": spec.policy,
        "policy_sha256": policy_sha256(spec.policy),
        "spec": spec.model_dump(),
        "cells": cells,
        "episode_results": [asdict(e) for e in eps],
    }


def cell_stats(sel: list[Episode], v: float, h: float, spec: GridSpec) -> dict:
    """One cell's rates and velocity statistics (the latter over non-diverged episodes)."""
    vel = np.array([e.velocity for e in sel if not e.diverged], dtype=float)
    cell: dict[str, Any] = {
        "cmd_vel": v,
        "height": h,
        "success_rate": round(float(np.mean([e.success for e in sel])), 4),
        "no_fall_rate": round(float(np.mean([not e.fell for e in sel])), 4),
        "diverged_rate": round(float(np.mean([e.diverged for e in sel])), 4),
        "mean_velocity": round(float(vel.mean()), 4) if len(vel) else None,
        "std_velocity": round(float(vel.std()), 4) if len(vel) else None,
        "episodes": len(sel),
    }
    window = spec.disturbance_window()
    if window is not None:
        t_on, t_check = window
        ok = [e for e in sel if not e.diverged]
        # up at the onset: not fallen before it (an episode that finished before it counts)
        up = [e for e in ok if not e.fell or e.sim_time >= t_on]
        alive = [e for e in up if not e.fell or e.sim_time >= t_check]
        cell["up_at_onset_rate"] = round(len(up) / len(ok), 4) if ok else None
        cell["survival_rate"] = round(len(alive) / len(up), 4) if up else None
    judged = [e.judged() for e in sel]
    cell["outcomes"] = {k: round(judged.count(k) / len(sel), 4) for k in OUTCOMES}
    cell["impacts"] = impact_stats(sel)
    if spec.supervisor != "none":
        cell["supervisor"] = supervisor_stats(sel, spec)
    return cell


def _spread(x: list[float], digits: int = 4) -> dict:
    """``n``, ``max`` and ``median`` of ``x`` (null when empty)."""
    return {"n": len(x), "max": round(float(np.max(x)), digits) if x else None,
            "median": round(float(np.median(x)), digits) if x else None}  # fmt: skip


def impact_stats(sel: list[Episode]) -> dict:
    """Per part (the trunk and hips together, the thighs, the shanks): the fastest impact's
    ``max`` and ``median`` over the ``n`` episodes in which that part touched the ground."""
    imp = [e.impacts or {} for e in sel]
    speeds = {
        "trunk_hip": [v for i in imp if (v := trunk_hip_speed(i)) is not None],
        **{k: [p["speed"] for i in imp if (p := i.get(k)) is not None] for k in ("thigh", "shank")},
    }
    return {k: _spread(v) for k, v in speeds.items()}


def supervisor_stats(sel: list[Episode], spec: GridSpec) -> dict:
    """How often the supervisor fired (``fired``, by ``reasons``), its ``false_alarms`` (fired
    on a cell with no push, fault or model error, or before the first push or fault started;
    a model error acts from the start, so there a trip is never called false) and its detection
    ``latency_ms`` after the first push's or fault's onset (``n``, ``max``, ``median``; every
    value in ``latencies_ms``)."""
    recs = [e.supervisor for e in sel if e.supervisor and e.supervisor.get("fired")]
    reasons: dict[str, int] = {}
    for r in recs:
        reasons[r["reason"]] = reasons.get(r["reason"], 0) + 1
    window = spec.disturbance_window()
    lat: list[float] = []
    if not spec.disturbed():
        false = len(recs)
    elif window is None:  # model error alone
        false = 0
    else:
        times = [r["time"] - window[0] for r in recs]
        false = sum(dt < -1e-9 for dt in times)
        lat = sorted(round(1000 * dt, 3) for dt in times if dt >= -1e-9)
    return {"fired": len(recs), "reasons": reasons, "false_alarms": false,
            "latency_ms": _spread(lat, 3), "latencies_ms": lat}  # fmt: skip


def write_csv(result: dict, path: str) -> str:
    """The cells as CSV (one row per cell)."""
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    keys = ["cmd_vel", "height", "success_rate", "no_fall_rate", "diverged_rate",
            "mean_velocity", "std_velocity", "episodes"]  # fmt: skip
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for c in result["cells"]:
            w.writerow({k: c.get(k) for k in keys})
    return path


def read_csv(path: str) -> list[dict]:
    """Cells written by :func:`write_csv`."""
    with open(path) as f:
        return [
            {k: float(v) if v not in ("", None) else None for k, v in row.items()}
            for row in csv.DictReader(f)
        ]
