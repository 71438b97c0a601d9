"""The grid with and without the safety supervisor: the episode's outcome (no fall, controlled
stop, uncontrolled fall), its ground impacts, and the cell's trips, false alarms and latency."""

from __future__ import annotations

import json

import pytest
from pydantic import ValidationError

from hiercontrol.cli import main
from hiercontrol.evaluation.grid import Episode, GridSpec, cell_stats, run_one
from hiercontrol.evaluation.impacts import PARTS, body_parts, outcome, trunk_hip_speed
from hiercontrol.sim.faults import Push, parse_fault
from hiercontrol.sim.perturb import parse_perturbation


def hit(speed: float) -> dict:
    return {"speed": speed, "time": 2.5, "body": "x"}


@pytest.mark.parametrize(
    ("fell", "fired", "impacts", "want"),
    [
        (False, False, None, "no fall"),
        (True, False, {"thigh": hit(2.0)}, "uncontrolled fall"),  # no supervisor: any fall
        (True, False, {}, "uncontrolled fall"),
        (False, True, {"thigh": hit(2.0), "trunk": hit(0.3)}, "controlled stop"),  # the legs
        (False, True, {"trunk": hit(0.5)}, "controlled stop"),  # the line itself is no fall
        (False, True, {"hip": hit(0.7)}, "uncontrolled fall"),
        (True, True, {"trunk": hit(1.2), "hip": None}, "uncontrolled fall"),
    ],
)
def test_the_outcome_is_judged_by_the_trunk_and_hips_with_a_supervisor(fell, fired, impacts, want):
    assert outcome(fell, fired, impacts) == want
    assert outcome(True, fired, impacts, diverged=True) == "diverged"


def test_the_trunk_hip_speed_is_the_faster_of_the_two():
    assert trunk_hip_speed(None) is None and trunk_hip_speed({"trunk": None, "hip": None}) is None
    assert trunk_hip_speed({"trunk": hit(0.2), "hip": hit(0.9), "shank": hit(3.0)}) == 0.9


def test_every_robot_body_but_the_feet_has_a_part(a1):
    from hiercontrol.sim.single import Simulation

    m = Simulation(a1).model
    part = body_parts(m)
    name = {m.body(b).name: PARTS[p] if p >= 0 else None for b, p in enumerate(part)}
    assert name["world"] is None and name["FR_foot"] is None
    assert name["base"] == name["trunk"] == name["imu_link"] == "trunk"
    assert name["FR_hip"] == name["FR_thigh_shoulder"] == "hip"  # welded to the hip link
    assert name["RL_thigh"] == "thigh" and name["RL_calf"] == "shank"


def ep(fell=False, sup=None, impacts=None, t=3.0) -> Episode:
    return Episode(cmd_vel=1.0, height=0.0, seed=0, success=not fell, velocity=1.0, fell=fell,
                   sim_time=t, impacts=impacts, supervisor=sup)  # fmt: skip


def trip(time: float, reason: str = "encoder") -> dict:
    return {"fired": True, "reason": reason, "time": time}


QUIET = {"fired": False, "reason": None, "tick": None, "time": None}


def test_cell_outcomes_impacts_trips_and_latency():
    spec = GridSpec(faults=(parse_fault("encoder_stuck:FR_calf@2.0"),), supervisor="default")
    eps = [
        ep(sup=trip(2.01), impacts={"thigh": hit(0.9), "trunk": hit(0.1)}),
        ep(sup=trip(2.03), impacts={"hip": hit(0.8)}),  # a hard hip: uncontrolled
        ep(sup=trip(1.5, "fall"), impacts={}),  # before the fault: a false alarm
        ep(fell=True, sup=QUIET, impacts={"shank": hit(1.5)}, t=2.4),
    ]
    c = cell_stats(eps, 1.0, 0.0, spec)
    assert c["outcomes"] == {"no fall": 0.0, "controlled stop": 0.5, "uncontrolled fall": 0.5,
                             "diverged": 0.0}  # fmt: skip
    assert c["impacts"]["trunk_hip"] == {"n": 2, "max": 0.8, "median": 0.45}
    assert c["impacts"]["shank"] == {"n": 1, "max": 1.5, "median": 1.5}
    assert c["impacts"]["thigh"]["n"] == 1
    s = c["supervisor"]
    assert s["fired"] == 3 and s["reasons"] == {"encoder": 2, "fall": 1}
    assert s["false_alarms"] == 1 and s["latencies_ms"] == [10.0, 30.0]
    assert s["latency_ms"] == {"n": 2, "max": 30.0, "median": 20.0}
    assert "supervisor" not in cell_stats(eps, 1.0, 0.0, GridSpec())  # none: no trip record


def test_false_alarms_count_every_trip_on_a_clean_row_and_none_under_model_error():
    eps = [ep(sup=trip(2.5, "fall")), ep(sup=QUIET)]
    for clean in (GridSpec(supervisor="default"),
                  GridSpec(supervisor="default", pushes=(Push(force=0.0, time=2.0),))):  # fmt: skip
        s = cell_stats(eps, 1.0, 0.0, clean)["supervisor"]
        assert not clean.disturbed() and s["false_alarms"] == 1 and s["latencies_ms"] == []
    model = GridSpec(supervisor="default", perturbation=parse_perturbation("joint_damping=2"))
    s = cell_stats(eps, 1.0, 0.0, model)["supervisor"]
    assert model.disturbed() and s["fired"] == 1 and s["false_alarms"] == 0


def test_the_spec_names_a_supervisor(capsys):
    assert GridSpec().supervisor == "none"
    with pytest.raises(ValidationError, match="supervisor must be one of default, none"):
        GridSpec(supervisor="watchdog")
    assert main(["eval", "grid", "--supervisor", "watchdog"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'watchdog'" in err


def test_an_encoder_loss_in_a_grid_episode_with_and_without_the_supervisor():
    """The same episode: without, the calf folds and the robot falls on its thigh (followed
    past the fall); with, the supervisor trips at the fault and the robot lies down slowly."""
    fault = (parse_fault("encoder_dropout:FR_calf@0.6"),)
    off = run_one(GridSpec(length=0.3, faults=fault), 1.0, 0.0, 0)
    on = run_one(GridSpec(length=0.3, faults=fault, supervisor="default"), 1.0, 0.0, 0)
    assert off.outcome == "uncontrolled fall" and off.fell and off.supervisor is None
    assert off.impacts is not None and off.impacts["thigh"]["speed"] > 1.0
    assert off.impacts["thigh"]["time"] > off.sim_time  # seen after the fall ended the episode
    assert on.outcome == "controlled stop" and not on.fell
    assert on.supervisor is not None and on.supervisor["reason"] == "encoder"
    assert on.supervisor["time"] == pytest.approx(0.6)
    assert (trunk_hip_speed(on.impacts) or 0.0) < 0.5


def test_cli_grid_json_records_the_supervisor_per_episode(capsys):
    argv = ["eval", "grid", "--velocities", "1.0", "--heights", "0", "--length", "0.2",
            "--episodes", "1", "--fault", "imu_dropout@0.5", "--supervisor", "default",
            "--episodes-json", "--json"]  # fmt: skip
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["spec"]["supervisor"] == "default"
    (c,) = res["cells"]
    assert c["supervisor"]["reasons"] == {"imu": 1} and c["supervisor"]["false_alarms"] == 0
    assert 0 <= c["supervisor"]["latency_ms"]["max"] <= 20
    (e,) = res["episode_results"]
    assert e["outcome"] == "controlled stop" and set(e["impacts"]) == set(PARTS)
