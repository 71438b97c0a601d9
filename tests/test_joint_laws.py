import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hiercontrol.joint_laws import (
    LAWS,
    CubicSpring,
    FixedPD,
    ImpedanceScaling,
    VariableImpedance,
    make_law,
    scale_action,
)
from hiercontrol.types import Reference

LIMITS = np.tile([20.0, 55.0, 55.0], 4)
S = ImpedanceScaling()
unit = st.floats(-1, 1, allow_nan=False)


def ref_sample(n=1, stance=(True, False, False, True), rng=None):
    rng = rng or np.random.default_rng(1)
    return Reference(
        q=rng.uniform(-1, 1, (n, 12)),
        qd=rng.uniform(-5, 5, (n, 12)),
        stance=np.tile(np.array(stance), (n, 1)),
        phase=np.zeros((n, 4)),
    )


def test_eq3_zero_action_is_nominal():
    kp, kd, tau = scale_action(np.zeros((1, 72)), S)
    assert np.allclose(kp, 12.0) and np.allclose(kd, 1.0) and np.allclose(tau, 0.0)


def test_eq3_unit_action_is_maximal():
    kp, kd, tau = scale_action(np.ones((1, 72)), S)
    assert np.allclose(kp, 12.0 * np.exp(1.5))
    assert np.allclose(kd, np.e)
    assert np.allclose(tau, 15.0)


@pytest.mark.parametrize("a", [-0.75, -0.5, -0.2, 0.25, 0.5, 0.9])
def test_eq3_between_the_ends(a):
    """Exponential gains, linear feed-forward: three points (a = -1, 0, 1) do not pin the shape."""
    kp, kd, tau = scale_action(np.full((1, 72), a), S)
    assert np.allclose(kp, 12.0 * np.exp(1.5 * a))  # a = 0.5: 12 e^0.75
    assert np.allclose(kd, 1.0 * np.exp(a))  # a = 0.5: e^0.5
    assert np.allclose(tau, 15.0 * a)  # a = 0.5: 7.5 Nm


def test_eq3_at_one_half():
    kp, kd, tau = scale_action(np.full((1, 72), 0.5), S)
    assert kp[0, 0, 0] == pytest.approx(25.4040, abs=1e-4)  # 12 e^0.75, as a number
    assert kd[0, 0, 0] == pytest.approx(1.648721, abs=1e-6) and tau[0, 1, 11] == 7.5


def test_eq3_layout_stance_then_swing():
    a = np.zeros((1, 72))
    a[0, 0] = 1.0  # kp^ stance, joint 0
    a[0, 12 + 5] = -1.0  # kd^ stance, joint 5
    a[0, 36 + 24 + 11] = 0.5  # tau^ swing, joint 11
    kp, kd, tau = scale_action(a, S)
    assert kp[0, 0, 0] == pytest.approx(12 * np.exp(1.5)) and kp[0, 1, 0] == pytest.approx(12)
    assert kd[0, 0, 5] == pytest.approx(np.exp(-1))
    assert tau[0, 1, 11] == pytest.approx(7.5) and tau[0, 0, 11] == 0


@given(arrays(float, (3, 72), elements=unit), st.integers(0, 71), st.floats(0.01, 0.5))
@settings(max_examples=60, deadline=None)
def test_eq3_monotone(a, i, delta):
    b = a.copy()
    b[:, i] = np.minimum(b[:, i] + delta, 1.0)
    for x, y in zip(scale_action(a, S), scale_action(b, S), strict=True):
        assert np.all(y.reshape(3, -1) >= x.reshape(3, -1) - 1e-12)


@given(arrays(float, (2, 72), elements=st.floats(-50, 50, allow_nan=False)))
@settings(max_examples=60, deadline=None)
def test_eq3_clamped(a):
    kp, kd, tau = scale_action(a, S)
    assert np.all((kp >= 12 * np.exp(-1.5) - 1e-9) & (kp <= 12 * np.exp(1.5) + 1e-9))
    assert np.all((kd >= np.exp(-1) - 1e-12) & (kd <= np.e + 1e-12))
    assert np.all(np.abs(tau) <= 15 + 1e-12)
    assert np.allclose(scale_action(np.clip(a, -1, 1), S)[0], kp)


def test_vi_selects_stance_or_swing_per_leg():
    law = VariableImpedance(LIMITS)
    a = np.zeros((1, 72))
    a[0, 24:36] = 0.2  # stance feed-forward 3 Nm
    a[0, 60:72] = -0.2  # swing feed-forward -3 Nm
    ref = ref_sample()
    q, qd = ref.q.copy(), ref.qd.copy()  # zero tracking error: torque is the feed-forward
    tau = law.torque(q, qd, ref, law.decode(a))
    expect = np.repeat(np.where(ref.stance[0], 3.0, -3.0), 3)
    assert np.allclose(tau[0], expect)


def test_vi_eq2_and_torque_clamp():
    law = VariableImpedance(LIMITS)
    ref = ref_sample()
    params = law.decode(np.zeros((1, 72)))
    q = ref.q - 0.1
    qd = ref.qd + 0.5
    assert np.allclose(law.torque(q, qd, ref, params), 12 * 0.1 - 1 * 0.5)
    big = law.torque(ref.q - 10.0, ref.qd, ref, params)
    assert np.allclose(big, LIMITS)


def test_fixed_pd_offsets():
    law = FixedPD(LIMITS)
    ref = ref_sample(stance=(True, True, True, True))
    a = np.full((1, 12), 0.4)
    tau = law.torque(ref.q, ref.qd, ref, law.decode(a))
    assert np.allclose(tau, 28 * 0.25 * 0.4)
    assert law.decode(np.zeros((1, 12))).q_offset.max() == 0
    with pytest.raises(ValueError, match="kp"):
        FixedPD(LIMITS, kp=-1)


@pytest.mark.parametrize("law", [FixedPD(LIMITS), VariableImpedance(LIMITS)])
def test_affine_form_reproduces_torque(law, rng):
    ref = ref_sample(n=4, rng=rng)
    ref.tau_ff = rng.uniform(-2, 2, (4, 12))
    params = law.decode(rng.uniform(-1, 1, (4, law.action_dim)))
    q, qd = rng.uniform(-1, 1, (4, 12)), rng.uniform(-3, 3, (4, 12))
    af = law.affine(ref, params)
    assert np.allclose(law.clamp(af.bias - af.kp * q - af.kd * qd), law.torque(q, qd, ref, params))


def test_cubic_spring_is_nonlinear_plugin(rng):
    law = CubicSpring(LIMITS, e0=0.2)
    ref = ref_sample()
    params = law.nominal(1)
    assert law.affine(ref, params) is None
    tau = law.torque(ref.q - 0.2, ref.qd, ref, params)
    assert np.allclose(tau, 12 * 0.2 * 2)  # e = e0 doubles the linear spring
    with pytest.raises(ValueError, match="e0"):
        CubicSpring(LIMITS, e0=0)


def test_bad_inputs_name_the_field():
    with pytest.raises(ValueError, match="torque_limits"):
        VariableImpedance(np.ones(11))
    with pytest.raises(ValueError, match="action"):
        VariableImpedance(LIMITS).decode(np.zeros((1, 12)))
    with pytest.raises(ValueError, match="alpha_p"):
        ImpedanceScaling(alpha_p=-1)
    with pytest.raises(ValueError, match="available"):
        make_law("bang-bang", LIMITS)


def test_each_law_describes_itself():
    """metadata() (the exports' law_params), gain_options (--kp/--kd) and encode_gains
    (baseline-gains) come from the law: deployment knows no law by name or type."""
    import json

    from hiercontrol.deploy import BASELINE_GAINS, load_deployment, make_policy
    from hiercontrol.joint_laws import LAWS

    for name, cls in LAWS.items():
        law = make_law(name, LIMITS)
        meta = law.metadata()
        assert json.loads(json.dumps(meta)) == meta and "action_layout" in meta, name
        assert set(cls.gain_options) <= {"kp", "kd"}
    assert FixedPD(LIMITS).metadata() == {"action_layout": "q_offset x12", "kp": 28.0,
                                          "kd": 0.7, "offset_scale": 0.25}  # fmt: skip
    assert VariableImpedance(LIMITS).metadata()["kp0"] == 12.0
    assert CubicSpring(LIMITS, e0=0.2).metadata()["e0"] == 0.2
    # baseline-gains: the law's own encoding of kp 28, kd 0.7 (zeros for fixed PD)
    vi = VariableImpedance(LIMITS)
    params = vi.decode(make_policy("baseline-gains", vi).act(np.zeros((1, 67))))
    np.testing.assert_allclose(params.kp, 28.0)
    np.testing.assert_allclose(params.kd, 0.7)
    assert BASELINE_GAINS["swing_kp"] == 28.0
    pd = FixedPD(LIMITS, kp=30.0)
    assert not make_policy("baseline-gains", pd).act(np.zeros((1, 67))).any()
    with pytest.raises(ValueError, match="kp/kd set the fixed-pd law's gains"):
        load_deployment("nominal", law="cubic-spring", kd=1.0)


@pytest.mark.parametrize("name", list(LAWS))
def test_the_bundle_script_runs_each_laws_own_torque(name, rng):
    """deploy_mujoco.py's torque form on the law's form_params (what the ONNX graph returns) is
    the law's torque, to the bit: the script holds no decode and no law of its own."""
    from hiercontrol.deploy import deploy_mujoco

    law = make_law(name, LIMITS)
    for _ in range(20):
        ref = ref_sample(rng=rng, stance=tuple(rng.random(4) > 0.5))
        ref.tau_ff = rng.uniform(-2, 2, (1, 12))
        params = law.decode(rng.uniform(-1.2, 1.2, (1, law.action_dim)))
        q, qd = ref.q + rng.normal(0, 0.2, (1, 12)), ref.qd + rng.normal(0, 2, (1, 12))
        p = {k: v[0] for k, v in law.form_params(params).items()}
        row = (ref.q[0], ref.qd[0], ref.stance[0], ref.tau_ff[0])
        got = deploy_mujoco.torque(q[0], qd[0], row, p, law.torque_form(), LIMITS)
        np.testing.assert_array_equal(got, law.torque(q, qd, ref, params)[0])
