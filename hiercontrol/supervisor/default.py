"""The default safety supervisor: the detectors of :mod:`hiercontrol.supervisor.detectors`
and the safe mode of :mod:`hiercontrol.supervisor.safe_mode`, per env."""

from __future__ import annotations

import logging

import numpy as np

from hiercontrol.interfaces import Supervisor, SupervisorInput
from hiercontrol.rates import Rates
from hiercontrol.robots.model import Robot
from hiercontrol.supervisor.config import SupervisorConfig
from hiercontrol.supervisor.detectors import DETECTORS, Encoders
from hiercontrol.supervisor.safe_mode import SafeMode
from hiercontrol.types import Measurement

log = logging.getLogger(__name__)


class DefaultSupervisor(Supervisor):
    """Trips an env on the first detector that fires (in :data:`DETECTORS` order), logs the
    reason with its tick and runs the safe mode on it until :meth:`reset`.

    The law's torques pass through untouched (the same array) while no env is tripped.
    """

    def __init__(self, robot: Robot, config: SupervisorConfig | None = None):
        self.robot, self.config = robot, config or SupervisorConfig()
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
        if not self._tripped[env]:
            return {"fired": False, "reason": None, "tick": None, "time": None}
        t = int(self.trip_tick[env])
        return {"fired": True, "reason": self.reason[env], "detail": self.detail[env],
                "tick": t, "time": round(t * self.dt, 6)}  # fmt: skip
