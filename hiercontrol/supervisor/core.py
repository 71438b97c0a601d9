"""The default supervisor's logic: the detectors of :mod:`hiercontrol.supervisor.detectors`
and the safe mode of :mod:`hiercontrol.supervisor.safe_mode`, per env.

numpy only: :class:`~hiercontrol.supervisor.default.DefaultSupervisor` is this class under
hiercontrol's :class:`~hiercontrol.interfaces.Supervisor` contract, and a bundle's script runs
this very file, copied into the bundle (see :mod:`hiercontrol.supervisor.detector`).
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np

from .detector import SupervisedRobot, joint_label
from .detectors import DETECTORS, Encoders, Motor
from .safe_mode import SafeMode

if TYPE_CHECKING:
    from hiercontrol.interfaces import SupervisorInput
    from hiercontrol.rates import Rates
    from hiercontrol.supervisor.config import SupervisorConfig
    from hiercontrol.types import Measurement

log = logging.getLogger(__name__)


class SupervisorCore:
    """Trips an env on the first detector that fires (in :data:`DETECTORS` order), logs the
    reason with its tick and runs the safe mode on it until :meth:`reset`.

    The law's torques pass through untouched (the same array) while no env is tripped. A
    locked joint (:class:`~hiercontrol.supervisor.sensors.Motor`'s ``locked``) trips into a
    policy stop first: the law's torques still pass while :meth:`command_scale` ramps the
    command to zero over ``locked_stop_s`` and holds it there for ``locked_stand_s``, then the
    safe mode runs from the standing robot; any other detector firing meanwhile starts the
    safe mode at once (``escalation`` in the record).
    """

    def __init__(self, robot: SupervisedRobot, config: SupervisorConfig):
        self.robot, self.config = robot, config
        self.detectors = [cls(robot, self.config) for cls in DETECTORS]
        self._encoders = next(d for d in self.detectors if isinstance(d, Encoders))
        self._motor = next(d for d in self.detectors if isinstance(d, Motor))
        self.safe_mode = SafeMode(robot, self.config.safe_mode)
        self._tripped = np.zeros(0, bool)

    def reset(self, meas: Measurement, rates: Rates) -> None:
        n = meas.num_envs
        for d in self.detectors:
            d.reset(meas, rates)
        self.safe_mode.reset(n)
        self.dt = rates.physics_dt
        self._tripped = np.zeros(n, bool)
        self._any = False  # any env tripped (a bool: the array's any() costs at every tick)
        self.trip_tick = np.full(n, -1, np.int64)
        self.safe_tick = np.full(n, -1, np.int64)  # the tick the safe mode began
        self._by_policy = np.zeros(n, bool)  # tripped into a policy stop (a locked joint)
        self._stopping = np.zeros(n, bool)  # ... and still in it
        self._stop_joint = np.zeros(n, np.int64)  # ... for this locked joint
        self._any_stop = False
        self._any_by_policy = False  # a bool: command_scale() asks at every tick
        c = self.config
        self._stop_ticks = max(1, round(c.locked_stop_s / self.dt))
        self._stop_end = self._stop_ticks + round(c.locked_stand_s / self.dt)
        self.escalation: list[str | None] = [None] * n
        self.last_tick = -1  # the last tick stepped
        self.reason: list[str | None] = [None] * n
        self.detail: list[str | None] = [None] * n

    @property
    def tripped(self) -> np.ndarray:
        return self._tripped

    def step(self, tick: SupervisorInput) -> np.ndarray:
        if self._tripped.shape[0] != tick.tau.shape[0]:
            raise RuntimeError(
                f"the supervisor was reset with {self._tripped.shape[0]} envs, the tick has "
                f"{tick.tau.shape[0]}"
            )
        self.last_tick = t = tick.tick
        for d in self.detectors:
            hit = d.check(tick)
            if hit is None:
                continue
            if self._any_stop and (hit & self._stopping).any():
                self._escalate(hit & self._stopping, d, tick)
            if not self._tripped[hit].all():
                self._trip(hit & ~self._tripped, d.name, d, tick)
        if not self._any:
            return tick.tau
        if self._any_stop:
            done = self._stopping & (t - self.trip_tick >= self._stop_end)
            if done.any():
                self._start_safe_mode(done, t)
        on = self._tripped & ~self._stopping
        elapsed = (t - self.safe_tick) * self.dt
        safe = self.safe_mode.torque(elapsed, tick.meas.q, tick.meas.qd, self._encoders.faulty)
        return np.where(on[:, None], safe, tick.tau)

    def command_scale(self) -> np.ndarray | None:
        """(N,) share of the command the policy runs on at the next tick: 1, ramping to 0 over
        ``locked_stop_s`` for an env in a policy stop (and 0 from then on); None (all 1) while
        no env was tripped into one."""
        if not self._any_by_policy:
            return None
        ramp = np.clip((self.last_tick + 1 - self.trip_tick) / self._stop_ticks, 0.0, 1.0)
        return np.where(self._by_policy, 1.0 - ramp, 1.0)

    def _trip(self, envs: np.ndarray, reason: str, detector, tick: SupervisorInput) -> None:
        for i in np.flatnonzero(envs):
            self.reason[i], self.detail[i] = reason, detector.describe(i)
            self.trip_tick[i] = tick.tick
            if detector is self._motor and self._motor.locked[i]:
                self._by_policy[i] = self._stopping[i] = True
                self._any_stop = self._any_by_policy = True
                self._stop_joint[i] = self._motor.joint[i]
            else:
                self.safe_tick[i] = tick.tick
            log.warning("supervisor: env %d tripped at tick %d (t=%.3f s): %s: %s",
                        i, tick.tick, tick.time, reason, self.detail[i])  # fmt: skip
        self._tripped = self._tripped | envs
        self._any = True

    def _escalate(self, envs: np.ndarray, detector, tick: SupervisorInput) -> None:
        """A detector fired on envs in a policy stop: the safe mode now (the locked joint
        that put them there keeps firing, and is no reason)."""
        others = None
        if detector is self._motor:  # the locked joint the stop is for is no reason; any other is
            others = self._motor.found.copy()
            others[np.arange(others.shape[0]), self._stop_joint] = False
            envs = envs & (~self._motor.locked | others.any(axis=1))
        for i in np.flatnonzero(envs):
            why = detector.describe(i)
            if others is not None and self._motor.locked[i]:
                names = ", ".join(
                    joint_label(self.robot, int(j)) for j in np.flatnonzero(others[i])
                )
                why = f"{names} held still short of its command too (locked)"
            self.escalation[i] = f"{detector.name}: {why}"
            log.warning("supervisor: env %d leaves its policy stop at tick %d (t=%.3f s): %s",
                        i, tick.tick, tick.time, self.escalation[i])  # fmt: skip
        if envs.any():
            self._start_safe_mode(envs, tick.tick)

    def _start_safe_mode(self, envs: np.ndarray, t: int) -> None:
        self.safe_tick = np.where(envs, t, self.safe_tick)
        self._stopping = self._stopping & ~envs
        self._any_stop = bool(self._stopping.any())

    def phase(self, env: int, tick: int) -> str | None:
        """The safe mode's phase of ``env`` at ``tick`` (None while not tripped)."""
        if not self._tripped[env]:
            return None
        start = int(self.safe_tick[env])
        if self._by_policy[env] and (start < 0 or tick < start):
            return "policy_stop" if tick - self.trip_tick[env] < self._stop_ticks else "stand"
        return self.safe_mode.phase((tick - start) * self.dt)

    def record(self, env: int = 0) -> dict:
        """``fired``; when it did, ``reason``, ``detail``, the trip's ``tick`` and ``time`` and
        the safe mode's ``phase`` at the last tick stepped."""
        if not self._tripped[env]:
            return {"fired": False, "reason": None, "tick": None, "time": None}
        t = int(self.trip_tick[env])
        out = {"fired": True, "reason": self.reason[env], "detail": self.detail[env],
               "tick": t, "time": round(t * self.dt, 6),
               "phase": self.phase(env, self.last_tick)}  # fmt: skip
        if self._by_policy[env]:
            out["policy_stop"] = True
            out["escalation"] = self.escalation[env]
        return out


__all__ = ["SupervisorCore"]
