"""Divergence is an outcome, never a number: every physics step is checked, a blown-up episode
is recorded with its step and reason and kept out of the velocity statistics; grid seed 10011's
383837.8 m/s (a run that stopped on the step it entered the uneven ground) is replayed."""

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.evaluation.course_run import run_course
from hiercontrol.evaluation.grid import RUN_UP, Episode, GridSpec, cell_stats
from hiercontrol.terrains.course import CourseConfig, Segment

# a copy of trained/a1_vi_lat20_s0/checkpoint.pt at iteration 246 (sha256 d45ce025...), pinned so
# the replay does not change when the shipped default policy is retrained
PINNED = Path(__file__).parent / "data" / "a1_vi_lat20_it246.pt"


def flat(length=1.0):
    return CourseConfig(segments=(Segment(kind="flat", length=length),), start=1.0, finish=1.0)


class Poke:
    """Monitor that writes into the state at step ``at`` (after that step's divergence check)."""

    def __init__(self, at, fn):
        self.at, self.fn = at, fn

    def reset(self, sim, ctrl):
        self.n = 0

    def step(self, sim, ctrl):
        self.n += 1
        if self.n == self.at:
            self.fn(sim)
        return False

    def summary(self):
        return {}


@pytest.fixture(scope="module")
def stand(a1):
    from hiercontrol.deploy import make_law, make_policy, make_reference

    law = make_law("fixed-pd", a1.torque_limits)
    return make_reference(a1, "stand", 0.0), law, make_policy("nominal", law)


def run_poked(a1, stand, fn, at=50):
    ref, law, pol = stand
    return run_course(a1, GroundTruthEstimator(), ref, law, pol, 0.5, flat(), duration=0.3,
                      monitors=[Poke(at, fn)]).result  # fmt: skip


def set_qvel(index, value):
    def fn(sim):
        sim.data.qvel[index] = value

    return fn


@pytest.mark.parametrize(
    "fn, reason",
    [
        # finite and far below MuJoCo's own 1e10 warning level: only the runaway check sees it
        (set_qvel(0, 500.0), "runaway base speed"),
        (set_qvel(slice(6, 7), 300.0), r"runaway joint speed \d+ rad/s at FR_hip_joint"),
        (set_qvel(4, 400.0), "runaway base angular speed"),
        (set_qvel(slice(None), 1e12), "MuJoCo warning: bad qvel"),
        (lambda sim: sim.data.qpos.__setitem__(2, np.nan), "non-finite state|bad qpos|bad qacc"),
        # MuJoCo's own reset (warnings cleared too): only the clock shows it
        (lambda sim: mujoco.mj_resetData(sim.model, sim.data), "reset the state by itself"),
    ],
)
def test_each_kind_of_blow_up_is_a_diverged_outcome(a1, stand, fn, reason):
    res = run_poked(a1, stand, fn)
    assert res.diverged and res.fell
    assert res.diverged_step == 51  # the step after the poke, before anything read the state
    assert res.diverged_reason is not None
    assert re.search(reason, res.diverged_reason), res.diverged_reason
    s = res.summary()
    assert s["mean_forward_velocity"] is None and s["distance"] is None
    assert s["diverged_step"] == 51 and s["sim_time"] == pytest.approx(0.05, abs=0.0015)
    assert all(v["mean_forward_velocity"] is None or abs(v["mean_forward_velocity"]) < 5
               for v in s["segments"])  # fmt: skip


def test_a_calm_run_is_not_diverged(a1, stand):
    res = run_poked(a1, stand, lambda sim: None)
    assert not res.diverged and res.diverged_reason is None and res.diverged_step is None
    assert res.sim_time == pytest.approx(0.3) and np.isfinite(res.mean_forward_velocity)


def ep(v, diverged=False, fell=False, t=8.0):
    return Episode(cmd_vel=1.0, height=0.0, seed=0, success=False, velocity=v, fell=fell,
                   sim_time=t, diverged=diverged, diverged_step=5 if diverged else None,
                   diverged_reason="runaway base speed 1e5 m/s" if diverged else None)  # fmt: skip


def test_cells_leave_diverged_episodes_out_of_the_velocity():
    spec = GridSpec()
    cell = cell_stats([ep(0.2), ep(0.4), ep(None, True, True)], 1.0, 0.0, spec)
    assert cell["diverged_rate"] == pytest.approx(1 / 3, abs=1e-4)
    assert cell["mean_velocity"] == pytest.approx(0.3) and cell["std_velocity"] == pytest.approx(
        0.1
    )
    assert cell["no_fall_rate"] == pytest.approx(2 / 3, abs=1e-4)
    allbad = cell_stats([ep(None, True, True)] * 2, 1.0, 0.0, spec)
    assert allbad["diverged_rate"] == 1.0
    assert allbad["mean_velocity"] is None and allbad["std_velocity"] is None


@pytest.fixture(scope="module")
def pinned():
    from hiercontrol.deploy import load_deployment

    assert PINNED.is_file() and PINNED.stat().st_size < 4 * 2**20
    return load_deployment(str(PINNED))


def test_seed_10011_replays_with_a_physical_velocity(pinned):
    """The reported grid episode (2.2 m/s, 6 cm, seed 10011) with the policy of the time:
    no blow-up and a velocity a robot can have (it read 383837.8 m/s). Its exact course depends
    on the robot model of the day (1.282 s to a fall on 82f90ad, longer with trimmed shanks)."""
    from hiercontrol.evaluation.grid import run_one

    spec = GridSpec(policy=str(PINNED), velocities=(2.2,), heights=(0.06,), episodes=50)
    e = run_one(spec, 2.2, 0.06, 11)
    assert e.seed == 10011 and not e.diverged and e.diverged_reason is None
    assert e.velocity is not None and np.isfinite(e.velocity) and abs(e.velocity) < 3.0
    assert 0 < e.sim_time <= 2.0 + 2.0 * (RUN_UP + 10.0 + 0.5) / 2.2 + 1e-6


def test_a_run_stopping_on_the_step_it_enters_a_segment_has_no_segment_velocity(pinned):
    """The cause of 383837.8 m/s: with the code before 34c766d, seed 10011 crawled to the
    uneven ground (x = 1.5 m) and fell on the very step its base crossed it; the segment's
    velocity was its progress, 0.38 mm, over the 1e-9 s floor of the time spent in it
    (experiments/robustness_tables.sh divergence prints it). Replayed here: the same policy and
    seed on flat ground, scored with a segment starting at 0.5 m and stopped on the step the
    base crosses it."""
    dep, seed = pinned, 10011
    cfg = CourseConfig(segments=(Segment(kind="flat", length=2.0),), start=0.5, finish=1.0,
                       seed=seed)  # fmt: skip
    args = (dep.robot, GroundTruthEstimator(), dep.reference("trot", 2.2), dep.law, dep.policy,
            2.2, cfg)  # fmt: skip
    first = run_course(*args, duration=5.0, seed=seed, rates=dep.rates).result
    t_enter = first.extra["segments"][0]["t_enter"]
    assert t_enter is not None, f"the policy did not reach x = 0.5 m: {first.summary()}"
    run = run_course(*args, duration=t_enter, seed=seed, rates=dep.rates)
    seg = run.result.extra["segments"][0]
    assert seg["t_enter"] == pytest.approx(run.result.sim_time)  # stopped on the entry step
    assert seg["mean_forward_velocity"] is None  # was (x - x0) / 1e-9: hundreds of km/s
    x = float(run.result.distance)  # spawned at x = 0
    assert x > 0.5  # strictly inside: the old formula would have divided a real progress


def test_the_course_table_says_diverged_instead_of_a_velocity(a1, stand):
    from hiercontrol.evaluation.course_run import format_table

    text = format_table(run_poked(a1, stand, set_qvel(0, 500.0)).summary())
    assert "diverged at step 51 (runaway base speed" in text and "no velocity" in text


def test_a_diverged_grid_episode_has_no_velocity(monkeypatch, a1, stand):
    import hiercontrol.evaluation.course_run as cr
    from hiercontrol.evaluation.grid import run_grid

    real = cr.run_course

    def blown(*args, **kw):  # the grid's episode, with the state blown up at step 50
        return real(*args, **{**kw, "monitors": [Poke(50, set_qvel(0, 500.0))]})

    monkeypatch.setattr(cr, "run_course", blown)
    spec = GridSpec(policy="nominal", law="fixed-pd", velocities=(0.5,), heights=(0.0,),
                    episodes=1, length=0.5)  # fmt: skip
    res = run_grid(spec)
    (e,) = res["episode_results"]
    assert e["diverged"] and e["velocity"] is None and not e["success"]
    assert e["diverged_step"] == 51 and "runaway base speed" in e["diverged_reason"]
    (cell,) = res["cells"]
    assert cell["diverged_rate"] == 1.0 and cell["mean_velocity"] is None
