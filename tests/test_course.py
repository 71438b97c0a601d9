"""The evaluation course: geometry of each segment, dynamic obstacles, the run's scoring."""

import json

import mujoco
import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.cli import main
from hiercontrol.evaluation.course_run import CourseMonitor, course_simulation, time_limit
from hiercontrol.terrains.course import CourseConfig, Segment, build_course, course_heights, layout


def one(kind, **kw):
    return CourseConfig(segments=(Segment(kind=kind, **kw),), start=1.0, finish=1.0)


def seg_heights(cfg):
    h, x0, _ = course_heights(cfg)
    span = layout(cfg)[0]
    x = x0 + cfg.resolution * np.arange(h.shape[1])
    return h[:, (x >= span.x0) & (x < span.x1)], h[:, (x < span.x0 - 0.02) | (x > span.x1 + 0.02)]


def test_default_course_is_the_papers_in_order():
    cfg = CourseConfig()
    names = [s.label for s in cfg.segments]
    assert names == ["stairs", "obstacles", "lateral_stairs", "uneven", "seesaw_1", "seesaw_2",
                     "floating_blocks", "slippery"]  # fmt: skip
    spans = layout(cfg)
    assert spans[0].x0 == cfg.start
    for a, b in zip(spans, spans[1:], strict=False):
        assert b.x0 == pytest.approx(a.x1 + cfg.gap)
    assert cfg.total_length == pytest.approx(spans[-1].x1 + cfg.finish)


def test_stairs_rise_6_cm_per_30_cm_tread():
    inside, outside = seg_heights(one("stairs", length=3.0, height=0.06))
    assert inside.max() == pytest.approx(0.24) and np.all(outside == 0)
    profile = inside[0]
    steps = np.unique(np.round(profile, 6))
    assert np.allclose(steps, 0.06 * np.arange(5))
    assert np.sum(np.isclose(profile, 0.06)) * 0.02 == pytest.approx(2 * 0.30, abs=0.021)


def test_obstacles_are_10_cm_bars_6_cm_high():
    inside, _ = seg_heights(one("obstacles", length=4.0, height=0.06))
    row = inside[0]
    assert set(np.round(row, 6)) == {0.0, 0.06}
    edges = np.flatnonzero(np.diff((row > 0).astype(int)) == 1)
    assert len(edges) == 4
    assert np.sum(row > 0) * 0.02 == pytest.approx(4 * 0.10, abs=0.041)


def test_lateral_stairs_alternate_sides():
    cfg = one("lateral_stairs", length=2.0, height=0.06)
    h, x0, y0 = course_heights(cfg)
    y = y0 + cfg.resolution * np.arange(h.shape[0])
    col_a = round((1.5 - x0) / cfg.resolution)  # first band
    col_b = round((2.5 - x0) / cfg.resolution)  # second band
    assert np.all(h[y > 0.1, col_a] == 0.06) and np.all(h[y < -0.1, col_a] == 0)
    assert np.all(h[y > 0.1, col_b] == 0) and np.all(h[y < -0.1, col_b] == 0.06)


def test_uneven_ground_is_bounded_and_seeded():
    a, _ = seg_heights(one("uneven", length=2.0, height=0.06))
    b, _ = seg_heights(one("uneven", length=2.0, height=0.06))
    cfg = CourseConfig(segments=(Segment(kind="uneven", length=2.0),), start=1.0, seed=1)
    c, _ = seg_heights(cfg)
    assert a.min() >= 0 and a.max() <= 0.06 and a.max() > 0.05
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_bad_segments_name_the_field():
    with pytest.raises(ValidationError, match="height"):
        Segment(kind="stairs", length=3.0, height=0.5)
    with pytest.raises(ValidationError, match="stairs"):
        Segment(kind="stairs", length=1.0)
    with pytest.raises(ValidationError, match="kind"):
        Segment(kind="lava", length=1.0)
    with pytest.raises(ValidationError, match="segments"):
        CourseConfig(segments=())


def _compiled(a1, cfg):
    spec = a1.mj_spec()
    course = build_course(spec, cfg)
    model = spec.compile()
    course.write(model)
    return model, mujoco.MjData(model), course


def test_ground_surface_matches_the_heights(a1):
    cfg = one("stairs", length=3.0, height=0.06)
    model, data, course = _compiled(a1, cfg)
    mujoco.mj_forward(model, data)
    collision_only = np.array([0, 0, 0, 1, 0, 0], np.uint8)  # the hfield that feet touch
    for x, want in ((0.5, 0.0), (1.15, 0.06), (1.45, 0.12), (2.5, 0.24)):
        z = mujoco.mj_ray(model, data, np.array([x, 0.0, 1.0]), np.array([0, 0, -1.0]),
                          collision_only, 1, -1, np.zeros(1, np.int32))  # fmt: skip
        assert 1.0 - z == pytest.approx(want, abs=1e-6)
        assert course.height(x, 0.0) == pytest.approx(want)


def test_seesaw_tips_under_a_load(a1):
    cfg = one("seesaw", length=2.0, height=0.08)
    model, data, _ = _compiled(a1, cfg)
    j = model.joint("seesaw0_hinge")
    mujoco.mj_resetData(model, data)
    tilt = data.qpos[j.qposadr[0]]
    assert tilt < -0.03  # rests with its near end down
    plank = model.body("seesaw0").id
    for _ in range(1500):  # 200 N on the far end
        data.xfrc_applied[:] = 0
        mujoco.mj_forward(model, data)
        far = data.xpos[plank] + data.xmat[plank].reshape(3, 3) @ np.array([0.9, 0, 0.04])
        mujoco.mj_applyFT(model, data, np.array([0, 0, -200.0]), np.zeros(3), far, plank,
                          data.qfrc_applied)  # fmt: skip
        mujoco.mj_step(model, data)
        data.qfrc_applied[:] = 0
    assert data.qpos[j.qposadr[0]] == pytest.approx(-tilt, abs=0.005)


def test_floating_blocks_float_level_and_sink_like_their_spring(a1):
    cfg = one("floating_blocks", length=1.0)
    model, data, _ = _compiled(a1, cfg)
    names = [model.joint(i).name for i in range(model.njnt) if "slide" in model.joint(i).name]
    assert len(names) == 4 * 6
    j = model.joint(names[0])
    body = model.body(names[0].removesuffix("_slide"))
    assert model.body_mass[body.id] == pytest.approx(2.0)
    assert model.jnt_stiffness[j.id] == 2000 and model.dof_damping[j.dofadr[0]] == 50
    mujoco.mj_resetData(model, data)
    for _ in range(3000):
        mujoco.mj_step(model, data)
    assert abs(data.qpos[j.qposadr[0]]) < 1e-3  # level at rest
    for _ in range(3000):
        data.xfrc_applied[body.id, 2] = -100.0
        mujoco.mj_step(model, data)
    assert data.qpos[j.qposadr[0]] == pytest.approx(-100.0 / 2000, rel=0.02)


def test_slippery_patch_has_its_friction(a1):
    sim, course = course_simulation(a1, one("slippery", length=2.0, friction=0.15))
    q = np.array([0.0, 0.8, -1.6] * 4)
    sim.reset(q, np.array([2.0, 0.0, 0.33]))
    d = sim.data
    for _ in range(300):  # stand on a stiff PD
        sim.step(80 * (q - d.qpos[sim.qpos_adr]) - 2 * d.qvel[sim.qvel_adr])
    names = {sim.model.geom(g).name for g in d.contact.geom[: d.ncon].ravel()}
    mu = [d.contact.friction[i][0] for i in range(d.ncon)]
    assert "slippery0" in names and "course" not in names
    assert mu and np.allclose(mu, 0.15)


class FakeSim:
    def __init__(self):
        self.data = type("D", (), {"qpos": np.zeros(3)})()
        self.time = 0.0


def test_monitor_scores_segments():
    cfg = CourseConfig(
        segments=(Segment(kind="flat", length=1.0, name="a"), Segment(kind="flat", length=2.0)),
        start=1.0, gap=0.0, finish=1.0,
    )  # fmt: skip
    from hiercontrol.terrains.course import Course

    course = Course(layout(cfg), 4.5, np.zeros((2, 2)), 0.0, 0.0, 0.02, cfg.width)
    mon, sim = CourseMonitor(course), FakeSim()
    mon.reset(sim, None)
    done = False
    for i in range(1, 4000):  # 1 m/s, then 0.5 m/s from x = 2
        sim.time = i * 1e-3
        sim.data.qpos[0] += 1e-3 if sim.data.qpos[0] < 2.0 else 0.5e-3
        done = mon.step(sim, None)
        if sim.time >= 3.0:
            break
    assert not done
    a, b = mon.summary()["segments"]
    assert a["passed"] and a["mean_forward_velocity"] == pytest.approx(1.0, abs=0.01)
    assert not b["passed"] and b["mean_forward_velocity"] == pytest.approx(0.5, abs=0.01)
    assert time_limit(cfg, 2.0) == pytest.approx(2 + 2 * 4.5 / 2.0)


def test_leaving_the_course_sideways_fails_the_segment():
    """|y| beyond half the width (3 m: 1.5 m) while in a segment fails it though its end is
    crossed; exactly 1.5 m passes, and off the course in a gap fails no segment."""
    cfg = CourseConfig(segments=tuple(Segment(kind="flat", length=1.0, name=n) for n in "abc"),
                       start=1.0, gap=0.5, finish=1.0)  # fmt: skip
    assert cfg.width == 3.0 and [(s.x0, s.x1) for s in layout(cfg)] == [(1, 2), (2.5, 3.5), (4, 5)]
    course = build_course(mujoco.MjSpec(), cfg)
    assert course.width == 3.0
    mon, sim = CourseMonitor(course), FakeSim()
    mon.reset(sim, None)

    def y_at(x: float) -> float:
        if 1.4 <= x <= 1.6:
            return -1.5  # a: on the edge
        if 2.1 <= x <= 2.3:
            return 2.0  # the gap after a
        if 3.0 <= x <= 3.1:
            return 1.6  # b: 10 cm off the course, then back on
        return 0.3

    done, i = False, 0
    while not done:  # 1 m/s
        i += 1
        sim.time = i * 1e-3
        sim.data.qpos[0] = sim.time
        sim.data.qpos[1] = y_at(sim.time)
        done = mon.step(sim, None)
    out = mon.summary()
    a, b, c = out["segments"]
    assert all(s["t_exit"] is not None for s in (a, b, c)) and out["finished"]
    assert [s["passed"] for s in (a, b, c)] == [True, False, True]
    assert [s["max_lateral_offset"] for s in (a, b, c)] == [1.5, 1.6, 0.3]
    assert out["max_lateral_offset"] == 2.0  # the whole run's, gaps included


def test_main_job_json_reports_a_lateral_exit(tmp_path, capsys):
    """Pushed 0.7 m sideways in a flat segment: its end is crossed either way; on a 1 m wide
    course the segment is failed, on the default 3 m one passed."""
    f = tmp_path / "c.yaml"
    f.write_text("segments:\n  - {kind: flat, length: 1.0}\nstart: 0.5\nfinish: 0.5\n")
    argv = ["run", "--course-config", str(f), "--cmd-vel", "1.0", "--push", "150@0.9:90:0.2",
            "--duration", "3", "--json", "--no-plot"]  # fmt: skip
    segs = {}
    for width in (1.0, 3.0):
        assert main([*argv, f"course.width={width}"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["finished"] and not out["fell"]
        (segs[width],) = out["segments"]
    for s in segs.values():
        assert s["t_exit"] is not None and 0.55 < s["max_lateral_offset"] < 1.3, s
    assert not segs[1.0]["passed"] and segs[3.0]["passed"]


def test_main_job_json_and_plot(tmp_path, capsys):
    png = tmp_path / "v.png"
    assert main(["run", "--duration", "0.4", "--json", "--plot", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("mean_forward_velocity", "fell", "distance", "segments", "plot"):
        assert key in out
    assert out["cmd_vel"] == 2.2 and out["law"] == "variable-impedance"
    assert out["latency_ms"] == 20 and out["course"] == "paper"
    assert [s["name"] for s in out["segments"]][0] == "stairs"
    assert set(out["segments"][0]) >= {"name", "mean_forward_velocity", "passed",
                                       "max_lateral_offset"}  # fmt: skip
    assert png.stat().st_size > 1000


def test_main_job_table(capsys):
    assert main(["run", "--duration", "0.2", "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert "segment" in text and "floating_blocks" in text and "overall:" in text


def test_course_config_file(tmp_path, capsys):
    f = tmp_path / "c.yaml"
    f.write_text("segments:\n  - {kind: slippery, length: 2.0, friction: 0.2}\nstart: 1.0\n")
    assert main(["run", "--course-config", str(f), "--duration", "0.2", "--json", "--no-plot"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [s["name"] for s in out["segments"]] == ["slippery"]
    f.write_text("segments:\n  - {kind: slippery, length: 2.0, friction: 9}\n")
    assert main(["run", "--course-config", str(f), "--duration", "0.2"]) == 2
    assert "friction" in capsys.readouterr().err


def test_video_records_frames(tmp_path):
    # a fresh process: MuJoCo picks its GL backend at import, and this one has imported it
    import subprocess
    import sys

    mp4 = tmp_path / "run.mp4"
    cmd = [sys.executable, "-m", "hiercontrol.cli", "run", "--duration", "0.2", "--video",
           str(mp4), "--json", "--no-plot"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = json.loads(proc.stdout)
    assert out["video_frames"] >= 5 and mp4.stat().st_size > 1000


def test_viewer_without_display_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["run", "--duration", "0.1", "--viewer"]) == 2
    assert "display" in capsys.readouterr().err


class Kick:
    """Monitor that blows the state up at step 50 (MuJoCo then resets it by itself)."""

    def reset(self, sim, ctrl):
        self.n = 0

    def step(self, sim, ctrl):
        self.n += 1
        if self.n == 50:
            sim.data.qvel[:] = 1e12
        return False

    def summary(self):
        return {}


def test_a_blow_up_is_caught_before_the_monitors_see_a_reset_state(a1):
    from hiercontrol.deploy import make_law, make_policy, make_reference
    from hiercontrol.estimators import GroundTruthEstimator
    from hiercontrol.evaluation.course_run import run_course

    law = make_law("fixed-pd", a1.torque_limits)
    run = run_course(a1, GroundTruthEstimator(), make_reference(a1, "stand", 0.0), law,
                     make_policy("nominal", law), 0.5, one("flat", length=1.0), duration=1.0,
                     monitors=[Kick()])  # fmt: skip
    res = run.result
    assert res.diverged and res.fell
    assert res.sim_time == pytest.approx(0.05, abs=0.002)  # not MuJoCo's reset clock
    v = [s["mean_forward_velocity"] for s in res.extra["segments"]]
    assert all(x is None or np.isfinite(x) for x in v)
