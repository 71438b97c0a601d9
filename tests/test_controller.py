import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.controller import MultiRateController, Rates
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.interfaces import Policy, ReferenceGenerator
from hiercontrol.joint_laws import FixedPD, VariableImpedance
from hiercontrol.policies import OBS_DIM, NominalPolicy
from hiercontrol.types import Command, Measurement, Reference

LIMITS = np.tile([20.0, 55.0, 55.0], 4)
Q0 = np.tile([0.0, 0.8, -1.6], 4)


class ConstRef(ReferenceGenerator):
    gait = (0.25, 0.3, 0.3)

    def __init__(self):
        self.calls = 0

    def query(self, t, command):
        self.calls += 1
        n = t.shape[0]
        return Reference(
            q=np.tile(Q0, (n, 1)),
            qd=np.zeros((n, 12)),
            stance=np.ones((n, 4), bool),
            phase=np.zeros((n, 4)),
        )


class CountingPolicy(Policy):
    """k-th call outputs stance feed-forward tau^ = k/100 (so torque reveals which action acts)."""

    obs_dim, action_dim = OBS_DIM, 72

    def __init__(self):
        self.calls = 0

    def act(self, obs):
        a = np.zeros((obs.shape[0], 72))
        a[:, 24:36] = self.calls / 100.0
        self.calls += 1
        return a


def meas(n=1):
    qpos = np.zeros((n, 19))
    qpos[:, 2], qpos[:, 3], qpos[:, 7:] = 0.3, 1.0, Q0
    return Measurement(
        imu_quat=qpos[:, 3:7],
        gyro=np.zeros((n, 3)),
        accel=np.zeros((n, 3)),
        q=qpos[:, 7:],
        qd=np.zeros((n, 12)),
        foot_force=np.full((n, 4), 30.0),
        qpos=qpos,
        qvel=np.zeros((n, 18)),
    )


def make(policy, rates, law=None):
    c = MultiRateController(
        GroundTruthEstimator(),
        ConstRef(),
        law or VariableImpedance(LIMITS),
        policy,
        rates,
    )
    c.reset(meas())
    return c


@pytest.mark.parametrize("latency_ms", [0, 20, 7])
def test_latency_delays_the_action_exactly(latency_ms):
    pol = CountingPolicy()
    c = make(pol, Rates(latency_s=latency_ms / 1000))
    cmd = Command.forward(1.0)
    ff = [c.step(meas(), cmd)[0, 0] for _ in range(100)]
    # the action computed at tick 20k (value k/100 * 15 Nm) acts from tick 20k + latency
    for tick, tau in enumerate(ff):
        k = (tick - latency_ms) // 20
        expect = 0.0 if k < 0 else 15 * k / 100
        assert tau == pytest.approx(expect), (tick, tau, expect)
    assert pol.calls == 5  # 50 Hz over 100 ms


def test_gains_are_delayed_with_the_feedforward():
    class GainPolicy(Policy):
        """Action 0 first, then all ones."""

        obs_dim, action_dim = OBS_DIM, 72
        calls = 0

        def act(self, obs):
            self.calls += 1
            return np.full((obs.shape[0], 72), float(self.calls > 1))

    c = make(GainPolicy(), Rates(latency_s=0.02))
    cmd = Command.forward(0.0)
    m = meas()
    m.q[:] = Q0 - 0.01
    taus = [c.step(m, cmd)[0, 1] for _ in range(45)]
    assert taus[0] == pytest.approx(12 * 0.01)  # the first action acts at once: nothing pending
    assert taus[39] == pytest.approx(12 * 0.01)  # action 0: kp 12, no feed-forward
    assert taus[40] == pytest.approx(12 * np.exp(1.5) * 0.01 + 15)  # all fields switch together


def test_first_action_after_reset_acts_at_once():
    class OnesPolicy(Policy):
        obs_dim, action_dim = OBS_DIM, 72

        def act(self, obs):
            return np.ones((obs.shape[0], 72))

    c = make(OnesPolicy(), Rates(latency_s=0.02))
    m = meas()
    m.q[:] = Q0 - 0.01
    tau = c.step(m, Command.forward(0.0))[0, 1]
    assert tau == pytest.approx(12 * np.exp(1.5) * 0.01 + 15)  # not action 0's kp 12


def test_control_rate_holds_torque_between_ticks():
    c = make(CountingPolicy(), Rates(control_hz=500, policy_hz=50, latency_s=0.0))
    cmd = Command.forward(0.0)
    taus = []
    for i in range(10):
        m = meas()
        m.q[:] = Q0 - 0.001 * (i + 1)  # a new measurement every physics step
        taus.append(c.step(m, cmd).copy())
    assert c.reference.calls == 5
    for i in range(0, 10, 2):  # control ticks: the even physics steps (1 kHz / 500 Hz)
        # action 0 (kp 12, no feed-forward) on the error measured at this tick, not the next
        assert taus[i][0, 1] == pytest.approx(12 * 0.001 * (i + 1)), i
        np.testing.assert_array_equal(taus[i + 1], taus[i], err_msg=f"step {i + 1}")
        if i:
            assert not np.array_equal(taus[i], taus[i - 1]), f"step {i} kept the old torque"


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"control_hz": 300}, "control_hz"),
        ({"policy_hz": 30}, "policy_hz"),
        ({"latency_s": 0.0005}, "latency_s"),
        ({"control_hz": 500, "latency_s": 0.001}, "latency_s"),  # not whole control periods
        ({"latency_s": -0.01}, "latency_s"),
        ({"physics_hz": 0}, "physics_hz"),
    ],
)
def test_bad_rates_name_the_field(kwargs, field):
    with pytest.raises(ValidationError, match=field):
        Rates(**kwargs)


def test_rates_is_one_class_reexported_by_the_controller():
    import hiercontrol.controller
    import hiercontrol.rates

    assert hiercontrol.controller.Rates is hiercontrol.rates.Rates
    r = Rates(policy_hz=100, latency_s=0.007)
    assert (r.policy_decimation, r.latency_steps, r.policy_dt) == (10, 7, pytest.approx(0.01))


def test_policy_and_law_sizes_must_match():
    with pytest.raises(ValueError, match="action_dim"):
        make(NominalPolicy(12), Rates(), law=VariableImpedance(LIMITS))
    c = make(NominalPolicy(12), Rates(), law=FixedPD(LIMITS))
    assert c.step(meas(), Command.forward(0.0)).shape == (1, 12)


def test_step_before_reset_is_an_error():
    c = MultiRateController(
        GroundTruthEstimator(),
        ConstRef(),
        VariableImpedance(LIMITS),
        NominalPolicy(72),
    )
    with pytest.raises(RuntimeError, match="reset"):
        c.step(meas(), Command.forward(0.0))


class FlipRef(ConstRef):
    """All legs in stance before t = 5 ms, in swing after."""

    def query(self, t, command):
        ref = super().query(t, command)
        ref.stance[:] = t[:, None] < 0.005
        return ref


def test_stance_and_swing_sets_switch_between_policy_updates():
    c = MultiRateController(
        GroundTruthEstimator(), FlipRef(), VariableImpedance(LIMITS), CountingPolicy(), Rates()
    )
    c.reset(meas())
    c.policy.calls = 50  # the first action: stance tau^ = 0.5, swing tau^ = 0
    cmd = Command.forward(0.0)
    c.rates = Rates(latency_s=0.0)
    taus = [c.step(meas(), cmd)[0, 0] for _ in range(10)]
    assert taus[:5] == [pytest.approx(7.5)] * 5  # stance set
    assert taus[5:] == [pytest.approx(0.0)] * 5  # swing set, same params, no policy update
    assert c.policy.calls == 51


def test_command_must_match_the_reset_batch():
    c = make(NominalPolicy(72), Rates())
    with pytest.raises(ValueError, match="command has 2 envs"):
        c.step(meas(), Command.forward(1.0, num_envs=2))


def test_reset_forgets_the_previous_episode():
    pol = CountingPolicy()
    c = make(pol, Rates(latency_s=0.02))
    cmd = Command.forward(0.0)
    for _ in range(30):  # action 1 (0.15 Nm feed-forward) is computed at tick 20, due at 40
        c.step(meas(), cmd)
    assert c.ref is not None and pol.calls == 2
    c.reset(meas())  # mid-way through action 1's latency window
    assert c.ref is None and c.state is None
    ff = [c.step(meas(), cmd)[0, 0] for _ in range(45)]
    # action 2 acts at once (a fresh episode has nothing pending), action 3 (tick 20) at tick
    # 40; the previous episode's action 1 (0.15 Nm) never acts
    assert ff == [pytest.approx(15 * 0.02)] * 40 + [pytest.approx(15 * 0.03)] * 5
