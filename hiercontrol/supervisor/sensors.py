"""Detectors of the sensors and the estimator: encoders, IMU, the filter's gates (numpy
only: a bundle carries this file, see :mod:`hiercontrol.supervisor.detector`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol, cast, runtime_checkable

import numpy as np

from .detector import Detector, joint_label

if TYPE_CHECKING:
    from hiercontrol.interfaces import SupervisorInput
    from hiercontrol.rates import Rates
    from hiercontrol.types import Measurement


@runtime_checkable
class GatedEstimator(Protocol):
    """An estimator that exposes its filter's health (:class:`~hiercontrol.estimators.EKFEstimator`
    does): the last update's normalised innovation squared and the velocity's std."""

    @property
    def innovation(self) -> np.ndarray: ...

    @property
    def velocity_std(self) -> np.ndarray: ...


class Encoders(Detector):
    """A reading outside the joint's range (or not finite), a jump faster than ``jump_speed``,
    or a reading unchanged for ``stuck_s`` while the joint moves: its velocity reading or its
    reference's (the law tracks it) past ``stuck_velocity``, or the torque on it changed by
    more than ``stuck_torque`` since. A joint at rest under a steady torque never trips it.
    ``faulty`` (N, 12) keeps every joint found bad, for the safe mode."""

    name = "encoder"

    def reset(self, meas: Measurement, rates: Rates) -> None:
        super().reset(meas, rates)
        c, r = self.config, self.robot
        lo, hi = r.q_lower - c.range_margin, r.q_upper + c.range_margin
        self._lo, self._hi, self._mid, self._inv_half = lo, hi, (lo + hi) / 2, 2 / (hi - lo)
        self._jump = c.jump_speed * self.dt
        self._stuck_ticks = self._ticks(c.stuck_s)
        self._prev = np.array(meas.q, dtype=float)
        # per joint, the tick its reading last changed and the torque on it then
        self._changed = np.zeros((self.n, 12), np.int64)
        self._tau0: np.ndarray | None = None
        self.faulty = np.zeros((self.n, 12), bool)

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        q, c, t = x.meas.q, self.config, x.tick
        dq = np.abs(q - self._prev)
        self._prev = q  # a measurement's arrays are never written after the fact
        moved = dq > c.stuck_resolution
        np.copyto(self._changed, t, where=moved)
        if self._tau0 is None:
            self._tau0 = x.tau.copy()
        else:
            np.copyto(self._tau0, x.tau, where=moved)
        dev = np.abs(q - self._mid)
        dev *= self._inv_half
        # NaN fails every comparison: ``not <= 1`` catches it with the range
        if (dev.max() <= 1.0 and dq.max() <= self._jump
                and t - self._changed.min() < self._stuck_ticks):  # fmt: skip
            return None
        out = ~(dev <= 1.0)
        jump = dq > self._jump
        v = c.stuck_velocity
        moving = (np.abs(x.meas.qd) > v) | (np.abs(x.ref.qd) > v)
        moving |= np.abs(x.tau - self._tau0) > c.stuck_torque
        still = t - self._changed
        stuck = (still >= self._stuck_ticks) & moving
        bad = out | jump | stuck
        if not bad.any():
            return None
        self.faulty |= bad
        hit = bad.any(1)
        for i in np.flatnonzero(hit):
            j = int(np.flatnonzero(bad[i])[0])
            name, v = joint_label(self.robot, j), float(q[i, j])
            if out[i, j]:
                self.why[i] = (f"{name} reads {v:.3f} rad, outside [{self._lo[j]:.3f}, "
                               f"{self._hi[j]:.3f}]")  # fmt: skip
            elif jump[i, j]:
                self.why[i] = f"{name} jumped {dq[i, j]:.3f} rad in one tick"
            else:
                self.why[i] = (f"{name} stuck at {v:.3f} rad for {still[i, j]} ticks "
                               "while it moves")  # fmt: skip
        return hit


class Imu(Detector):
    """A lost IMU (a non-finite reading, a quaternion far from unit norm) or a frozen one
    (orientation, gyro and accelerometer all unchanged for ``imu_frozen_s``)."""

    name = "imu"

    def reset(self, meas: Measurement, rates: Rates) -> None:
        super().reset(meas, rates)
        self._prev = self._reading(meas)
        self._changed = np.zeros(self.n, np.int64)  # the tick a reading last changed
        self._frozen_ticks = self._ticks(self.config.imu_frozen_s)
        tol = self.config.imu_quat_tolerance
        self._norm2 = ((1.0 - tol) ** 2, (1.0 + tol) ** 2)  # bounds of the squared norm

    @staticmethod
    def _reading(meas: Measurement) -> np.ndarray:
        return np.concatenate((meas.imu_quat, meas.gyro, meas.accel), axis=1)

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        imu, t = self._reading(x.meas), x.tick
        np.copyto(self._changed, t, where=(imu != self._prev).any(1))
        self._prev = imu
        quat = imu[:, :4]
        norm2 = (quat * quat).sum(1)
        lo, hi = self._norm2
        if (math.isfinite(imu.sum()) and lo <= norm2.min() and norm2.max() <= hi
                and t - self._changed.min() < self._frozen_ticks):  # fmt: skip
            return None
        lost = ~(np.isfinite(imu).all(1) & (lo <= norm2) & (norm2 <= hi))
        same = t - self._changed
        hit = lost | (same >= self._frozen_ticks)
        for i in np.flatnonzero(hit):
            self.why[i] = "lost (non-finite or non-unit reading)" if lost[i] else (
                f"frozen: readings unchanged for {same[i]} ticks")  # fmt: skip
        return hit


class EstimatorGate(Detector):
    """The estimator's normalised innovation squared above ``innovation_gate`` for
    ``innovation_s``, or its velocity std above ``velocity_std_gate``; only for a
    :class:`GatedEstimator`."""

    name = "estimator"

    def reset(self, meas: Measurement, rates: Rates) -> None:
        super().reset(meas, rates)
        self._over = np.zeros(self.n, np.int64)
        self._est: object = None
        self._gated = False
        self._gate_ticks = self._ticks(self.config.innovation_s)

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        est = x.estimator
        if est is not self._est:  # a protocol isinstance costs more than the check itself
            self._est, self._gated = est, isinstance(est, GatedEstimator)
        if not self._gated:
            return None
        c, gated = self.config, cast(GatedEstimator, est)
        nis, std = gated.innovation, gated.velocity_std.max(1)
        self._over = np.where(~(nis <= c.innovation_gate), self._over + 1, 0)
        hit = (self._over >= self._gate_ticks) | ~(std <= c.velocity_std_gate)
        if not hit.any():
            return None
        for i in np.flatnonzero(hit):
            self.why[i] = (f"innovation {nis[i]:.3g} over {c.innovation_gate:g}, velocity std "
                           f"{std[i]:.3g} m/s (gate {c.velocity_std_gate:g})")  # fmt: skip
        return hit
