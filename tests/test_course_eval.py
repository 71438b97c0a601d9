"""The course floor as a rate: the verdict of one run, the interval, the misses table, and a
real two-start evaluation through the 1 kHz controller on a short course."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hiercontrol.evaluation.course_eval import parse_starts, verdict, where, wilson

ROOT = Path(__file__).resolve().parents[1]
SHORT = ROOT / "tests" / "data" / "short_course.yaml"


def _run(**over) -> dict:
    segs = [{"name": "stairs", "passed": True, "t_enter": 1.0, "t_exit": 2.0},
            {"name": "slippery", "passed": True, "t_enter": 2.5, "t_exit": 4.0}]  # fmt: skip
    run = {"fell": False, "diverged": False, "stuck": False, "finished": True, "sim_time": 5.0,
           "mean_forward_velocity": 2.0, "max_lateral_offset": 0.3, "segments": segs}  # fmt: skip
    run.update(over)
    return run


def test_the_verdict_names_each_way_to_miss():
    assert verdict(_run(), 1.8, 1.5) == (True, "")
    assert verdict(_run(fell=True), 1.8, 1.5) == (False, "fell")
    assert verdict(_run(diverged=True, fell=True), 1.8, 1.5) == (False, "diverged")
    assert verdict(_run(mean_forward_velocity=1.79), 1.8, 1.5) == (False, "slow")
    assert verdict(_run(max_lateral_offset=1.6), 1.8, 1.5) == (False, "off course")
    assert verdict(_run(finished=False), 1.8, 1.5) == (False, "not finished")
    slow_seg = _run()
    slow_seg["segments"][0]["mean_forward_velocity"] = 1.5
    slow_seg["segments"][1]["mean_forward_velocity"] = 2.5
    assert verdict(slow_seg, 1.8, 1.5) == (True, "")
    assert verdict(slow_seg, 1.8, 1.5, per_segment=True) == (False, "slow segment")
    assert verdict(_run(max_lateral_offset=1.2), 1.8, 1.0) == (False, "off course")
    bad = _run()
    bad["segments"][1]["passed"] = False
    assert verdict(bad, 1.8, 1.5) == (False, "segment not passed")
    assert where(bad) == "slippery"


def test_a_fall_is_placed_in_the_segment_it_happened_in():
    run = _run(fell=True, finished=False, sim_time=3.0)
    run["segments"][1].update(t_exit=None, passed=False)
    assert where(run) == "slippery"
    run = _run(fell=True, finished=False, sim_time=1.5)
    run["segments"][0].update(t_exit=None, passed=False)
    run["segments"][1].update(t_enter=None, t_exit=None, passed=False)
    assert where(run) == "stairs"


def test_wilson_interval_and_starts():
    lo, hi = wilson(22, 30)
    assert round(lo, 2) == 0.56 and round(hi, 2) == 0.86  # the docs' 73 % [56, 86]
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    assert parse_starts("100-102,7") == (100, 101, 102, 7)
    with pytest.raises(ValueError, match="--starts"):
        parse_starts("a-b")


def test_eval_course_runs_each_start_and_tables_the_rate(tmp_path):
    out = tmp_path / "rate.json"
    cmd = [sys.executable, "-m", "hiercontrol.cli", "eval", "course", "--course-config",
           str(SHORT), "--starts", "0-1", "--cmd-vel", "1.0", "--json",
           "--out", str(out)]  # fmt: skip
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600,
                          env={"GIT_PYTHON_REFRESH": "quiet", "PATH": "/usr/bin:/bin"})  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    res = json.loads(proc.stdout)
    assert res["n"] == 2 and [r["seed"] for r in res["runs"]] == [0, 1]
    assert res["meets_floor"] == sum(r["meets_floor"] for r in res["runs"])
    assert len(res["policy_sha256"]) == 64 and res["versions"]["commit"]
    # a 1.0 m/s command cannot average the 1.8 m/s floor: every run misses, as "slow"
    assert res["meets_floor"] == 0 and res["misses"] == [
        {"segment": "finish", "why": "slow", "count": 2}
    ]
    assert json.loads(out.read_text())["runs"] == res["runs"]


def test_a_diverged_start_is_counted_never_averaged(monkeypatch):
    from hiercontrol.evaluation import course_eval
    from hiercontrol.evaluation.run_setup import RunSetup

    fine = _run(seed=0, cmd_vel=2.2)
    blown = _run(seed=1, cmd_vel=2.2, diverged=True, fell=True, finished=False,
                 mean_forward_velocity=None)  # fmt: skip
    monkeypatch.setattr(course_eval, "_one", lambda s: [fine, blown][s.seed])
    monkeypatch.setattr(course_eval, "policy_sha256", lambda p: "0" * 64)
    res = course_eval.evaluate_course(course_eval.CourseEval(RunSetup(), (0, 1)))
    assert res["diverged"] == 1 and res["mean_forward_velocity"] == 2.0
    assert res["meets_floor"] == 1 and res["runs"][1]["miss"] == "diverged"


def test_a_supervised_evaluation_counts_the_trips_by_reason(monkeypatch):
    from hiercontrol.evaluation import course_eval
    from hiercontrol.evaluation.run_setup import RunSetup

    quiet = {"fired": False, "reason": None, "tick": None, "time": None}
    trip = {"fired": True, "reason": "fall", "detail": "tilt 46 deg", "tick": 7000, "time": 7.0,
            "phase": "rest"}  # fmt: skip
    runs = [_run(seed=0, cmd_vel=2.2, supervisor=quiet),
            _run(seed=1, cmd_vel=2.2, fell=True, finished=False, supervisor=trip)]  # fmt: skip
    monkeypatch.setattr(course_eval, "_one", lambda s: runs[s.seed])
    monkeypatch.setattr(course_eval, "policy_sha256", lambda p: "0" * 64)
    res = course_eval.evaluate_course(course_eval.CourseEval(RunSetup(supervisor="default"),
                                                             (0, 1)))  # fmt: skip
    assert res["supervisor"] == "default" and res["trips"] == {"fall": 1}
    assert res["runs"][1]["supervisor"] == {"fired": True, "reason": "fall",
                                            "detail": "tilt 46 deg", "time": 7.0}  # fmt: skip
    assert "tripped in 1 of 2 runs (fall 1)" in course_eval.report(res)
    unsupervised = course_eval.evaluate_course(course_eval.CourseEval(RunSetup(), (0,)))
    assert "trips" not in unsupervised
