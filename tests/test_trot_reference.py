import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.references import (
    LegKinematics,
    TrotConfig,
    TrotReference,
    plot_foot_trajectory,
    reference_report,
)
from hiercontrol.references.feedforward import GRAVITY, leg_jacobians, support_torque
from hiercontrol.robots import load_robot
from hiercontrol.types import Command, Reference

CFG = TrotConfig()
T, MU = CFG.period, CFG.stance_ratio


@pytest.fixture(scope="module")
def ref(a1):
    return TrotReference(a1, CFG)


def _cmd(vx, vy=None) -> Command:
    vx = np.atleast_1d(np.asarray(vx, dtype=float))
    vy = np.zeros_like(vx) if vy is None else np.atleast_1d(np.asarray(vy, dtype=float))
    n = vx.size
    return Command(v_xy=np.stack([vx, vy], 1), yaw_rate=np.zeros(n), yaw=np.zeros(n))


@pytest.mark.parametrize("v", [0.0, 0.5, 1.0, 2.0, 3.0])
def test_paper_design_limits(a1, v):
    rep = reference_report(a1, CFG, v)
    assert rep["max_joint_velocity"] < 40.0
    # the apex correction puts the highest foot point at h_raise, not merely below it
    assert 0.12 - 1e-4 <= rep["max_foot_raise"] <= 0.12 + 1e-3
    assert rep["ik_max_error"] <= 1e-3
    assert rep["within_joint_limits"] and rep["meets_design_limits"]
    assert rep["cmd_vel"] == v and rep["period"] == T and rep["stance_ratio"] == MU


@pytest.mark.parametrize("v", [0.5, 2.0, 3.0])
def test_table_foot_raise_and_speed_match_report(a1, ref, v):
    q, qd = ref.period_table((v, 0.0))
    feet = ref.kinematics.fk(q)
    raise_ = (feet[..., 2] - ref.foot0[:, 2]).max()
    rep = reference_report(a1, CFG, v)
    assert raise_ == pytest.approx(rep["max_foot_raise"], abs=1e-9)
    assert np.abs(qd).max() == pytest.approx(rep["max_joint_velocity"], rel=1e-9)
    # stance feet sit h_torso_ref - foot_radius below the hips, on the nominal stance line
    stance = ref.phase_grid < MU
    np.testing.assert_allclose(feet[stance, :, 2], ref.foot0[:, 2] + 0 * feet[stance, :, 2])


@pytest.mark.parametrize("v", [0.5, 1.0, 1.234, 2.0, 3.0])
def test_stance_foot_moves_backwards_at_the_command(ref, v):
    # FR (offset 0) is at mid-stance for t in [0.2, 0.8] mu T (inner part of the stance)
    t = np.linspace(0.2, 0.8, 7) * MU * T + 3 * T
    r = ref.query(t, _cmd(np.full(t.size, v)))
    assert r.stance[:, 0].all()
    vel = ref.kinematics.foot_velocity(r.q, r.qd)[:, 0]
    np.testing.assert_allclose(vel[:, 0], -v, rtol=0.02)
    np.testing.assert_allclose(vel[:, 1:], 0.0, atol=0.02 * v)


def test_lateral_table_moves_the_stance_foot_sideways(a1):
    cfg = TrotConfig(vx_min=0.0, vx_max=1.0, vx_step=0.25, vy_max=0.3, vy_step=0.1)
    ref = TrotReference(a1, cfg)
    assert ref.table_q.shape == (5, 7, CFG.phase_samples, 12)
    t = np.linspace(0.3, 0.7, 5) * MU * T
    r = ref.query(t, _cmd(np.full(5, 0.6), np.full(5, -0.2)))
    vel = ref.kinematics.foot_velocity(r.q, r.qd)[:, 0]
    np.testing.assert_allclose(vel[:, :2], np.tile([-0.6, 0.2], (5, 1)), atol=0.02 * 0.6)


@pytest.mark.parametrize("v", [0.0, 1.0, 3.0])
def test_reference_is_continuous_at_1khz(ref, v):
    # 1 ms steps over two periods cross every stance/swing boundary and the phase wrap
    t = np.arange(501) * 1e-3
    r = ref.query(t, _cmd(np.full(t.size, v)))
    dq = np.diff(r.q, axis=0)
    # a C1 trajectory advances by the trapezoid of its velocity up to O(dt^2 * accel)
    trapezoid = dq - 0.5 * (r.qd[1:] + r.qd[:-1]) * 1e-3
    assert np.abs(trapezoid).max() < 5e-4
    assert np.abs(np.diff(r.qd, axis=0)).max() < 2.0  # no velocity jumps either
    wrap = np.argmax(r.phase[1:, 0] < r.phase[:-1, 0])  # FR phase wraps here
    assert wrap > 0 and np.abs(dq[wrap]).max() < 0.025


def test_batched_query_equals_single_queries(ref, rng):
    n = 9
    t = rng.uniform(0, 3, n)
    v = np.concatenate([rng.uniform(-1, 3, n - 2), [4.0, -2.0]])  # two clipped commands
    cmd = _cmd(v)

    def check():
        b = ref.query(t, cmd)
        for k in range(n):
            s = ref.query(t[k : k + 1], _cmd(cmd.v_xy[k, 0]))
            np.testing.assert_allclose(s.q, b.q[k : k + 1], atol=1e-12)
            np.testing.assert_allclose(s.qd, b.qd[k : k + 1], atol=1e-10)
            np.testing.assert_allclose(s.tau_ff, b.tau_ff[k : k + 1], atol=1e-10)
            np.testing.assert_array_equal(s.stance, b.stance[k : k + 1])
            np.testing.assert_array_equal(s.phase, b.phase[k : k + 1])
        return b

    first = check()
    cmd.v_xy[[2, 5], 0] = [0.1, 2.9]  # in place: the per-env cache must notice
    second = check()
    assert not np.allclose(first.q[2], second.q[2])
    np.testing.assert_array_equal(first.q[3], second.q[3])


def test_query_matches_the_table_and_clips(ref):
    P = CFG.phase_samples
    i = np.arange(0, P, 7)
    q_tab, qd_tab = ref.period_table((2.0, 0.0))
    r = ref.query(i * T / P, _cmd(np.full(i.size, 2.0)))
    np.testing.assert_allclose(r.q[:, :3], q_tab[i, :3], atol=1e-12)  # FR: offset 0
    np.testing.assert_allclose(ref.table_q[60, 0], q_tab, atol=1e-12)  # vx grid: -1 + 0.05 i
    for v_out, v_in in ((5.0, 3.0), (-3.0, -1.0)):
        a = ref.query(np.array([0.1]), _cmd(v_out))
        b = ref.query(np.array([0.1]), _cmd(v_in))
        np.testing.assert_allclose(a.q, b.q, atol=1e-12)
    # vy_max = 0: lateral commands are ignored
    a = ref.query(np.array([0.1]), _cmd(1.0, 0.5))
    np.testing.assert_allclose(a.q, ref.query(np.array([0.1]), _cmd(1.0)).q, atol=1e-12)


def test_stance_flags_follow_the_trot(ref):
    P = 1000
    t = np.arange(P) * T / P + 0.7
    r = ref.query(t, _cmd(np.full(P, 1.5)))
    expect = ((t[:, None] / T + np.array(CFG.phase_offsets)) % 1.0) < MU
    np.testing.assert_array_equal(r.stance, expect)
    np.testing.assert_array_equal(r.stance[:, 0], r.stance[:, 3])  # FR with RL
    np.testing.assert_array_equal(r.stance[:, 1], r.stance[:, 2])  # FL with RR
    assert not np.any(r.stance[:, 0] & r.stance[:, 1])  # mu < 0.5: pairs never overlap
    np.testing.assert_allclose(r.stance.mean(axis=0), MU, atol=2 / P)
    assert np.all((r.phase >= 0) & (r.phase < 1))


def test_support_torque_carries_the_weight_on_the_stance_legs(a1, ref):
    t = np.array([0.02, 0.1, 0.15, 0.2])  # pair 1 in stance, flight, pair 2 in stance, flight
    r = ref.query(t, _cmd(np.full(4, 1.0)))
    assert r.tau_ff is not None
    swing = np.repeat(~r.stance, 3, axis=1)
    np.testing.assert_array_equal(r.tau_ff[swing], 0.0)
    want = support_torque(ref.kinematics, r.q, r.stance, a1.mass * GRAVITY / 2)
    np.testing.assert_allclose(r.tau_ff, want, atol=1e-9)
    assert np.abs(r.tau_ff[[0, 2]]).max() > 1.0
    one = ref.query(t[:1], _cmd(1.0))
    np.testing.assert_allclose(one.tau_ff, want[:1], atol=1e-9)
    plain = TrotReference(a1, TrotConfig(gravity_feedforward=False, vx_min=0.0, vx_max=1.0))
    assert plain.query(t[:1], _cmd(1.0)).tau_ff is None
    assert plain.query(t, _cmd(np.ones(4))).tau_ff is None


def test_table_within_joint_limits(a1, ref):
    assert np.all(ref.table_q >= a1.q_lower) and np.all(ref.table_q <= a1.q_upper)
    assert ref.table_q.shape == ref.table_qd.shape == (81, 1, CFG.phase_samples, 12)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"period": -0.25}, "period"),
        ({"stance_ratio": 1.0}, "stance_ratio"),
        ({"stance_ratio": 0.0}, "stance_ratio"),
        ({"phase_offsets": (0, 0.5, 1.0, 0)}, "phase_offsets"),
        ({"h_raise": -0.01}, "h_raise"),
        ({"vx_step": 0}, "vx_step"),
        ({"stance_ration": 0.3}, "stance_ration"),  # typo: extra fields are rejected
    ],
)
def test_config_rejects_bad_values_naming_the_field(kwargs, field):
    with pytest.raises(ValidationError, match=field):
        TrotConfig(**kwargs)


def test_unreachable_configuration_names_leg_and_command(a1):
    with pytest.raises(ValueError, match=r"command \(0\.000, 0\.000\).*leg FR.*stretched"):
        TrotReference(a1, TrotConfig(h_torso_ref=0.45, vx_min=0.0, vx_max=0.0))


def test_go1_produces_a_valid_table():
    go1 = load_robot("go1")
    ref = TrotReference(go1)
    assert np.all(ref.table_q >= go1.q_lower) and np.all(ref.table_q <= go1.q_upper)
    assert np.abs(ref.table_qd).max() < 40.0
    kin = LegKinematics(go1)
    raise_ = kin.fk(ref.table_q)[..., 2] - ref.foot0[:, 2]
    assert raise_.max() <= 0.12 + 1e-3
    rep = reference_report(go1, TrotConfig(), 2.0)
    assert rep["meets_design_limits"] and rep["ik_max_error"] < 1e-9


def test_plot_writes_a_png(a1, tmp_path):
    out = plot_foot_trajectory(a1, CFG, 2.0, tmp_path / "fig2.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_reference_passes_the_containers_validation(ref):
    for n in (1, 3):
        r = ref.query(np.linspace(0, 0.2, n), _cmd(np.full(n, 1.0)))
        again = Reference(**vars(r))  # validates shapes
        assert again.num_envs == n and r.q.shape == (n, 12) and r.stance.dtype == bool


@pytest.mark.parametrize(
    "offsets, mu",
    [((0.0, 0.0, 0.0, 0.0), 0.4), ((0.0, 0.5, 0.5, 0.0), 0.6), ((0.0, 0.25, 0.5, 0.75), 0.75)],
)
def test_other_gaits_batch_one_equals_batched(a1, offsets, mu):
    # pronk (one phase group) and a four-beat walk (batch 1 takes the general path)
    cfg = TrotConfig(phase_offsets=offsets, stance_ratio=mu, vx_min=0.0, vx_max=1.0)
    ref = TrotReference(a1, cfg)
    t = np.linspace(0.0, 0.25, 11)
    b = ref.query(t, _cmd(np.full(t.size, 0.7)))
    for k in range(t.size):
        s = ref.query(t[k : k + 1], _cmd(0.7))
        np.testing.assert_allclose(s.q, b.q[k : k + 1], atol=1e-12)
        np.testing.assert_allclose(s.tau_ff, b.tau_ff[k : k + 1], atol=1e-9)
        np.testing.assert_array_equal(s.stance, b.stance[k : k + 1])
    # the stance legs share the weight: sum of their vertical foot forces is m g
    jz = leg_jacobians(ref.kinematics, b.q)[:, :, 2, :]  # (N, 4, 3)
    tau = b.tau_ff.reshape(-1, 4, 3)
    fz = -np.einsum("nlj,nlj->nl", tau, jz) / np.einsum("nlj,nlj->nl", jz, jz)
    loaded = b.stance.any(axis=1)
    np.testing.assert_allclose(fz[loaded].sum(axis=1), a1.mass * GRAVITY, rtol=1e-9)


def test_cache_survives_switching_batch_sizes(a1):
    """The env queries N envs and N x 20 substeps in turn: each batch size keeps its cache,
    and answers stay those of a fresh generator."""
    ref = TrotReference(a1, TrotConfig())
    v = np.linspace(0.2, 2.5, 6)
    small, big = Command.forward(v, 6), Command.forward(np.repeat(v, 20), 120)
    t_small, t_big = np.full(6, 0.013), np.repeat(np.full(6, 0.013), 20)
    ref.query(t_small, small)
    ref.query(t_big, big)
    calls = []
    original = ref._cells
    ref._cells = lambda vv: calls.append(len(vv)) or original(vv)
    out = ref.query(t_small, small)
    ref.query(t_big, big)
    assert calls == []  # both cached
    fresh = TrotReference(a1, TrotConfig()).query(t_small, small)
    np.testing.assert_array_equal(out.q, fresh.q)
