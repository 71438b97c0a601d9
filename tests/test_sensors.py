"""Sensor model: noise statistics, biases, latency, determinism, privileged pass-through."""

import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.sim.sensors import SensorModel, SensorNoiseConfig
from hiercontrol.types import Measurement

SENSOR_FIELDS = ("imu_quat", "gyro", "accel", "q", "qd", "foot_force")
TRUTH_FIELDS = ("qpos", "qvel", "true_lin_vel", "true_gravity")


def make_meas(n: int = 1, value: float = 0.0) -> Measurement:
    """A measurement whose every entry is ``value`` (privileged fields included)."""
    quat = np.zeros((n, 4))
    quat[:, 0] = 1.0
    full = lambda k: np.full((n, k), value)  # noqa: E731
    return Measurement(
        imu_quat=quat,
        gyro=full(3),
        accel=full(3),
        q=full(12),
        qd=full(12),
        foot_force=full(4),
        qpos=full(19),
        qvel=full(18),
        true_lin_vel=full(3),
        true_gravity=full(3),
    )


def test_none_passes_everything_through_unchanged(rng):
    meas = make_meas(2)
    for f in ("gyro", "accel", "q", "qd", "foot_force"):
        getattr(meas, f)[:] = rng.normal(size=getattr(meas, f).shape)
    out = SensorModel(SensorNoiseConfig.none())(meas)
    for f in SENSOR_FIELDS + TRUTH_FIELDS:
        np.testing.assert_array_equal(getattr(out, f), getattr(meas, f), err_msg=f)


def test_config_is_range_checked_and_closed():
    with pytest.raises(ValidationError):
        SensorNoiseConfig(gyro_noise_std=-0.1)
    with pytest.raises(ValidationError):
        SensorNoiseConfig(latency_ms=200)
    with pytest.raises(ValidationError):
        SensorNoiseConfig(accel_noise=0.1)  # typo: extra fields are rejected
    d = SensorNoiseConfig.default()
    assert d.gyro_noise_std > 0 and d.joint_vel_noise_std > 0 and d.latency_ms >= 1
    assert all(v == 0 for v in SensorNoiseConfig.none().model_dump().values())
    for name, field in SensorNoiseConfig.model_fields.items():
        assert field.description, f"{name} has no description"


def test_same_seed_same_readings_other_seed_differs():
    model = SensorModel(SensorNoiseConfig.default())
    runs = []
    for seed in (3, 3, 4):
        model.reset(seed)
        runs.append(np.concatenate([model(make_meas(2)).gyro for _ in range(5)]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.allclose(runs[0], runs[2])


def test_noise_statistics_match_the_config():
    cfg = SensorNoiseConfig(
        gyro_noise_std=0.02,
        accel_noise_std=0.3,
        joint_pos_noise_std=0.004,
        joint_vel_noise_std=0.5,
        foot_force_noise_std=7.0,
    )
    model = SensorModel(cfg)
    model.reset(0)
    out = model(make_meas(20000))
    for field, std in (
        ("gyro", 0.02),
        ("accel", 0.3),
        ("q", 0.004),
        ("qd", 0.5),
        ("foot_force", 7.0),
    ):
        err = getattr(out, field)
        assert abs(err.mean()) < 0.05 * std, field
        assert err.std() == pytest.approx(std, rel=0.03), field


def test_biases_are_constant_per_env_and_uniform_in_range():
    cfg = SensorNoiseConfig(gyro_bias_range=0.01, accel_bias_range=0.2)
    model = SensorModel(cfg)
    model.reset(1)
    first, second = model(make_meas(5000)), model(make_meas(5000))
    np.testing.assert_array_equal(first.gyro, second.gyro)  # no noise, no walk: constant
    for field, b in (("gyro", 0.01), ("accel", 0.2)):
        bias = getattr(first, field)
        assert np.abs(bias).max() <= b
        assert bias.std() == pytest.approx(b / np.sqrt(3), rel=0.05)  # U[-b, b]


def test_gyro_bias_random_walk_grows_with_sqrt_time():
    walk, dt, steps = 0.01, 0.001, 400
    model = SensorModel(SensorNoiseConfig(gyro_bias_walk=walk), dt=dt)
    model.reset(2)
    for _ in range(steps):
        out = model(make_meas(4000))
    assert out.gyro.std() == pytest.approx(walk * np.sqrt(steps * dt), rel=0.05)


@pytest.mark.parametrize("latency_ms", [0, 1, 3])
def test_latency_delays_by_exactly_k_steps(latency_ms):
    model = SensorModel(SensorNoiseConfig(latency_ms=latency_ms))
    model.reset(0)
    outs = [model(make_meas(1, value=float(t))) for t in range(10)]
    for t, out in enumerate(outs):
        expect = max(t - latency_ms, 0)
        assert out.q[0, 0] == expect and out.gyro[0, 2] == expect and out.foot_force[0, 3] == expect
        # the privileged truth is never delayed
        assert out.qpos[0, 0] == t and out.true_lin_vel[0, 0] == t


def test_privileged_fields_are_the_inputs_own_arrays():
    meas = make_meas(3)
    out = SensorModel(SensorNoiseConfig.default())(meas)
    for f in TRUTH_FIELDS:
        assert getattr(out, f) is getattr(meas, f)
    assert out.q.shape == (3, 12) and out.foot_force.shape == (3, 4)
    assert not np.shares_memory(out.q, meas.q)  # the model never writes into its input


def test_batch_size_change_needs_a_reset_and_latency_must_be_whole_steps():
    model = SensorModel(SensorNoiseConfig.default())
    model(make_meas(2))
    with pytest.raises(ValueError, match="reset"):
        model(make_meas(3))
    model.reset(0)
    assert model(make_meas(3)).q.shape == (3, 12)
    with pytest.raises(ValueError, match="whole number"):
        SensorModel(SensorNoiseConfig(latency_ms=3), dt=0.002)
