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

from .detector import SupervisedRobot
from .detectors import DETECTORS, Encoders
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

    The law's torques pass through untouched (the same array) while no env is tripped.
    """

    def __init__(self, robot: SupervisedRobot, config: SupervisorConfig):
        self.robot, self.config = robot, config
        self.detectors = [cls(robot, self.config) for cls in DETECTORS]
        self._encoders = next(d for d in self.detectors if isinstance(d, Encoders))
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
        self.last_tick = tick.tick
        for d in self.detectors:
            hit = d.check(tick)
            if hit is not None and not self._tripped[hit].all():
                self._trip(hit & ~self._tripped, d.name, d, tick)
        if not self._any:
            return tick.tau
        on = self._tripped
        elapsed = (tick.tick - self.trip_tick) * self.dt
        safe = self.safe_mode.torque(elapsed, tick.meas.q, tick.meas.qd, self._encoders.faulty)
        return np.where(on[:, None], safe, tick.tau)

    def _trip(self, envs: np.ndarray, reason: str, detector, tick: SupervisorInput) -> None:
        for i in np.flatnonzero(envs):
            self.reason[i], self.detail[i] = reason, detector.describe(i)
            self.trip_tick[i] = tick.tick
            log.warning("supervisor: env %d tripped at tick %d (t=%.3f s): %s: %s",
                        i, tick.tick, tick.time, reason, self.detail[i])  # fmt: skip
        self._tripped = self._tripped | envs
        self._any = True

    def phase(self, env: int, tick: int) -> str | None:
        """The safe mode's phase of ``env`` at ``tick`` (None while not tripped)."""
        if not self._tripped[env]:
            return None
        return self.safe_mode.phase((tick - int(self.trip_tick[env])) * self.dt)

    def record(self, env: int = 0) -> dict:
        """``fired``; when it did, ``reason``, ``detail``, the trip's ``tick`` and ``time`` and
        the safe mode's ``phase`` at the last tick stepped."""
        if not self._tripped[env]:
            return {"fired": False, "reason": None, "tick": None, "time": None}
        t = int(self.trip_tick[env])
        return {"fired": True, "reason": self.reason[env], "detail": self.detail[env],
                "tick": t, "time": round(t * self.dt, 6),
                "phase": self.phase(env, self.last_tick)}  # fmt: skip


__all__ = ["SupervisorCore"]
