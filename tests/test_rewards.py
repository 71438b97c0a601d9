"""Reward terms of Table 3 and eq. 4 against hand-computed values."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.training.rewards import (
    REWARD_TERMS,
    RewardConfig,
    RewardInputs,
    compute_reward,
    r_h,
    r_jerk,
    r_jpos,
    r_lin,
    r_ori,
    r_rot,
    r_torq,
    r_vjerk,
    r_yaw,
    register_reward_term,
    soft_limits,
    wrap_angle,
)

N, S, J = 3, 20, 12


def make(**over) -> RewardInputs:
    """A perfect step (every tracking term 1, no torque, inside all limits), then overrides."""
    base = dict(
        v_xy=np.tile([1.0, 0.0], (N, 1)), yaw_rate=np.zeros(N), roll=np.zeros(N),
        pitch=np.zeros(N), yaw=np.zeros(N), height=np.full(N, 0.3),
        cmd_v_xy=np.tile([1.0, 0.0], (N, 1)),
        cmd_yaw_rate=np.zeros(N), cmd_yaw=np.zeros(N), h_ref=0.3, q_ref=np.zeros((N, J)),
        q=np.zeros((N, J)), tau_sub=np.zeros((N, S, J)), q_sub=np.zeros((N, S, J)),
        qd_sub=np.zeros((N, S, J)), q_soft_lo=np.full(J, -1.0), q_soft_hi=np.full(J, 1.0),
        qd_soft=np.full(J, 20.0),
    )  # fmt: skip
    base.update(over)
    return RewardInputs(**base)


def test_velocity_terms_by_hand():
    v = np.tile([1.0, 0.0], (N, 1))
    v[0] = [0.9, 0.0]  # off by 0.1 in x: 0.01 / 0.02
    v[1] = [1.1, 0.1]  # 0.02 / 0.02
    np.testing.assert_allclose(r_lin(make(v_xy=v), 0.02), [math.exp(-0.5), math.exp(-1.0), 1.0])
    np.testing.assert_allclose(r_lin(make(v_xy=v), 0.01), [math.exp(-1.0), math.exp(-2.0), 1.0])
    wz = np.array([0.1, -0.05, 0.0])
    np.testing.assert_allclose(r_rot(make(yaw_rate=wz), 0.01), np.exp(-np.array([1, 0.25, 0])))


def test_yaw_term_and_wrap():
    np.testing.assert_allclose(r_yaw(make(yaw=np.array([0.1, 0, 0])), 0.01)[0], math.exp(-1.0))
    # across +-pi the error is 0.02 rad, not ~2 pi
    x = make(cmd_yaw=np.full(N, math.pi - 0.01), yaw=np.full(N, -math.pi + 0.01))
    np.testing.assert_allclose(r_yaw(x, 0.01), math.exp(-(0.02**2) / 0.01), rtol=1e-9)
    assert r_yaw(x, 0.01)[0] > 0.95
    np.testing.assert_allclose(wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi, 0.5])),
                               [math.pi, math.pi, math.pi, 0.5])  # fmt: skip


def test_orientation_height_jpos_by_hand():
    x = make(roll=np.array([0.1, 0, 0.1]), pitch=np.array([0, 0.1, 0.1]))
    np.testing.assert_allclose(r_ori(x, 0.02), np.exp(-np.array([0.5, 0.5, 1.0])))
    x = make(height=np.array([0.3, 0.2, 0.4]), h_ref=np.full(N, 0.3))
    np.testing.assert_allclose(r_h(x, 0.05), np.exp(-np.array([0, 0.2, 0.2])))
    q = np.zeros((N, J))
    q[0, 0] = 0.1  # one joint off by 0.1 -> 0.01 / 0.05
    q[1, :4] = 0.1  # four joints -> summed, 0.04 / 0.05
    np.testing.assert_allclose(r_jpos(make(q=q), 0.05), np.exp(-np.array([0.2, 0.8, 0.0])))


def test_torque_averages_over_substeps():
    tau = np.zeros((N, S, J))
    tau[0, :, 3] = 1.0  # 20 substeps of 1 Nm on one joint
    tau[1, 0, :] = 2.0  # one substep of 2 Nm on all joints: 12 * 4 / 20
    tau[2, :, :] = -1.0  # sign does not matter: 12 joints * 20 / 20
    np.testing.assert_allclose(r_torq(make(tau_sub=tau)), [1.0, 2.4, 12.0])


def test_position_limit_single_substep_and_boundary():
    q = np.zeros((N, S, J))
    q[0, 7, 5] = 1.0 + 1e-9  # one joint, one substep just above
    q[1, :, :] = 1.0  # exactly at the upper limit everywhere: not passed
    q[2, :, :] = -1.0  # exactly at the lower limit
    np.testing.assert_array_equal(r_jerk(make(q_sub=q)), [1.0, 0.0, 0.0])
    q[2, 19, 11] = -1.0 - 1e-9
    np.testing.assert_array_equal(r_jerk(make(q_sub=q)), [1.0, 0.0, 1.0])


def test_velocity_limit_single_substep_both_signs():
    qd = np.zeros((N, S, J))
    qd[0, 3, 2] = -20.0 - 1e-9  # |qd| counts, negative direction too
    qd[1, :, :] = 20.0  # exactly at the limit
    qd[2, :, :] = -20.0
    np.testing.assert_array_equal(r_vjerk(make(qd_sub=qd)), [1.0, 0.0, 0.0])
    qd[1, 0, 0] = 20.0 + 1e-9
    np.testing.assert_array_equal(r_vjerk(make(qd_sub=qd)), [1.0, 1.0, 0.0])


def test_total_is_weighted_sum_of_table3():
    rew, terms = compute_reward(RewardConfig(), make())
    np.testing.assert_allclose(rew, 3 + 1 + 2 + 2 + 0.5 + 0.5)
    assert list(terms) == ["lin", "rot", "yaw", "ori", "h", "jpos", "torq", "jerk", "vjerk"]
    # a mixed case by hand
    v = np.tile([1.0, 0.0], (N, 1))
    v[:, 0] = 0.9
    tau = np.zeros((N, S, J))
    tau[:, :, 0] = 10.0  # r_torq = 100
    q = np.zeros((N, S, J))
    q[:, 0, 0] = 2.0
    rew, terms = compute_reward(RewardConfig(), make(v_xy=v, tau_sub=tau, q_sub=q))
    want = 3 * math.exp(-0.5) + 6 - 0.1 - 0.5
    np.testing.assert_allclose(rew, want)
    np.testing.assert_allclose(terms["torq"], -0.1)
    np.testing.assert_allclose(terms["jerk"], -0.5)
    np.testing.assert_allclose(sum(terms.values()), rew)


def test_clip_at_zero():
    tau = np.full((N, S, J), 100.0)  # r_torq = 12 * 1e4: -120 weighted
    rew, terms = compute_reward(RewardConfig(), make(tau_sub=tau))
    np.testing.assert_array_equal(rew, 0.0)
    assert np.all(sum(terms.values()) < -100)  # terms are reported before the clip
    rew, _ = compute_reward(RewardConfig(clip_at_zero=False), make(tau_sub=tau))
    np.testing.assert_allclose(rew, 9 - 120)


def test_config_weights_and_scales_change_the_result():
    v = np.tile([0.9, 0.0], (N, 1))
    x = make(v_xy=v)
    rew0, _ = compute_reward(RewardConfig(), x)
    cfg = RewardConfig(lin={"scale": 0.01})  # partial: the weight stays 3
    assert cfg.lin.weight == 3.0
    rew1, terms = compute_reward(cfg, x)
    np.testing.assert_allclose(terms["lin"], 3 * math.exp(-1.0))
    np.testing.assert_allclose(rew0 - rew1, 3 * (math.exp(-0.5) - math.exp(-1.0)))
    rew2, terms = compute_reward(RewardConfig(lin={"weight": 0.0}), x)
    assert "lin" not in terms
    np.testing.assert_allclose(rew2, 6.0)
    rew3, _ = compute_reward(RewardConfig(ori={"weight": 10.0}), x)
    np.testing.assert_allclose(rew3 - rew0, 8.0)


def test_config_errors_name_the_field():
    with pytest.raises(ValidationError, match="lin.scale"):
        RewardConfig(lin={"scale": -0.02})
    with pytest.raises(ValidationError, match="rot.scale"):
        RewardConfig(rot={"scale": 0.0})
    with pytest.raises(ValidationError, match="bogus"):
        RewardConfig(bogus={"weight": 1.0})
    with pytest.raises(ValidationError, match="h.wieght"):
        RewardConfig(h={"wieght": 1.0})
    with pytest.raises(ValidationError, match="torq.scale must be None"):
        RewardConfig(torq={"scale": 2.0})
    with pytest.raises(ValidationError, match="jpos.scale must be given"):
        RewardConfig(jpos={"weight": 1.0, "scale": None})
    with pytest.raises(ValidationError, match="extra.nope"):
        RewardConfig(extra={"nope": {"weight": 1.0}})
    with pytest.raises(ValidationError, match="weight"):
        RewardConfig(lin={"weight": float("nan")})


def test_register_extra_term():
    def r_roll_abs(x, scale):
        return np.abs(x.roll)

    register_reward_term("test_roll_abs", r_roll_abs, uses_scale=False, overwrite=True)
    try:
        with pytest.raises(ValueError, match="already registered"):
            register_reward_term("test_roll_abs", r_roll_abs, uses_scale=False)
        cfg = RewardConfig(extra={"test_roll_abs": {"weight": -1.0}}, clip_at_zero=False)
        rew, terms = compute_reward(cfg, make(roll=np.array([0.0, 0.1, 0.2])))
        np.testing.assert_allclose(terms["test_roll_abs"], [0.0, -0.1, -0.2])
        assert list(terms)[-1] == "test_roll_abs"
        assert rew[0] > rew[1] > rew[2]
    finally:
        del REWARD_TERMS["test_roll_abs"]


def test_inputs_shapes_are_checked():
    with pytest.raises(ValueError, match=r"RewardInputs.q_sub must have shape \(3, 20, 12\)"):
        make(q_sub=np.zeros((N, S - 1, J)))
    with pytest.raises(ValueError, match="RewardInputs.cmd_yaw"):
        make(cmd_yaw=np.zeros(N + 1))
    with pytest.raises(ValueError, match="RewardInputs.qd_soft"):
        make(qd_soft=np.zeros(J - 1))


def test_soft_limits_95_percent_about_the_middle():
    lo, hi = np.array([-0.803, -1.047, -2.697]), np.array([0.803, 4.189, -0.916])
    slo, shi, sqd = soft_limits(lo, hi, 21.0)
    np.testing.assert_allclose(shi - slo, 0.95 * (hi - lo))
    np.testing.assert_allclose(0.5 * (slo + shi), 0.5 * (lo + hi))
    np.testing.assert_allclose(sqd, [19.95] * 3)
    assert np.all(slo > lo) and np.all(shi < hi)
    np.testing.assert_allclose(soft_limits(lo, hi, np.array([10, 20, 30]), 0.5)[2], [5, 10, 15])
    with pytest.raises(ValueError, match="ratio"):
        soft_limits(lo, hi, 21.0, ratio=1.5)
