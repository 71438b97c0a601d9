"""Why a run fell: the first forbidden body, and the leg event that lasted longest before it."""

import json

from hiercontrol.cli import main
from hiercontrol.evaluation.fall_cause import FallCause


class _D:
    def __init__(self):
        import numpy as np

        self.qpos = np.array([1.0, 0.2, 0.1])


def test_the_longest_event_explains_the_fall():
    mon = FallCause()
    mon.events.extend([(0.0, "shank strike", "FR")] * 8 + [(0.0, "foot slip", "RR")] * 40)
    mon._fell(1.0, "thigh", "RR", _D())
    assert mon.fall["cause"] == "foot slip" and mon.fall["body"] == "RR_thigh"
    assert mon.fall["events"] == {"shank strike": {"FR": 8}, "foot slip": {"RR": 40}}
    mon.events.clear()
    mon._fell(1.0, "trunk", "", _D())
    assert mon.fall["cause"] == "tilt" and mon.fall["body"] == "trunk"


def test_a_fallen_run_reports_its_first_body_and_cause(capsys):
    argv = ["run", "--policy", "nominal", "--law", "variable-impedance", "--course", "flat",
            "--duration", "2", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["fell"] and out["fall"]["time"] == out["sim_time"]
    assert out["fall"]["body"].split("_")[-1] in ("trunk", "hip", "thigh")
    assert out["fall"]["cause"] in ("shank strike", "toe catch", "foot slip", "tilt")


def test_a_run_that_stands_has_no_fall_record(capsys):
    assert main(["run", "--course", "flat", "--cmd-vel", "0.5", "--duration", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert not out["fell"] and "fall" not in out


def test_the_sideways_drift_is_split_into_heading_and_sideways_velocity(capsys):
    argv = ["run", "--estimator", "ekf", "--course", "flat", "--cmd-vel", "1.0",
            "--cmd-yaw-rate", "0.4", "--duration", "2", "--json"]  # fmt: skip
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    d = out["drift"]
    assert set(d) == {"yaw_error_end", "yaw_error_rmse", "sideways_velocity_error_mean",
                      "y_by_heading", "y_by_sideways_velocity"}  # fmt: skip
    # turning left moves the robot to +y through its heading, more than through sideways slip
    assert d["y_by_heading"] > 0.3 and d["y_by_heading"] > abs(d["y_by_sideways_velocity"])
    assert abs(d["yaw_error_end"]) < 0.2 and d["yaw_error_rmse"] >= 0
