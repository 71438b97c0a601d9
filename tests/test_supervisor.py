"""The default supervisor's detectors, safe mode and config, on a recorded clean trot.

Each detector stays quiet on the clean trot (the shipped policy at 1 m/s, ground truth) and
fires on a corrupted copy of it at the tick the corruption allows.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.interfaces import SupervisorInput
from hiercontrol.rates import Rates
from hiercontrol.supervisor import DefaultSupervisor, SafeModeConfig, SupervisorConfig
from hiercontrol.supervisor.detectors import (
    HEIGHT_PHASE,
    EstimatorGate,
    Fall,
    Imu,
    Motor,
    NonFinite,
    PolicyAge,
    Saturation,
    Tracking,
)
from hiercontrol.supervisor.detectors import Encoders as EncoderDetector
from hiercontrol.supervisor.recorder import TickRecorder
from hiercontrol.supervisor.safe_mode import SafeMode
from hiercontrol.types import Command

RATES = Rates()
AT = 300  # the tick a corruption starts


@pytest.fixture(scope="module")
def trot():
    """(first measurement, the ticks of 0.6 s of a clean trot at 1 m/s)."""
    from hiercontrol.controller import MultiRateController
    from hiercontrol.deploy import load_deployment
    from hiercontrol.estimators import GroundTruthEstimator
    from hiercontrol.sim import Simulation
    from hiercontrol.types import Command

    dep = load_deployment("default")
    rec = TickRecorder()
    reference = dep.reference("trot", 1.0)
    ctrl = MultiRateController(GroundTruthEstimator(), reference, dep.law, dep.policy, dep.rates,
                               supervisor=rec)  # fmt: skip
    sim = Simulation(dep.robot)
    cmd = Command.forward(1.0)
    meas = sim.reset(reference.query(np.zeros(1), cmd).q[0], np.array([0, 0, reference.gait[2]]))
    ctrl.reset(meas)
    for _ in range(600):
        sim.step(ctrl.step(meas, cmd))
        meas = sim.measure()
    return rec.meas0, rec.ticks, dep.robot


def meas_edit(x: SupervisorInput, **fields) -> SupervisorInput:
    return dataclasses.replace(x, meas=dataclasses.replace(x.meas, **fields))


def state_edit(**fields):
    """An edit setting the estimate's ``fields``."""
    return lambda i, x: dataclasses.replace(x, state=dataclasses.replace(x.state, **fields))


def batch_of_two(c):
    """Container ``c`` with its one env repeated."""
    values = {f.name: getattr(c, f.name) for f in dataclasses.fields(c)}
    return type(c)(**{k: None if v is None else np.repeat(v, 2, 0) for k, v in values.items()})


def first_fire(detector, trot, edit=None, config=None):
    """The first tick ``detector`` (a class) fires on the trot with ``edit(i, tick)`` applied
    from :data:`AT` on; None when it never does."""
    meas0, ticks, robot = trot
    det = detector(robot, config or SupervisorConfig())
    det.reset(meas0, RATES)
    for i, x in enumerate(ticks):
        if edit is not None and i >= AT:
            x = edit(i, x)
        if det.check(x) is not None:
            return i
    return None


@pytest.mark.parametrize("detector", [EncoderDetector, Motor, Imu, EstimatorGate, PolicyAge,
                                      NonFinite, Fall, Saturation, Tracking])  # fmt: skip
def test_every_detector_is_quiet_on_a_clean_trot(trot, detector):
    assert first_fire(detector, trot) is None


def test_the_supervisor_passes_the_clean_trot_through_untouched(trot):
    meas0, ticks, robot = trot
    sup = DefaultSupervisor(robot)
    sup.reset(meas0, RATES)
    assert all(sup.step(x) is x.tau for x in ticks)
    assert not sup.tripped.any() and sup.record() == {"fired": False, "reason": None,
                                                      "tick": None, "time": None}  # fmt: skip


def _set(field: str, j: int, value):
    def edit(i, x):
        a = getattr(x.meas, field).copy()
        a[:, j] = value(a[:, j]) if callable(value) else value
        return meas_edit(x, **{field: a})

    return edit


def test_encoder_range_jump_and_nan_fire_at_once(trot):
    calf, hip = 2, 0
    assert first_fire(EncoderDetector, trot, _set("q", calf, 0.0)) == AT  # a lost encoder
    assert first_fire(EncoderDetector, trot, _set("q", hip, lambda v: v + 0.1)) == AT  # jump
    assert first_fire(EncoderDetector, trot, _set("q", hip, np.nan)) == AT


def test_a_stuck_encoder_fires_once_the_joint_should_have_moved(trot):
    held = trot[1][AT].meas.q[:, 1].copy()

    def stuck(i, x):
        return _set("qd", 1, 0.0)(i, _set("q", 1, held)(i, x))

    at = first_fire(EncoderDetector, trot, stuck)
    assert at == AT + round(SupervisorConfig().stuck_s / RATES.physics_dt)


def test_a_joint_at_rest_under_a_steady_torque_is_not_stuck(trot):
    meas0, ticks, robot = trot
    zero, x = np.zeros((1, 12)), ticks[AT]
    still = meas_edit(dataclasses.replace(x, ref=dataclasses.replace(x.ref, qd=zero)), qd=zero)
    det = EncoderDetector(robot, SupervisorConfig())
    det.reset(still.meas, RATES)
    assert all(det.check(still) is None for _ in range(100))
    pushed = dataclasses.replace(still, tau=still.tau + 3.0)  # the torque changed: it moves
    assert det.check(pushed) is not None and det.faulty.all()


def test_a_frozen_or_lost_imu_fires(trot):
    meas_at = trot[1][AT].meas

    def frozen(i, x):
        return meas_edit(x, imu_quat=meas_at.imu_quat, gyro=meas_at.gyro, accel=meas_at.accel)

    at = first_fire(Imu, trot, frozen)
    assert at == AT + round(SupervisorConfig().imu_frozen_s / RATES.physics_dt)
    assert first_fire(Imu, trot, _set("gyro", 0, np.nan)) == AT
    assert first_fire(Imu, trot, lambda i, x: meas_edit(x, imu_quat=np.zeros((1, 4)))) == AT


class FakeGated:
    """An estimator that reports a filter's health."""

    def __init__(self, innovation: float, velocity_std: float):
        self.innovation = np.array([innovation])
        self.velocity_std = np.full((1, 3), velocity_std)


def test_the_estimator_gate_needs_a_lasting_innovation_or_a_wide_covariance(trot):
    c = SupervisorConfig()
    ticks = round(c.innovation_s / RATES.physics_dt)
    for est, want in ((FakeGated(2 * c.innovation_gate, 0.1), AT + ticks - 1),
                      (FakeGated(0.5 * c.innovation_gate, 0.1), None),
                      (FakeGated(1.0, 2 * c.velocity_std_gate), AT),
                      (FakeGated(np.nan, 0.1), AT + ticks - 1)):  # fmt: skip
        with_est = lambda i, x, e=est: dataclasses.replace(x, estimator=e)  # noqa: E731
        assert first_fire(EstimatorGate, trot, with_est) == want


def test_the_ekf_innovation_leaves_its_gate_when_the_accelerometer_contradicts_the_legs(a1):
    from hiercontrol.estimators import EKFEstimator
    from hiercontrol.sim import Simulation
    from hiercontrol.types import Reference

    q0 = np.tile([0.0, 0.8, -1.5], 4)
    meas = Simulation(a1).reset(q0, np.array([0.0, 0.0, 0.3]))
    ref = Reference(q=q0[None], qd=np.zeros((1, 12)), stance=np.ones((1, 4), bool),
                    phase=np.zeros((1, 4)))  # fmt: skip
    ekf = EKFEstimator(a1, contacts="reference")
    ekf.reset(meas)
    assert ekf.innovation.shape == (1,) and ekf.velocity_std.shape == (1, 3)
    gate = EstimatorGate(a1, SupervisorConfig())
    gate.reset(meas, RATES)
    fired = []
    for i in range(500):
        m = meas if i < 200 else dataclasses.replace(meas, accel=meas.accel + [[60.0, 0.0, 0.0]])
        state = ekf.update(m, ref)
        tick = SupervisorInput(i, i * 1e-3, m, state, ref, None, None, np.zeros((1, 12)), 0, ekf)
        if gate.check(tick) is not None:
            fired.append(i)
    assert fired and 300 <= fired[0] < 400, fired[:1]  # 0.1 s over the gate after the bias


def test_a_policy_two_periods_late_fires(trot):
    limit = 2 * RATES.policy_decimation
    late = lambda age: lambda i, x: dataclasses.replace(x, policy_age=age)  # noqa: E731
    assert first_fire(PolicyAge, trot, late(limit - 1)) is None
    assert first_fire(PolicyAge, trot, late(limit)) == AT


@pytest.mark.parametrize("where", ["state.base_lin_vel", "ref.q", "params.kp", "action", "torques"])
def test_a_non_finite_value_between_estimator_and_torques_fires(trot, where):
    def edit(i, x):
        owner, _, name = where.partition(".")
        if owner == "torques":
            return dataclasses.replace(x, tau=np.full_like(x.tau, np.nan))
        if owner == "action":
            return dataclasses.replace(x, action=np.full_like(x.action, np.inf))
        obj = getattr(x, owner)
        bad = getattr(obj, name).copy()
        bad.flat[0] = np.nan
        return dataclasses.replace(x, **{owner: dataclasses.replace(obj, **{name: bad})})

    assert first_fire(NonFinite, trot, edit) == AT


def test_a_fall_in_progress_fires_on_tilt_height_or_rate(trot):
    tilt = np.radians(50.0)
    tilted = [[np.sin(tilt), 0.0, -np.cos(tilt)]]
    lying = np.tile([0.0, 1.3, -2.69], 4)[None]  # folded: the trunk 11 cm up
    spin = np.array([[16.0, 0.0, 0.0]])  # rad/s
    assert first_fire(Fall, trot, state_edit(gravity=np.array(tilted))) == AT
    assert first_fire(Fall, trot, state_edit(base_ang_vel=spin)) == AT
    # the height at its next refresh: every HEIGHT_EVERY ticks from HEIGHT_PHASE on, off the
    # policy tick (AT is one)
    assert AT % RATES.policy_decimation == 0 and HEIGHT_PHASE % RATES.policy_decimation != 0
    assert first_fire(Fall, trot, state_edit(q=lying)) == AT + HEIGHT_PHASE


def test_torque_saturation_fires_only_when_held(trot):
    c, lim = SupervisorConfig(), trot[2].torque_limits
    hold = round(c.saturation_s / RATES.physics_dt)

    def saturate(upto):
        def edit(i, x):
            tau = x.tau.copy()
            tau[:, 1] = lim[1] if i < AT + upto else 0.0
            return dataclasses.replace(x, tau=tau)

        return edit

    assert first_fire(Saturation, trot, saturate(hold - 1)) is None
    assert first_fire(Saturation, trot, saturate(hold)) == AT + hold - 1


ON_TARGET = SupervisorConfig(tracking_error=0.5)  # the tracking detector is off by default


def test_the_clean_trot_reads_the_torque_it_commanded(trot):
    # the motors' readings answer the last tick's command (torque limits clamp both alike)
    ticks = trot[1]
    assert all(x.meas.tau is not None for x in ticks)
    for prev, x in zip(ticks[:-1], ticks[1:], strict=True):
        np.testing.assert_allclose(x.meas.tau, prev.tau, atol=1e-9)


def _dead_motor(j: int, wobble: float, share: float = 0.0):
    """From :data:`AT` on, joint ``j``'s motor delivers ``share`` of the command while the
    joint's reading moves ``wobble`` rad about where it was at :data:`AT`."""
    held: list[np.ndarray] = []

    def edit(i, x):
        tau, q = x.meas.tau.copy(), x.meas.q.copy()
        if not held:
            held.append(q[:, j].copy())
        tau[:, j] *= share
        q[:, j] = held[0] + wobble * np.sin(0.05 * (i - AT))
        return meas_edit(x, tau=tau, q=q)

    return edit


def test_a_motor_short_of_its_command_fires_once_held(trot):
    c = SupervisorConfig()
    hold = round(c.motor_s / RATES.physics_dt)
    fired = first_fire(Motor, trot, _dead_motor(2, 0.1))
    assert fired is not None and AT + hold - 1 <= fired <= AT + 60
    assert first_fire(Motor, trot, _dead_motor(2, 0.1, share=0.5)) is None  # half: a weak motor
    assert first_fire(Motor, trot, _dead_motor(2, 0.1), c.model_copy(
        update={"motor_share": 0.0})) is None  # off  # fmt: skip


def test_a_dead_motor_on_a_still_joint_is_a_locked_one(trot):
    # a locked joint reads no torque either; it fires as locked, or not at all with the policy
    # stop off (the safe mode's damped stop at speed onto a locked leg strikes a hip)
    meas0, ticks, robot = trot
    det = Motor(robot, SupervisorConfig())
    det.reset(meas0, RATES)
    edit, fired = _dead_motor(2, 0.002), None
    for i, x in enumerate(ticks):
        if det.check(edit(i, x) if i >= AT else x) is not None:
            fired = i
            break
    assert fired is not None and det.locked[0] and "held still (locked)" in det.describe(0)
    off = SupervisorConfig(locked_stop_s=0.0)
    assert first_fire(Motor, trot, _dead_motor(2, 0.002), off) is None
    det.reset(meas0, RATES)  # a loose joint is loose, not locked
    assert first_fire(Motor, trot, _dead_motor(2, 0.1)) is not None


STOP = SupervisorConfig(locked_stop_s=0.1, locked_stand_s=0.05)


def _run(sup, ticks, edit):
    """Step ``sup`` through ``ticks`` (``edit`` from :data:`AT` on): torques and the command
    scales it gave before each tick."""
    taus, scales = [], []
    for i, x in enumerate(ticks):
        scales.append(sup.command_scale())
        x = edit(i, x) if i >= AT else x
        taus.append((sup.step(x), x.tau))
    return taus, scales


def test_a_locked_joint_has_the_policy_stop_the_gait_then_the_safe_mode(trot):
    meas0, ticks, robot = trot
    sup = DefaultSupervisor(robot, STOP)
    sup.reset(meas0, RATES)
    taus, scales = _run(sup, ticks, _dead_motor(2, 0.002))
    rec = sup.record()
    t0 = rec["tick"]
    assert rec["reason"] == "motor" and rec["policy_stop"] and rec["escalation"] is None
    stop, end = round(0.1 / RATES.physics_dt), round(0.15 / RATES.physics_dt)
    assert all(s is None for s in scales[: t0 + 1])
    # the command ramps to zero over locked_stop_s and stays there
    assert scales[t0 + 1][0] == pytest.approx(1 - 1 / stop) and scales[t0 + stop][0] == 0.0
    assert scales[-1][0] == 0.0
    # the law's torques pass through the stop and the stand, then the safe mode's
    assert all(np.array_equal(out, law) for out, law in taus[: t0 + end])
    assert not any(np.array_equal(out, law) for out, law in taus[t0 + end :])
    assert sup.phase(0, t0 + 1) == "policy_stop" and sup.phase(0, t0 + stop) == "stand"
    assert sup.phase(0, t0 + end) == "damping"
    cmd = sup.command(Command.forward(1.0))
    assert cmd.v_xy[0, 0] == 0.0 and Command.forward(1.0).v_xy[0, 0] == 1.0


def test_a_second_locked_joint_in_a_policy_stop_starts_the_safe_mode(trot):
    # the locked joint the stop is for keeps firing and is no reason; another one is
    meas0, ticks, robot = trot
    sup = DefaultSupervisor(robot, STOP)
    sup.reset(meas0, RATES)
    calf, thigh = _dead_motor(2, 0.002), _dead_motor(10, 0.002)
    _run(sup, ticks, lambda i, x: thigh(i, calf(i, x)) if i >= AT + 40 else calf(i, x))
    rec = sup.record()
    assert rec["policy_stop"] and "FR_calf" in rec["detail"]
    assert rec["escalation"].startswith("motor: RL_thigh held still")
    only = DefaultSupervisor(robot, STOP)
    only.reset(meas0, RATES)
    _run(only, ticks, calf)
    assert only.record()["escalation"] is None


def test_another_fault_in_a_policy_stop_starts_the_safe_mode_at_once(trot):
    meas0, ticks, robot = trot
    sup = DefaultSupervisor(robot, STOP)
    sup.reset(meas0, RATES)
    locked, tilt = _dead_motor(2, 0.002), state_edit(
        gravity=np.array([[np.sin(0.8), 0.0, -np.cos(0.8)]]))  # fmt: skip
    taus, _ = _run(sup, ticks, lambda i, x: tilt(i, locked(i, x)) if i >= AT + 40 else locked(
        i, x))  # fmt: skip
    rec = sup.record()
    assert rec["policy_stop"] and rec["escalation"].startswith("fall: tilt")
    assert np.array_equal(*taus[AT + 39]) and not np.array_equal(*taus[AT + 40])
    assert sup.phase(0, AT + 40) == "damping"


def test_without_torque_readings_the_motor_detector_is_quiet(trot):
    assert first_fire(Motor, trot, lambda i, x: meas_edit(x, tau=None)) is None


def test_the_tracking_detector_is_off_by_default(trot):
    assert SupervisorConfig().tracking_error == 0.0

    def lost(i, x):  # a loose calf: far off its target and moving
        q = x.meas.q.copy()
        q[:, 2] = x.ref.q[:, 2] + 1.0 + 0.1 * np.sin(0.1 * i)
        return meas_edit(x, q=q)

    assert first_fire(Tracking, trot, lost) is None
    assert first_fire(Tracking, trot, lost, ON_TARGET) is not None


def test_a_joint_off_its_target_fires_only_when_held(trot):
    c = ON_TARGET
    hold = round(c.tracking_s / RATES.physics_dt)

    def off(upto, by=c.tracking_error + 0.05):
        def edit(i, x):  # the FR calf reads `by` away from its reference: locked or unpowered
            q = x.meas.q.copy()
            q[:, 2] = x.ref.q[:, 2] + (by if i < AT + upto else 0.0)
            return meas_edit(x, q=q)

        return edit

    assert first_fire(Tracking, trot, off(hold - 1), c) is None
    assert first_fire(Tracking, trot, off(hold), c) == AT + hold - 1
    assert first_fire(Tracking, trot, off(10 * hold, by=c.tracking_error - 0.05), c) is None


def test_a_joint_held_still_off_its_target_is_left_to_the_policy(trot):
    # a locked actuator: the reading stays (true) where it stopped, the target moves 0.8 away
    held = trot[1][AT].meas.q[:, 2].copy()

    def stopped(wobble):
        def edit(i, x):
            q, r = x.meas.q.copy(), x.ref.q.copy()
            q[:, 2] = held + wobble * np.sin(0.1 * (i - AT))
            r[:, 2] = held + 0.8
            return dataclasses.replace(meas_edit(x, q=q), ref=dataclasses.replace(x.ref, q=r))

        return edit

    assert first_fire(Tracking, trot, stopped(0.002), ON_TARGET) is None  # rattling: locked
    assert first_fire(Tracking, trot, stopped(0.1), ON_TARGET) is not None  # moving: loose


def test_tracking_targets_the_laws_offset_of_the_active_set(trot):
    # a law whose offset moves the target (fixed PD): a reading at the offset target is on it
    offset = 0.8

    def shifted(i, x):
        q_off = np.zeros_like(x.params.q_offset)
        q_off[:, 0, 2] = q_off[:, 1, 2] = offset
        q = x.meas.q.copy()
        q[:, 2] = x.ref.q[:, 2] + offset
        return dataclasses.replace(meas_edit(x, q=q), params=dataclasses.replace(
            x.params, q_offset=q_off))  # fmt: skip

    assert first_fire(Tracking, trot, shifted, ON_TARGET) is None


def test_trip_state_is_per_env_and_reset_clears_it(trot):
    meas0, ticks, robot = trot
    two = batch_of_two
    sup = DefaultSupervisor(robot)
    sup.reset(two(meas0), RATES)
    for i, x in enumerate(ticks[: AT + 1]):
        meas, state, ref, params = (two(o) for o in (x.meas, x.state, x.ref, x.params))
        if i == AT:
            meas.q[1, 2] = 0.0  # env 1's FR calf encoder is lost
        tau = np.repeat(x.tau, 2, 0)
        out = sup.step(dataclasses.replace(x, meas=meas, state=state, ref=ref, params=params,
                                           action=np.repeat(x.action, 2, 0), tau=tau))  # fmt: skip
    assert sup.tripped.tolist() == [False, True]
    np.testing.assert_array_equal(out[0], tau[0])
    assert out[1, 2] == 0.0  # the faulty joint is left unpowered
    rec = sup.record(1)
    assert rec["reason"] == "encoder" and rec["tick"] == AT and "FR_calf" in rec["detail"]
    sup.reset(two(meas0), RATES)
    assert not sup.tripped.any()


def test_the_safe_mode_damps_then_ramps_its_stiffness_without_a_jump(a1):
    c = SafeModeConfig()
    mode = SafeMode(a1, c)
    mode.reset(1)
    dt, q, qd = 1e-3, np.tile([0.0, 0.9, -1.8], 4)[None], np.full((1, 12), 0.5)
    none = np.zeros((1, 12), bool)
    t = np.arange(0, c.damping_s + c.crouch_s + c.hold_s + 2 * c.ramp_s + 0.2, dt)
    share = mode.stiffness_share(t)
    tau = np.concatenate([mode.torque(np.array([s]), q, qd, none) for s in t])
    damping = t < c.damping_s
    assert not share[damping].any()
    np.testing.assert_allclose(tau[damping], np.broadcast_to(-c.kd * qd, tau[damping].shape))
    assert np.abs(np.diff(share)).max() <= dt / c.ramp_s + 1e-9  # the ramp, never a step
    assert np.abs(np.diff(tau, axis=0)).max() < 0.5  # Nm per tick, the crouch included
    assert share.max() == 1.0 and share[-1] == 0.0  # up to the crouch's, back to damping only
    phases = [mode.phase(s) for s in (0.0, c.damping_s + 0.01, t[-1])]
    assert phases == ["damping", "crouch", "rest"]
    faulty = none.copy()
    faulty[0, 4] = True
    assert mode.torque(np.array([c.damping_s + 0.5]), q, qd, faulty)[0, 4] == 0.0


def test_config_errors_name_the_field_and_its_range(a1):
    from hiercontrol.overrides import format_validation_error

    for kwargs, text in (({"jump_speed": -1.0}, "jump_speed: Input should be greater than 0"),
                         ({"max_tilt_deg": 200},
                          "max_tilt_deg: Input should be less than or equal to 180"),
                         ({"stuck_s": 0.0}, "stuck_s: Input should be greater than 0"),
                         ({"speed": 1.0}, "speed: unknown key")):  # fmt: skip
        with pytest.raises(ValidationError) as e:
            SupervisorConfig(**kwargs)
        line = format_validation_error(e.value)
        assert line.startswith(text) and "\n" not in line
    with pytest.raises(ValidationError, match=r"ramp_s must be <= crouch_s=0.5"):
        SafeModeConfig(crouch_s=0.5, ramp_s=0.6)
    with pytest.raises(ValueError, match=r"safe_mode.lying_pose: -3 rad is outside FR_calf_joint"):
        DefaultSupervisor(a1, SupervisorConfig(safe_mode=SafeModeConfig(lying_pose=(0, 1.2, -3))))


def test_the_ekf_innovation_of_one_robot_is_the_batched_one(a1):
    """The batch-of-one filter step reports the same innovation as the batched step."""
    from hiercontrol.estimators import EKFEstimator
    from hiercontrol.sim import Simulation
    from hiercontrol.types import Reference

    q0 = np.tile([0.0, 0.8, -1.5], 4)
    meas = Simulation(a1).reset(q0, np.array([0.0, 0.0, 0.3]))
    one, both = EKFEstimator(a1, contacts="reference"), EKFEstimator(a1, contacts="reference")
    arrays = [f.name for f in dataclasses.fields(meas)
              if isinstance(getattr(meas, f.name), np.ndarray)]  # fmt: skip
    pair = dataclasses.replace(meas, **{k: np.concatenate([getattr(meas, k)] * 2) for k in arrays})
    ref1 = Reference(q=q0[None], qd=np.zeros((1, 12)), stance=np.ones((1, 4), bool),
                     phase=np.zeros((1, 4)))  # fmt: skip
    ref2 = Reference(q=np.stack([q0] * 2), qd=np.zeros((2, 12)), stance=np.ones((2, 4), bool),
                     phase=np.zeros((2, 4)))  # fmt: skip
    one.reset(meas)
    both.reset(pair)
    for i in range(40):
        push = [[3.0 * (i > 20), 0.0, 0.0]]
        m1 = dataclasses.replace(meas, accel=meas.accel + push)
        m2 = dataclasses.replace(pair, accel=pair.accel + push)
        one.update(m1, ref1)
        both.update(m2, ref2)
        np.testing.assert_allclose(one.innovation, both.innovation[:1], rtol=1e-9, atol=1e-9)
    assert one.innovation[0] > 0


def _tick_of_two(x: SupervisorInput) -> SupervisorInput:
    two, est = batch_of_two, x.estimator
    if isinstance(est, FakeGated):  # the same health for both envs
        est = FakeGated(float(est.innovation[0]), 0.0)
        est.velocity_std = np.repeat(x.estimator.velocity_std, 2, 0)
        est.innovation = np.repeat(x.estimator.innovation, 2, 0)
    return dataclasses.replace(x, meas=two(x.meas), state=two(x.state), ref=two(x.ref),
                               params=two(x.params), tau=np.repeat(x.tau, 2, 0),
                               action=None if x.action is None else np.repeat(x.action, 2, 0),
                               estimator=est)  # fmt: skip


def _corruptions(trot) -> dict:
    """Edits (from :data:`AT` on) that each trip one detector, for the two-paths check."""
    lim, meas_at = trot[2].torque_limits, trot[1][AT].meas
    held_q = meas_at.q[:, 1].copy()

    def saturate(i, x):
        tau = x.tau.copy()
        tau[:, 1] = lim[1]
        return dataclasses.replace(x, tau=tau)

    return {
        "encoder_lost": _set("q", 2, 0.0),
        "encoder_jump": _set("q", 0, lambda v: v + 0.1),
        "encoder_nan": _set("q", 0, np.nan),
        "encoder_stuck": lambda i, x: _set("qd", 1, 0.0)(i, _set("q", 1, held_q)(i, x)),
        "imu_frozen": lambda i, x: meas_edit(
            x, imu_quat=meas_at.imu_quat, gyro=meas_at.gyro, accel=meas_at.accel
        ),  # fmt: skip
        "imu_nan": _set("gyro", 0, np.nan),
        "imu_not_unit": _set("imu_quat", 0, lambda v: v * 1.2),
        "gate": lambda i, x: dataclasses.replace(x, estimator=FakeGated(2e3, 0.1)),
        "gate_std": lambda i, x: dataclasses.replace(x, estimator=FakeGated(1.0, np.nan)),
        "tilt": state_edit(gravity=np.array([[np.sin(0.8), 0.0, -np.cos(0.8)]])),
        "spin": state_edit(base_ang_vel=np.array([[0.0, 15.5, 0.0]])),
        "saturation": saturate,
        "nan_torque": lambda i, x: dataclasses.replace(x, tau=np.full_like(x.tau, np.nan)),
        "motor": _dead_motor(2, 0.1),
    }


@pytest.mark.parametrize("kind", ["encoder_lost", "encoder_jump", "encoder_nan", "encoder_stuck",
                                  "imu_frozen", "imu_nan", "imu_not_unit", "gate", "gate_std",
                                  "tilt", "spin", "saturation", "nan_torque",
                                  "motor"])  # fmt: skip
def test_one_env_trips_as_a_batch_does(trot, kind):
    """The detectors' one-env path (Python floats) and the batched one (numpy) trip at the same
    tick for the same reason, with the same detail and safe-mode torques."""
    meas0, ticks, robot = trot
    edit = _corruptions(trot)[kind]
    one, two = DefaultSupervisor(robot), DefaultSupervisor(robot)
    one.reset(meas0, RATES)
    two.reset(batch_of_two(meas0), RATES)
    for i, x in enumerate(ticks):
        if i >= AT:
            x = edit(i, x)
        tau1, tau2 = one.step(x), two.step(_tick_of_two(x))
        same = np.array_equal(tau1, tau2[:1], equal_nan=True)
        assert same and np.array_equal(tau2[0], tau2[1], equal_nan=True), i
    rec = one.record(0)
    assert rec["fired"] and rec["tick"] >= AT, rec
    assert rec == two.record(0) == two.record(1)
    for d1, d2 in zip(one.detectors, two.detectors, strict=True):
        assert d1.describe(0) == d2.describe(0) == d2.describe(1), d1.name


def test_the_tick_recorder_keeps_every_tick_and_hands_it_on(trot):
    meas0, ticks, robot = trot
    inner = DefaultSupervisor(robot)
    rec = TickRecorder(inner)
    rec.reset(meas0, RATES)
    lost = [meas_edit(x, q=np.where(np.arange(12) == 2, 0.0, x.meas.q)) for x in ticks[:5]]
    outs = [rec.step(x) for x in ticks[:AT] + lost]
    assert rec.ticks == ticks[:AT] + lost and rec.tripped.tolist() == [True]
    assert rec.record()["reason"] == "encoder" and rec.phase(0, AT) == inner.phase(0, AT)
    assert outs[0] is ticks[0].tau and not np.array_equal(outs[-1], lost[-1].tau)
