"""EKF state estimator: shapes, batching, kinematics, accuracy in the loop, bad input, monitor."""

import dataclasses

import eigenpy
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from hiercontrol.controller import MultiRateController
from hiercontrol.estimators import (
    EKFConfig,
    EKFEstimator,
    GroundTruthEstimator,
    ekf_kernel,
    make_estimator,
)
from hiercontrol.estimators.ekf import FAULTS
from hiercontrol.estimators.ekf_math import leg_chains
from hiercontrol.estimators.metrics import EstimatorErrorMonitor, ObservationErrorTrace
from hiercontrol.evaluation.episode import run_episode
from hiercontrol.joint_laws import make_law
from hiercontrol.policies import NominalPolicy
from hiercontrol.references import StandReference, TrotReference
from hiercontrol.robots import load_robot
from hiercontrol.sim import Simulation
from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig
from hiercontrol.types import Command, Measurement, RobotState

TARGET_VELOCITY_RMSE = 0.10  # m/s, the estimator's target, 1 m/s trot with the default sensor noise


def _law(robot):
    return make_law("fixed-pd", robot.torque_limits, kp=100, kd=3)


def record(robot, seed: int, ticks: int, noise: str = "default"):
    """Measurements (sensor model applied) and references of a trot with ground truth in the
    loop: inputs to feed estimators open loop."""
    ref_gen, law = TrotReference(robot), _law(robot)
    sim, cmd = Simulation(robot), Command.forward(1.0)
    sens = SensorModel(getattr(SensorNoiseConfig, noise)())
    sens.reset(seed)
    q0 = ref_gen.query(np.zeros(1), cmd).q[0]
    meas = sens(sim.reset(q0 + np.random.default_rng(seed).uniform(-0.02, 0.02, 12), [0, 0, 0.3]))
    ctrl = MultiRateController(GroundTruthEstimator(), ref_gen, law, NominalPolicy(12))
    ctrl.reset(meas)
    out = []
    for _ in range(ticks):
        out.append((meas, ctrl.ref))
        sim.step(ctrl.step(meas, cmd))
        meas = sens(sim.measure())
    return out


@pytest.fixture(scope="module")
def streams(a1):
    return [record(a1, seed, 300) for seed in range(3)]


def stack(items):
    """Concatenate batch-of-one containers along the env axis."""
    cls = type(items[0])
    kw = {}
    for f in dataclasses.fields(cls):
        vals = [getattr(m, f.name) for m in items]
        kw[f.name] = None if vals[0] is None else np.concatenate(vals)
    return cls(**kw)


def test_output_is_a_robot_state_like_ground_truth(a1, streams):
    est = EKFEstimator(a1)
    meas, ref = streams[0][0]
    est.reset(meas)
    for meas, ref in streams[0][:50]:
        state = est.update(meas, ref)
    gt = GroundTruthEstimator().update(meas)
    assert isinstance(state, RobotState)
    RobotState(**{f.name: getattr(state, f.name) for f in dataclasses.fields(state)})  # shapes
    for f in dataclasses.fields(state):
        assert getattr(state, f.name).shape == getattr(gt, f.name).shape, f.name
    assert state.contacts.dtype == np.bool_
    np.testing.assert_array_equal(state.q, meas.q)  # the joint readings pass through
    np.testing.assert_allclose(np.linalg.norm(state.base_quat, axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(state.gravity, axis=1), 1.0, atol=1e-9)


def test_batch_of_three_equals_three_batches_of_one(a1, streams):
    batched, singles = EKFEstimator(a1), [EKFEstimator(a1) for _ in range(3)]
    batched.reset(stack([s[0][0] for s in streams]))
    for est, s in zip(singles, streams, strict=True):
        est.reset(s[0][0])
    for t in range(1, 300):
        out = batched.update(stack([s[t][0] for s in streams]), stack([s[t][1] for s in streams]))
        for i, (est, s) in enumerate(zip(singles, streams, strict=True)):
            one = est.update(*s[t])
            for f in ("base_pos", "base_quat", "base_lin_vel", "gravity", "base_ang_vel"):
                np.testing.assert_allclose(
                    getattr(out, f)[i], getattr(one, f)[0], atol=1e-9, err_msg=f"{f} at {t}"
                )
    np.testing.assert_allclose(batched.state_vector[1], singles[1].state_vector[0], atol=1e-9)


def test_same_inputs_give_identical_estimates(a1, streams):
    runs = []
    for _ in range(2):
        est = EKFEstimator(a1)
        est.reset(streams[1][0][0])
        runs.append(np.concatenate([est.update(*mr).base_lin_vel for mr in streams[1][1:]]))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_kinematics_match_pinocchio_frames(a1, rng):
    est = EKFEstimator(a1)
    raw = np.zeros((2, 34))
    raw[:, 6:18] = np.tile([0.0, 0.8, -1.6], 4) + 0.2 * rng.standard_normal((2, 12))
    raw[:, 18:30] = rng.standard_normal((2, 12))
    omega = rng.standard_normal((2, 3))
    fk, twist = est._kinematics(raw, omega)
    np.testing.assert_allclose(fk, a1.foot_positions(raw[:, 6:18]), atol=1e-12)
    eps = 1e-6  # the foot velocity is d/dt fk(q) + omega x fk(q)
    dq = raw[:, 18:30] * eps
    fd = (a1.foot_positions(raw[:, 6:18] + dq) - a1.foot_positions(raw[:, 6:18] - dq)) / (2 * eps)
    np.testing.assert_allclose(twist[..., :3], fd + np.cross(omega[:, None], fk), atol=1e-7)


@pytest.mark.parametrize("name", ["a1", "go1"])
def test_closed_form_leg_kinematics_match_pinocchio(name, rng):
    robot = load_robot(name)
    est = EKFEstimator(robot)
    est._init_one()
    assert est._chains is not None  # both robots' legs are hip about x, thigh and calf about y
    raw = np.zeros((1, 34))
    for _ in range(20):
        raw[0, 6:18] = rng.uniform(robot.q_lower, robot.q_upper)
        raw[0, 18:30] = 5.0 * rng.standard_normal(12)
        omega = rng.standard_normal(3)
        fk, twist = est._kinematics(raw, omega[None])
        kin = np.zeros(36)
        ekf_kernel.leg_kinematics(raw[0], *omega, est._cf, est._ci, kin)
        pos, vel, omg = np.split(kin.reshape(4, 9), 3, axis=1)
        np.testing.assert_allclose(pos, fk[0], rtol=0, atol=1e-14)
        np.testing.assert_allclose(vel, twist[0, :, :3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(omg, twist[0, :, 3:], rtol=0, atol=1e-12)


def _openblas_avx2() -> bool:
    """numpy's BLAS is OpenBLAS on an AVX2 CPU without AVX-512: the kernel the sums copy."""
    from hiercontrol.versions import versions

    blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"].get("name", "")
    return "openblas" in blas and versions()["cpu"].endswith("avx2)")


def test_compiled_step_sums_as_the_libraries_do(rng):
    """The batch-of-one step's covariance arithmetic, bit for bit: numpy's matmul (OpenBLAS, one
    FMA per term), Eigen's LLT and triangular solves, MuJoCo's quaternion steps (the covariance
    is ill-conditioned enough that any other rounding shows at 1e-12 in the recorded run).
    The order copied is OpenBLAS's on AVX2; where numpy's kernel sums otherwise (AVX-512), the
    products may differ by an ulp, so the matmul is held to 4 ulps there and exactly here."""
    for shape_a, shape_b, view in (((6, 6), (6, 6), False), ((6, 6), (5, 8), True)):
        a, b = rng.standard_normal(shape_a), rng.standard_normal(shape_b)
        lhs = a[:, 1:] if view else a  # P H^T: a strided view, as the batched path passes it
        k = lhs.shape[1]
        out = np.zeros(6 * shape_b[1])
        ekf_kernel._matmul(a.reshape(-1), int(view), b.reshape(-1), 0, out, 0, 6, k,
                           shape_b[1], 6, shape_b[1], shape_b[1])  # fmt: skip
        if _openblas_avx2():
            np.testing.assert_array_equal(out.reshape(6, -1), lhs @ b)
        else:
            np.testing.assert_array_max_ulp(out.reshape(6, -1), lhs @ b, maxulp=4)
    for _ in range(20):
        wk = np.zeros(ekf_kernel.WK_SIZE)
        block = np.zeros((10, 10))
        for s in (slice(0, 5), slice(5, 10)):
            m = rng.standard_normal((5, 5))
            block[s, s] = m @ m.T + np.diag(rng.uniform(1e-5, 30.0, 5))
        rhs = rng.standard_normal((10, 8))
        wk[ekf_kernel.BLOCK : ekf_kernel.BLOCK + 100] = block.reshape(-1)
        wk[ekf_kernel.SOLVED : ekf_kernel.SOLVED + 80] = rhs.reshape(-1)
        assert ekf_kernel._cholesky_solve(wk)
        expected = eigenpy.LLT(block).solve(np.asfortranarray(rhs))
        np.testing.assert_array_equal(
            wk[ekf_kernel.SOLVED : ekf_kernel.SOLVED + 80], expected.reshape(-1)
        )
    for _ in range(200):
        q = rng.standard_normal(4)
        q *= (1 + rng.uniform(-1e-9, 1e-9)) / np.linalg.norm(q)
        g, h = 3.0 * rng.standard_normal(3), 0.004
        fs = np.zeros(ekf_kernel.FS_SIZE)
        fs[ekf_kernel.QUAT : ekf_kernel.QUAT + 4] = q
        ekf_kernel.quat_integrate(fs, *g, h)
        rot = np.empty(9)
        mujoco.mju_quatIntegrate(q, g, h)
        mujoco.mju_normalize4(q)
        mujoco.mju_quat2Mat(rot, q)
        np.testing.assert_array_equal(fs[ekf_kernel.QUAT : ekf_kernel.QUAT + 4], q)
        np.testing.assert_array_equal(fs[ekf_kernel.ROT : ekf_kernel.ROT + 9], rot)


def test_leg_chains_refuse_other_kinematics(a1):
    model = pin.Model(a1.pin_model)
    names = a1.joint_names
    fids = [model.getFrameId(f) for f in a1.foot_names]
    assert leg_chains(model, fids, lambda j: 6 + names.index(j)) is not None
    thigh = model.getJointId("FL_thigh_joint")
    model.jointPlacements[thigh] = pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.0, 0.0), np.zeros(3))
    assert leg_chains(model, fids, lambda j: 6 + names.index(j)) is None


def test_covariance_is_symmetric_positive_definite(a1, streams):
    est = EKFEstimator(a1)
    est.reset(streams[2][0][0])
    for mr in streams[2][1:]:
        est.update(*mr)
    cov = est.covariance[0]
    np.testing.assert_allclose(cov, cov.T, atol=1e-15)
    assert np.linalg.eigvalsh(cov).min() > 0


def run_loop(robot, reference, duration, sensors, monitors, cmd=1.0, **ekf):
    law = _law(robot)
    est = EKFEstimator(robot, **ekf)
    res = run_episode(
        robot, est, reference, law, NominalPolicy(12), cmd, duration, sensors=sensors,
        monitors=monitors,
    )  # fmt: skip
    return res, est


def test_standing_robot_estimate_converges(a1):
    sensors = SensorModel(SensorNoiseConfig.default())
    res, est = run_loop(a1, StandReference(a1), 2.0, sensors, [EstimatorErrorMonitor()], cmd=0.0)
    assert not res.fell
    assert res.extra["estimator_velocity_rmse"] < 0.03
    assert res.extra["estimator_height_rmse"] < 0.01
    assert np.abs(est.state_vector[0, 3:6]).max() < 0.05  # at rest at the end
    assert est.health["ok"]


def test_trot_estimate_meets_the_velocity_target(a1):
    sensors = SensorModel(SensorNoiseConfig.default())
    trace = ObservationErrorTrace()
    res, est = run_loop(a1, TrotReference(a1), 3.0, sensors, [EstimatorErrorMonitor(), trace])
    assert not res.fell and res.mean_forward_velocity > 0.5
    assert res.extra["estimator_velocity_rmse"] <= TARGET_VELOCITY_RMSE
    assert all(v == [0] for v in est.health["counts"].values())  # clean sensors: no faults
    # the trace: one row per policy tick (50 Hz), the same error sampled at the policy's rate
    assert trace.trace.shape == (150, 9) and trace.trace.dtype == np.float32
    rmse = np.sqrt((trace.trace[:, :3].astype(float) ** 2).sum(1).mean())
    assert 0.6 < rmse / res.extra["estimator_velocity_rmse"] < 1.6


def test_the_error_trace_of_the_truth_is_zero(a1):
    from hiercontrol.estimators import GroundTruthEstimator

    trace = ObservationErrorTrace()
    run_episode(a1, GroundTruthEstimator(), TrotReference(a1), _law(a1), NominalPolicy(12), 1.0,
                0.5, monitors=[trace])  # fmt: skip
    assert trace.trace.shape == (25, 9) and np.abs(trace.trace).max() < 1e-6


class Faults:
    """Wraps a sensor model and overwrites ``field[:, cols]`` with ``value`` in [start, stop)."""

    def __init__(self, inner, faults):
        self.inner, self.faults = inner, faults

    def reset(self, seed):
        self.inner.reset(seed)
        self.t = 0

    def standing_gyro(self, meas, n):  # the calibration before the start: no faults yet
        return self.inner.standing_gyro(meas, n)

    def __call__(self, meas):
        meas = self.inner(meas)
        kw = {f.name: getattr(meas, f.name) for f in dataclasses.fields(Measurement)}
        for start, stop, field, cols, value in self.faults:
            if start <= self.t < stop:
                kw[field] = kw[field].copy()
                kw[field][:, cols] = value
        self.t += 1
        return Measurement.trusted(**kw)


class FiniteState:
    """Monitor: records whether every estimate was finite, and the error after ``after`` s."""

    def __init__(self, after):
        self.after, self.finite, self.late = after, True, EstimatorErrorMonitor()

    def reset(self, sim, ctrl):
        self.late.reset(sim, ctrl)

    def step(self, sim, ctrl):
        s = ctrl.state
        self.finite &= all(np.isfinite(getattr(s, f)).all() for f in ("base_pos", "base_quat",
                           "base_lin_vel", "base_ang_vel", "gravity", "q", "qd"))  # fmt: skip
        if sim.time < self.after:
            self.late.reset(sim, ctrl)
        else:
            self.late.step(sim, ctrl)
        return False

    def summary(self):
        return {"late_" + k: v for k, v in self.late.summary().items()}


def test_nan_faults_are_flagged_and_the_estimate_recovers(a1):
    nan = float("nan")
    faults = [
        (300, 340, "gyro", [0, 1], nan),
        (600, 650, "accel", [2], nan),
        (900, 920, "q", [4], nan),
        (1100, 1130, "qd", [7], float("inf")),
        (1300, 1310, "accel", [0], 500.0),  # out of range
        (1400, 1410, "gyro", [2], -60.0),
        (1500, 1505, "q", [0], 3.0),  # far outside the hip's limits
        (1600, 1605, "qd", [1], 100.0),
    ]
    sensors = Faults(SensorModel(SensorNoiseConfig.default()), faults)
    watch = FiniteState(after=2.0)
    res, est = run_loop(a1, TrotReference(a1), 3.0, sensors, [watch, EstimatorErrorMonitor()])
    assert not res.fell
    assert watch.finite, "a NaN or inf reached the controller"
    counts = est.health["counts"]
    assert counts["gyro"] == [40 + 10] and counts["accel"] == [50 + 10]
    assert counts["q"] == [20 + 5] and counts["qd"] == [30 + 5]
    assert est.last_reason[0] == "qd"
    assert res.extra["late_estimator_velocity_rmse"] <= TARGET_VELOCITY_RMSE
    assert est.health["ok"]  # no fault on the last tick


def test_faults_show_in_flags_on_the_tick(a1, streams):
    est = EKFEstimator(a1)
    est.reset(streams[0][0][0])
    for mr in streams[0][1:10]:
        est.update(*mr)
    meas, ref = streams[0][10]
    bad = dataclasses.replace(meas, gyro=meas.gyro * np.nan, qd=meas.qd.copy())
    bad.qd[0, 3] = 1e3
    state = est.update(bad, ref)
    assert est.flags[0] == (1 << FAULTS.index("gyro")) | (1 << FAULTS.index("qd"))
    assert est.health["faults_now"] == [["gyro", "qd"]]
    np.testing.assert_array_equal(state.qd, streams[0][9][0].qd)  # the last good reading
    assert np.isfinite(state.base_ang_vel).all()
    est.update(*streams[0][11])
    assert est.flags[0] == 0 and est.health["ok"]


def test_lost_contact_is_flagged_and_bounded(a1, streams):
    est = EKFEstimator(a1)
    est.reset(streams[0][0][0])
    for mr in streams[0][1:200]:
        est.update(*mr)
    meas, _ = streams[0][200]
    state = est.update(*streams[0][200])
    v0 = np.linalg.norm(state.base_lin_vel)
    # lifted and held still by hand for 1 s: no foot on the ground, the IMU at rest
    still = dict(foot_force=np.zeros((1, 4)), gyro=np.zeros((1, 3)))
    airborne = dataclasses.replace(meas, accel=-9.81 * state.gravity, **still)
    for _ in range(1000):
        state = est.update(airborne, None)
    assert est.fault_counts["no_contact"][0] > 0 and est.last_reason[0] == "no_contact"
    assert np.isfinite(est.state_vector).all()
    # no runaway dead reckoning: the weak v = 0 prior pulls the estimate down
    assert np.linalg.norm(state.base_lin_vel) < min(0.5, 0.5 * v0)
    for mr in streams[0][201:300]:
        est.update(*mr)
    assert est.health["ticks_since_contact"] == [0]


def test_a_blown_up_covariance_is_reset(a1, streams):
    est = EKFEstimator(a1)
    est.reset(streams[0][0][0])
    for mr in streams[0][1:100]:
        est.update(*mr)
    est._cov[0, 0, 1, 1] = np.nan  # what a numerical failure would leave behind
    for mr in streams[0][100:108]:
        state = est.update(*mr)
    assert est.fault_counts["covariance_reset"][0] == 1
    assert np.isfinite(est.covariance).all() and np.isfinite(state.base_lin_vel).all()


def test_make_estimator_names_and_errors(a1):
    assert isinstance(make_estimator("ground-truth", a1), GroundTruthEstimator)
    ekf = make_estimator("ekf", a1, orientation="gyro", config=EKFConfig(update_every=2))
    assert isinstance(ekf, EKFEstimator) and ekf.orientation == "gyro"
    with pytest.raises(ValueError, match="ground-truth, ekf"):
        make_estimator("kalman", a1)
    with pytest.raises(ValueError, match="contacts"):
        EKFEstimator(a1, contacts="vision")
    with pytest.raises(ValueError, match="orientation"):
        EKFEstimator(a1, orientation="magnetometer")


def test_monitor_is_exactly_zero_for_ground_truth_and_sees_an_offset(a1):
    law = _law(a1)

    class Offset(GroundTruthEstimator):
        def update(self, meas, ref=None):
            s = super().update(meas, ref)
            return dataclasses.replace(s, base_lin_vel=s.base_lin_vel + [0.3, 0.0, 0.4])

    rmse = []
    for est in (GroundTruthEstimator(), Offset()):
        res = run_episode(
            a1, est, TrotReference(a1), law, NominalPolicy(12), 1.0, 0.5,
            monitors=[EstimatorErrorMonitor()],
        )  # fmt: skip
        rmse.append(res.extra["estimator_velocity_rmse"])
        assert res.extra["estimator_height_rmse"] == 0.0
    assert rmse[0] == 0.0  # compared with the truth of the instant the estimate describes
    assert rmse[1] == pytest.approx(0.5, abs=1e-9)


@pytest.mark.slow
def test_bench_control_names_and_runs_the_ekf():
    from hiercontrol.bench import bench_control

    res = bench_control(estimator="ekf")
    assert res["estimator"] == "ekf" and res["tick_median_us"] > 0
    # the ground-truth tick timed beside it, and the ratios of the two
    assert res["baseline"] == "ground-truth" and res["baseline_tick_p99_us"] > 0
    ratio = res["tick_p99_us"] / res["baseline_tick_p99_us"]
    assert res["tick_p99_to_baseline_ratio"] == pytest.approx(ratio, rel=1e-2)
    assert res["tick_p99_ratio_target_met"] == (ratio <= res["tick_p99_ratio_target"] + 1e-3)
    assert res["tick_cpu_p99_us"] > 0 and res["baseline_controller_policy_step_median_us"] > 0
    with pytest.raises(ValueError, match="unknown estimator"):
        bench_control(estimator="nope")


def test_standing_calibration_takes_out_the_gyro_bias_and_the_heading_drift(a1):
    """The default sensors' gyro bias (up to 0.01 rad/s an axis) is unobservable about the
    vertical: uncalibrated, the heading drifts by it; the standing calibration removes it."""
    from hiercontrol.estimators.ekf_config import EKFConfig, parse_ekf

    yaw = {}
    for cal in (0.0, 1.0):
        sensors = SensorModel(SensorNoiseConfig.default())
        mon = EstimatorErrorMonitor()
        res, est = run_loop(a1, TrotReference(a1), 4.0, sensors, [mon],
                            config=EKFConfig(gyro_calibration_s=cal))  # fmt: skip
        assert not res.fell
        yaw[cal] = abs(res.extra["drift"]["yaw_error_end"])
        if cal:
            b = sensors.gyro_bias[0]
            assert np.abs(est.gyro_bias[0, 2] - b[2]) < 0.002 < abs(b[2])  # the yaw axis's
    assert yaw[1.0] < 0.3 * yaw[0.0]
    assert parse_ekf("gyro_calibration_s=0").gyro_calibration_s == 0.0


def test_calibrate_sets_the_bias_a_reset_starts_from(a1, streams):
    est = EKFEstimator(a1)
    gyro = np.zeros((1, 50, 3)) + np.array([0.01, -0.02, 0.005])
    est.calibrate(gyro)
    est.reset(streams[0][0][0])
    np.testing.assert_allclose(est.gyro_bias, [[0.01, -0.02, 0.005]])
    with pytest.raises(ValueError, match=r"shape \(N, T, 3\)"):
        est.calibrate(np.zeros((50, 3)))
    with pytest.raises(ValueError, match="finite"):
        est.calibrate(np.full((1, 5, 3), np.nan))
    with pytest.raises(ValueError, match="(?s)gyro_calibration_s.*less than or equal to 10"):
        from hiercontrol.estimators.ekf_config import parse_ekf

        parse_ekf("gyro_calibration_s=20")
    with pytest.raises(ValueError, match="unknown key 'gyro'"):
        parse_ekf("gyro=1")
