"""Detectors of the sensors and the estimator: encoders, IMU, the filter's gates (numpy
only: a bundle carries this file, see :mod:`hiercontrol.supervisor.detector`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol, cast, runtime_checkable

import numpy as np

from .detector import STILL, Detector, joint_label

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
        # one env: the history as Python floats (a dozen numpy calls cost more than the loop)
        self._one = self.n == 1
        self._prev_l = self._prev.ravel().tolist()
        self._changed_l: list[int] = [0] * 12
        self._tau0_l: list[float] | None = None
        self._mid_l, self._inv_half_l = self._mid.tolist(), self._inv_half.tolist()

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        if self._one:
            return self._check_one(x)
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
        return self._judge(x, dq, dev)

    def _check_one(self, x: SupervisorInput) -> np.ndarray | None:
        """:meth:`check` of one env on Python floats: the same history, the same decisions
        (IEEE arithmetic either way); anything short of quiet goes to :meth:`_judge`."""
        q, t = x.meas.q, x.tick
        ql, taul = q.ravel().tolist(), x.tau.ravel().tolist()
        prev, changed, mid, ih = self._prev_l, self._changed_l, self._mid_l, self._inv_half_l
        tau0 = self._tau0_l
        first = tau0 is None
        if tau0 is None:
            tau0 = self._tau0_l = list(taul)
        res, jump, quiet = self.config.stuck_resolution, self._jump, True
        for j in range(12):
            qj = ql[j]
            d = abs(qj - prev[j])
            if d > res:
                changed[j] = t
                if not first:
                    tau0[j] = taul[j]
            if not (d <= jump and abs(qj - mid[j]) * ih[j] <= 1.0):  # NaN fails both
                quiet = False
        self._prev_l = ql
        if quiet and t - min(changed) < self._stuck_ticks:
            return None
        dq = np.abs(q - np.array([prev]))
        self._changed, self._tau0 = np.array([changed], np.int64), np.array([tau0])
        dev = np.abs(q - self._mid)
        dev *= self._inv_half
        return self._judge(x, dq, dev)

    def _judge(self, x: SupervisorInput, dq: np.ndarray, dev: np.ndarray) -> np.ndarray | None:
        q, c, t = x.meas.q, self.config, x.tick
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


class Motor(Detector):
    """A motor that no longer delivers: its torque reading (``meas.tau``, a drive's current)
    under ``motor_share`` of the last tick's command (the one it answers without sensor
    latency; with some, an older one: the hold spans many ticks) while that command is over
    ``motor_min_torque``, for ``motor_s`` on end. A joint that moved meanwhile (over
    :data:`~hiercontrol.supervisor.detector.STILL` from where it was when the shortfall began)
    is loose; one that stayed is locked, and with ``locked_stop_s`` over 0 it fires too,
    ``locked`` (N,) saying so: the policy, which walks on a locked joint, then stops the gait
    before the safe mode (:class:`~hiercontrol.supervisor.core.SupervisorCore`). Never trips
    without readings (``meas.tau`` None) or with ``motor_share`` 0."""

    name = "motor"

    def reset(self, meas: Measurement, rates: Rates) -> None:
        super().reset(meas, rates)
        c = self.config
        self._share, self._min, self._limit = c.motor_share, c.motor_min_torque, self._ticks(
            c.motor_s)  # fmt: skip
        self._cmd: np.ndarray | None = None  # the torque the reading answers (last tick's)
        self._ok = np.zeros((self.n, 12), np.int64)  # the tick a joint last delivered
        self._quiet = 0  # ... or every joint did
        self._anchor = np.array(meas.q, dtype=float)
        self._spread = np.zeros((self.n, 12))
        self._stop_locked = c.locked_stop_s > 0
        self.locked = np.zeros(self.n, bool)  # the last finding per env: a locked joint
        self.joint = np.zeros(self.n, np.int64)  # ... and its (first) joint
        self.found = np.zeros((self.n, 12), bool)  # ... and all its joints
        self._one = self.n == 1
        self._cmd_l: list[float] | None = None

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        reading = x.meas.tau
        if self._one:  # the quiet case on Python floats (a dozen numpy calls cost more)
            cmd_l, self._cmd_l = self._cmd_l, x.tau.ravel().tolist()
            if reading is None or cmd_l is None or not self._share:
                return None
            share, low = self._share, self._min
            for c, r in zip(cmd_l, reading.ravel().tolist(), strict=True):
                if abs(c) > low and not abs(r) >= share * abs(c):  # NaN fails >=
                    break
            else:
                self._quiet = x.tick
                return None
            cmd = np.array([cmd_l])
        else:
            last, self._cmd = self._cmd, np.array(x.tau, dtype=float)  # the law may reuse it
            if reading is None or last is None or not self._share:
                return None
            cmd = last
        t, asked = x.tick, np.abs(cmd)
        # NaN in a reading fails >=: short
        short = (asked > self._min) & ~(np.abs(reading) >= self._share * asked)
        if not short.any():
            self._quiet = t
            return None
        np.maximum(self._ok, self._quiet, out=self._ok)
        q = x.meas.q
        fresh = short & (self._ok == t - 1)
        np.copyto(self._anchor, q, where=fresh)
        self._spread = np.where(short & ~fresh, np.maximum(self._spread, np.abs(q - self._anchor)),
                                0.0)  # fmt: skip
        np.copyto(self._ok, t, where=~short)
        held: np.ndarray = t - self._ok
        long = held >= self._limit
        loose = long & (self._spread > STILL)
        over = long if self._stop_locked else loose
        if not over.any():
            return None
        hit = np.asarray(over.any(axis=1))
        self.found = over  # the joints of this finding, per env
        for i in np.flatnonzero(hit):
            # a loose joint first: the policy cannot stop on one
            self.locked[i] = locked = not loose[i].any()
            j = self.joint[i] = int(np.flatnonzero(over[i] if locked else loose[i])[0])
            self.why[i] = (f"{joint_label(self.robot, j)} motor delivers {reading[i, j]:.2f} Nm "
                           f"of {cmd[i, j]:.2f} for {held[i, j]} ticks (limit "
                           f"{self._share:g} of the command)"
                           + (", the joint held still (locked): the policy stops the gait"
                              if locked else ""))  # fmt: skip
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
        self._one = self.n == 1
        self._prev_l, self._changed_i = self._prev.ravel().tolist(), 0
        lo, hi = self._norm2
        # the one-env norm sums in another order: a margin far over its rounding keeps the
        # boundary's cases on the batched path
        self._norm2_inner = (lo + 1e-9, hi - 1e-9)

    @staticmethod
    def _reading(meas: Measurement) -> np.ndarray:
        return np.concatenate((meas.imu_quat, meas.gyro, meas.accel), axis=1)

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        if self._one:
            return self._check_one(x)
        imu, t = self._reading(x.meas), x.tick
        np.copyto(self._changed, t, where=(imu != self._prev).any(1))
        self._prev = imu
        return self._judge(imu, t)

    def _check_one(self, x: SupervisorInput) -> np.ndarray | None:
        """:meth:`check` of one env on Python floats (the same decisions)."""
        m, t = x.meas, x.tick
        r = m.imu_quat.ravel().tolist() + m.gyro.ravel().tolist() + m.accel.ravel().tolist()
        if r != self._prev_l:  # NaN != NaN, -0.0 == 0.0: as numpy's elementwise !=
            self._changed_i = t
        self._prev_l = r
        a, b, c, d = r[:4]
        norm2 = a * a + b * b + c * c + d * d
        lo, hi = self._norm2_inner
        if (math.isfinite(sum(r)) and lo <= norm2 <= hi
                and t - self._changed_i < self._frozen_ticks):  # fmt: skip
            return None
        self._changed = np.array([self._changed_i], np.int64)
        return self._judge(np.array([r]), t)

    def _judge(self, imu: np.ndarray, t: int) -> np.ndarray | None:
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
        self._one, self._over_i = self.n == 1, 0

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        est = x.estimator
        if est is not self._est:  # a protocol isinstance costs more than the check itself
            self._est, self._gated = est, isinstance(est, GatedEstimator)
        if not self._gated:
            return None
        c, gated = self.config, cast(GatedEstimator, est)
        if self._one:  # on Python floats, the same decisions; short of quiet, as a batch
            over = self._over_i + 1 if not gated.innovation.item(0) <= c.innovation_gate else 0
            self._over_i, gate = over, c.velocity_std_gate
            sx, sy, sz = gated.velocity_std.ravel().tolist()
            if over < self._gate_ticks and sx <= gate and sy <= gate and sz <= gate:
                return None
            self._over = np.array([over], np.int64)
            nis, std = gated.innovation, gated.velocity_std.max(1)
        else:
            nis, std = gated.innovation, gated.velocity_std.max(1)
            self._over = np.where(~(nis <= c.innovation_gate), self._over + 1, 0)
        hit = (self._over >= self._gate_ticks) | ~(std <= c.velocity_std_gate)
        if not hit.any():
            return None
        for i in np.flatnonzero(hit):
            self.why[i] = (f"innovation {nis[i]:.3g} over {c.innovation_gate:g}, velocity std "
                           f"{std[i]:.3g} m/s (gate {c.velocity_std_gate:g})")  # fmt: skip
        return hit
