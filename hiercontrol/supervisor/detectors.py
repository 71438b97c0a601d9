"""Detectors of the controller's own signals (the policy's age, non-finite values, a fall in
progress, torque saturation) and :data:`DETECTORS`, the default supervisor's list; the
sensors' detectors are in :mod:`hiercontrol.supervisor.sensors` (numpy only: a bundle carries
this file, see :mod:`hiercontrol.supervisor.detector`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .detector import STILL, Detector, SupervisedRobot, joint_label
from .sensors import Encoders, EstimatorGate, GatedEstimator, Imu, Motor

if TYPE_CHECKING:
    from hiercontrol.interfaces import SupervisorInput
    from hiercontrol.rates import Rates
    from hiercontrol.supervisor.config import SupervisorConfig
    from hiercontrol.types import Measurement


class PolicyAge(Detector):
    """No action from the policy for ``policy_periods`` of its periods."""

    name = "policy"

    def reset(self, meas: Measurement, rates: Rates) -> None:
        super().reset(meas, rates)
        self._limit = math.ceil(self.config.policy_periods * rates.policy_decimation)
        self._period = rates.policy_decimation

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        if x.policy_age < self._limit:
            return None
        self.why = [f"no action for {x.policy_age} ticks ({x.policy_age / self._period:.1f} "
                    "policy periods)"] * self.n  # fmt: skip
        return np.ones(self.n, bool)


class NonFinite(Detector):
    """A NaN or infinity in the estimate, the reference, the law's parameters, the action or
    the torques. Parameters and actions are checked when they change."""

    name = "non_finite"

    def reset(self, meas: Measurement, rates: Rates) -> None:
        super().reset(meas, rates)
        self._seen: tuple[object, object] = (None, None)  # held, so no new object reuses an id

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        s, r, p = x.state, x.ref, x.params
        arrays = [x.tau, s.base_pos, s.base_quat, s.base_lin_vel, s.base_ang_vel, s.gravity,
                  s.q, s.qd, r.q, r.qd]  # fmt: skip
        if r.tau_ff is not None:
            arrays.append(r.tau_ff)
        fresh = p is not self._seen[0] or x.action is not self._seen[1]
        if fresh:
            arrays += [p.kp.reshape(self.n, -1), p.kd.reshape(self.n, -1),
                       p.tau_ff.reshape(self.n, -1), p.q_offset.reshape(self.n, -1)]  # fmt: skip
            if x.action is not None:
                arrays.append(x.action)
        if math.isfinite(np.concatenate(arrays, axis=1).sum()):
            if fresh:
                self._seen = (p, x.action)  # a bad set is checked again next tick
            return None
        names = [*_NAMES, *(["ref.tau_ff"] if r.tau_ff is not None else []), *_PARAM_NAMES,
                 "action"]  # fmt: skip
        hit = np.zeros(self.n, bool)
        for name, a in zip(names, arrays, strict=False):
            bad = ~np.isfinite(a.reshape(self.n, -1)).all(1)
            for i in np.flatnonzero(bad & ~hit):
                self.why[i] = f"{name} is not finite"
            hit |= bad
        return hit if hit.any() else None


_NAMES = ("torques", "state.base_pos", "state.base_quat", "state.base_lin_vel",
          "state.base_ang_vel", "state.gravity", "state.q", "state.qd", "ref.q",
          "ref.qd")  # fmt: skip
_PARAM_NAMES = ("params.kp", "params.kd", "params.tau_ff", "params.q_offset")


class Fall(Detector):
    """A fall in progress: tilt past ``max_tilt_deg``, roll-pitch rate past ``max_tilt_rate``,
    or torso height over its lowest foot (along gravity, from the joint kinematics,
    ``robot.foot_kinematics()``; at the first tick, then every :data:`HEIGHT_EVERY` ticks from
    tick :data:`HEIGHT_PHASE` on, a collapse being slower) under ``min_height``."""

    name = "fall"

    def __init__(self, robot: SupervisedRobot, config: SupervisorConfig):
        super().__init__(robot, config)
        self._feet = robot.foot_kinematics()
        self._cos_max = math.cos(math.radians(config.max_tilt_deg))
        self._rate2 = config.max_tilt_rate**2
        self._rate2_inner = self._rate2 * (1.0 - 1e-9)

    def reset(self, meas: Measurement, rates: Rates) -> None:
        super().reset(meas, rates)
        self._calls = 0
        self._h, self._low = np.full(self.n, np.inf), False

    def height(self, gravity: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(N,) height of the base over its lowest foot's bottom along ``gravity`` (body frame)."""
        out = np.empty(q.shape[0])
        for i in range(q.shape[0]):
            out[i] = max(float(gravity[i] @ p) for p in self._feet(q[i]))
        return out + self.robot.foot_radius

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        s, c = x.state, self.config
        if self._calls % HEIGHT_EVERY == HEIGHT_PHASE or not self._calls:
            self._h = self.height(s.gravity, s.q)
            self._low = not self._h.min() >= c.min_height
        self._calls += 1
        if self.n == 1:  # the quiet case on Python floats; a margin over the rounding
            wx, wy, gz = s.base_ang_vel.item(0), s.base_ang_vel.item(1), s.gravity.item(2)
            if gz <= -self._cos_max and not self._low and wx * wx + wy * wy <= self._rate2_inner:
                return None
        w = s.base_ang_vel[:, :2]
        rate2 = (w * w).sum(1)
        # gravity's body z is -cos(tilt)
        level = s.gravity[:, 2].max() <= -self._cos_max
        if level and not self._low and rate2.max() <= self._rate2:
            return None
        cos_tilt, h = -s.gravity[:, 2], self._h
        hit = ~(cos_tilt >= self._cos_max) | ~(rate2 <= self._rate2) | (h < c.min_height)
        tilt = np.degrees(np.arccos(np.clip(cos_tilt, -1.0, 1.0)))
        rate = np.sqrt(rate2)
        for i in np.flatnonzero(hit):
            self.why[i] = (f"tilt {tilt[i]:.1f} deg (limit {c.max_tilt_deg:g}), height "
                           f"{h[i]:.3f} m (limit {c.min_height:g}), roll-pitch rate "
                           f"{rate[i]:.2f} rad/s (limit {c.max_tilt_rate:g})")  # fmt: skip
        return hit if hit.any() else None


#: the fall detector's kinematic height is refreshed every this many ticks
HEIGHT_EVERY = 10
#: ... at ticks 5, 15, ...: never the policy tick (tick 0 of every period of an even number of
#: ticks of 10), the real-time loop's busiest, where the kinematics made it overrun
HEIGHT_PHASE = 5


class Saturation(Detector):
    """A joint's torque at ``saturation_share`` of its limit for ``saturation_s`` on end."""

    name = "saturation"

    def reset(self, meas: Measurement, rates: Rates) -> None:
        super().reset(meas, rates)
        self._level = self.config.saturation_share * self.robot.torque_limits
        self._free = np.zeros((self.n, 12), np.int64)  # the tick a joint was last unsaturated
        self._limit = self._ticks(self.config.saturation_s)
        self._one = self.n == 1
        self._free_l, self._level_l = [0] * 12, self._level.tolist()

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        t = x.tick
        if self._one:  # on Python floats, the same history and decisions
            free, level = self._free_l, self._level_l
            for j, tau in enumerate(x.tau.ravel().tolist()):
                if abs(tau) < level[j]:
                    free[j] = t
            if t - min(free) < self._limit:
                return None
            self._free = np.array([free], np.int64)
        else:
            np.copyto(self._free, t, where=np.abs(x.tau) < self._level)
            if t - self._free.min() < self._limit:
                return None
        held: np.ndarray = t - self._free
        over = held >= self._limit
        hit = np.asarray(over.any(axis=1))
        for i in np.flatnonzero(hit):
            j = int(np.flatnonzero(over[i])[0])
            self.why[i] = f"{joint_label(self.robot, j)} saturated for {held[i, j]} ticks"
        return hit


class Tracking(Detector):
    """A joint off its target by over ``tracking_error`` (0, the default: never) for
    ``tracking_s`` on end, moving: an unpowered (loose) joint, whose sensors read true. The
    target is the reference plus the law's offset of the leg's active set (stance or swing;
    zero for eq. 3). A joint that stays within :data:`STILL` of where it went off target (a
    locked actuator) is left to the policy: the safe mode's collapse onto a locked leg strikes
    the hip, where the policy walks on. Off by default: on the course the shipped policy holds
    joints up to 1.2 rad off the reference for 50 ms (docs/robustness.md)."""

    name = "tracking"

    def reset(self, meas: Measurement, rates: Rates) -> None:
        super().reset(meas, rates)
        self._ok = np.zeros((self.n, 12), np.int64)  # the tick a joint was last on target
        self._quiet = 0  # ... or every joint was
        self._anchor = np.array(meas.q, dtype=float)  # its reading as it went off target
        self._spread = np.zeros((self.n, 12))  # how far it has moved from there since
        self._limit = self._ticks(self.config.tracking_s)
        self._level = self.config.tracking_error
        self._params: object = None  # held, so no new object reuses an id
        self._off: np.ndarray | None = None

    def error(self, x: SupervisorInput) -> np.ndarray:
        """(N, 12) |target - reading|, rad."""
        self._offsets(x)
        target = x.ref.q
        if self._off is not None:
            swing = np.repeat(~np.asarray(x.ref.stance, bool), 3, axis=1)
            target = target + np.where(swing, self._off[:, 1], self._off[:, 0])
        return np.abs(target - x.meas.q)

    def _offsets(self, x: SupervisorInput) -> None:
        if x.params is not self._params:
            off = np.asarray(x.params.q_offset).reshape(self.n, 2, 12)
            self._params, self._off = x.params, off if off.any() else None

    def check(self, x: SupervisorInput) -> np.ndarray | None:
        t, level = x.tick, self._level
        if not level:  # off
            return None
        self._offsets(x)
        if self.n == 1 and self._off is None:  # the quiet case on Python floats
            for r, m in zip(x.ref.q.ravel().tolist(), x.meas.q.ravel().tolist(), strict=True):
                if not -level <= r - m <= level:
                    break
            else:
                self._quiet = t
                return None
        err = self.error(x)
        if err.max() <= level:  # every joint on target
            self._quiet = t
            return None
        np.maximum(self._ok, self._quiet, out=self._ok)  # on target at the last quiet tick
        q, off = x.meas.q, err > level
        fresh = off & (self._ok == t - 1)  # on target until the last tick
        np.copyto(self._anchor, q, where=fresh)
        self._spread = np.where(off & ~fresh, np.maximum(self._spread, np.abs(q - self._anchor)),
                                0.0)  # fmt: skip
        np.copyto(self._ok, t, where=~off)
        held: np.ndarray = t - self._ok
        over = (held >= self._limit) & (self._spread > STILL)
        if not over.any():
            return None
        hit = np.asarray(over.any(axis=1))
        for i in np.flatnonzero(hit):
            j = int(np.flatnonzero(over[i])[0])
            self.why[i] = (f"{joint_label(self.robot, j)} off its target by {err[i, j]:.3f} rad "
                           f"for {held[i, j]} ticks (limit {self._level:g} rad)")  # fmt: skip
        return hit


#: in the order a tick's reasons are reported when several fire together
DETECTORS: tuple[type[Detector], ...] = (NonFinite, Encoders, Motor, Imu, EstimatorGate,
                                         PolicyAge, Fall, Saturation, Tracking)  # fmt: skip

__all__ = ["DETECTORS", "Detector", "Encoders", "EstimatorGate", "Fall", "GatedEstimator", "Imu",
           "Motor", "NonFinite", "PolicyAge", "Saturation", "Tracking"]  # fmt: skip
