"""Sensor noise, bias and latency between the simulator and the controller.

:class:`SensorModel` implements the ``SensorHook`` protocol of the episode loop
(:mod:`hiercontrol.evaluation.episode`): the sensor fields of a
:class:`~hiercontrol.types.Measurement` become noisy, biased and delayed;
the privileged truth fields (``qpos``, ``qvel``, ``true_lin_vel``, ``true_gravity``) pass through
unchanged and undelayed, for the ground-truth estimator and the metrics. Training never uses it.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hiercontrol.types import Measurement

#: delayed with the rest; the motors' torque readings (``tau``) carry no noise model
_SENSOR_FIELDS = ("imu_quat", "gyro", "accel", "q", "qd", "foot_force", "tau")


class SensorNoiseConfig(BaseModel):
    """Noise, bias and latency of the A1's proprioceptive sensors (SI units, std per sample).

    Unitree publishes no IMU or encoder noise figures for the A1; :meth:`default` takes values
    typical of the consumer MEMS IMUs such robots carry (Bosch BMI088 class: gyro noise density
    about 0.014 deg/s/sqrt(Hz), i.e. about 0.005 rad/s at a 1 kHz sample rate, zero-rate offset up
    to about 1 deg/s; accelerometer about 175 ug/sqrt(Hz), i.e. about 0.04 m/s^2 per sample,
    zero-g offset up to 20 mg = 0.2 m/s^2) with a margin for vibration, a residual bias after the
    usual start-up calibration, and joint sensors read through the A1's motor encoders (high
    resolution behind a 9.1:1 gearbox; velocity by differencing, hence much noisier than the
    position). Foot force sensors on the A1 are pressure sensors known to be coarse: 5 N. The
    ranges are what the filter tests and the docs (docs/estimation.md) cover; values outside are
    rejected rather than silently clipped.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    gyro_noise_std: float = Field(
        0.0, ge=0.0, le=1.0, description="gyro white noise std per sample, rad/s"
    )
    gyro_bias_range: float = Field(
        0.0,
        ge=0.0,
        le=0.5,
        description="constant gyro bias, drawn U[-b, b] per axis at reset, rad/s",
    )
    gyro_bias_walk: float = Field(
        0.0, ge=0.0, le=0.1, description="gyro bias random walk, rad/s per sqrt(s)"
    )
    accel_noise_std: float = Field(
        0.0, ge=0.0, le=5.0, description="accelerometer white noise std per sample, m/s^2"
    )
    accel_bias_range: float = Field(
        0.0,
        ge=0.0,
        le=2.0,
        description="constant accelerometer bias, drawn U[-b, b] per axis at reset, m/s^2",
    )
    joint_pos_noise_std: float = Field(
        0.0, ge=0.0, le=0.1, description="joint encoder position noise std, rad"
    )
    joint_vel_noise_std: float = Field(
        0.0, ge=0.0, le=5.0, description="joint velocity noise std, rad/s"
    )
    foot_force_noise_std: float = Field(
        0.0, ge=0.0, le=100.0, description="foot contact force noise std, N"
    )
    latency_ms: int = Field(
        0,
        ge=0,
        le=50,
        description="sensor latency, ms: whole physics steps (1 ms each at 1 kHz)",
    )

    @classmethod
    def none(cls) -> SensorNoiseConfig:
        """Perfect sensors: the model passes every field through unchanged."""
        return cls()

    @classmethod
    def default(cls) -> SensorNoiseConfig:
        """Realistic A1 values (see the class docstring and docs/estimation.md)."""
        return cls(
            gyro_noise_std=0.01,
            gyro_bias_range=0.01,
            gyro_bias_walk=1e-4,
            accel_noise_std=0.05,
            accel_bias_range=0.1,
            joint_pos_noise_std=0.001,
            joint_vel_noise_std=0.1,
            foot_force_noise_std=5.0,
            latency_ms=1,
        )


class SensorModel:
    """Adds noise and bias to the sensor fields of each measurement and delays them.

    Call :meth:`reset` with a seed at episode start, then once per physics step. Batched: the
    biases are drawn per env on the first call after a reset (the batch size is known then), so
    the same seed and batch size give the same readings. The delay is a buffer of
    ``latency_steps`` past readings, filled with the first reading after a reset: the output at
    call ``t`` is the (noisy) reading of call ``max(t - k, 0)``.
    """

    def __init__(self, config: SensorNoiseConfig | None = None, dt: float = 0.001):
        self.config = config if config is not None else SensorNoiseConfig.default()
        if dt <= 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        steps = self.config.latency_ms * 1e-3 / dt
        if abs(steps - round(steps)) > 1e-9:
            raise ValueError(
                f"latency_ms={self.config.latency_ms} is not a whole number of {dt * 1e3} ms steps"
            )
        self.dt = dt
        self.latency_steps = round(steps)
        c = self.config
        # one standard-normal draw per call, scaled field by field: gyro, accel, q, qd, force,
        # gyro bias walk
        self._std = np.concatenate(
            [
                np.full(3, c.gyro_noise_std),
                np.full(3, c.accel_noise_std),
                np.full(12, c.joint_pos_noise_std),
                np.full(12, c.joint_vel_noise_std),
                np.full(4, c.foot_force_noise_std),
                np.full(3, c.gyro_bias_walk * np.sqrt(dt)),
            ]
        )
        self.reset(0)

    def reset(self, seed: int) -> None:
        """New random stream; biases are redrawn and the delay buffer emptied."""
        self._rng = np.random.default_rng(seed)
        self.gyro_bias: np.ndarray | None = None
        self.accel_bias: np.ndarray | None = None
        self._buf: deque[tuple[np.ndarray | None, ...]] = deque(maxlen=self.latency_steps + 1)

    def standing_gyro(self, meas: Measurement, n: int) -> np.ndarray:
        """(N, n, 3) gyro readings of ``n`` ticks of the robot standing still in ``meas`` (an
        estimator's calibration before the start): the noise, bias and its walk, and the
        delay line run on as they would."""
        return np.stack([self(meas).gyro for _ in range(n)], axis=1)

    def __call__(self, meas: Measurement) -> Measurement:
        n = meas.num_envs
        c = self.config
        if self.gyro_bias is None:
            self.gyro_bias = self._rng.uniform(-c.gyro_bias_range, c.gyro_bias_range, (n, 3))
            self.accel_bias = self._rng.uniform(-c.accel_bias_range, c.accel_bias_range, (n, 3))
        elif self.gyro_bias.shape[0] != n:
            raise ValueError(
                f"measurement has {n} envs, the sensor model was started with "
                f"{self.gyro_bias.shape[0]}: call reset() first"
            )
        noise = self._rng.standard_normal((n, self._std.size)) * self._std
        self.gyro_bias = self.gyro_bias + noise[:, 34:37]
        reading = (
            np.array(meas.imu_quat, dtype=float),
            meas.gyro + self.gyro_bias + noise[:, 0:3],
            meas.accel + self.accel_bias + noise[:, 3:6],
            meas.q + noise[:, 6:18],
            meas.qd + noise[:, 18:30],
            meas.foot_force + noise[:, 30:34],
            meas.tau,
        )
        if not self._buf:  # before any history exists, the sensor reports its first reading
            self._buf.extend([reading] * self.latency_steps)
        self._buf.append(reading)
        out = self._buf[0]
        return Measurement.trusted(
            **dict(zip(_SENSOR_FIELDS, out, strict=True)),
            qpos=meas.qpos,
            qvel=meas.qvel,
            true_lin_vel=meas.true_lin_vel,
            true_gravity=meas.true_gravity,
        )
