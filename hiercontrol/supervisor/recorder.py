"""A supervisor that keeps every tick it sees: record a run once, then replay its ticks through
a detector or a supervisor offline (to tune a threshold, to time it)."""

from __future__ import annotations

import numpy as np

from hiercontrol.interfaces import Supervisor, SupervisorInput
from hiercontrol.rates import Rates
from hiercontrol.types import Command, Measurement


class TickRecorder(Supervisor):
    """Keeps each tick's :class:`~hiercontrol.interfaces.SupervisorInput` in :attr:`ticks`
    (and the episode's first measurement and rates, :attr:`meas0` and :attr:`rates`, to reset
    a replayed supervisor with) and hands it on to ``inner``, whose torques, trips and record
    are the recorder's; without one the law's torques pass through."""

    def __init__(self, inner: Supervisor | None = None):
        self.inner = inner
        self.ticks: list[SupervisorInput] = []
        self._quiet = np.zeros(0, bool)

    def reset(self, meas: Measurement, rates: Rates) -> None:
        self.meas0, self.rates, self.ticks = meas, rates, []
        self._quiet = np.zeros(meas.num_envs, bool)
        if self.inner is not None:
            self.inner.reset(meas, rates)

    @property
    def tripped(self) -> np.ndarray:
        return self._quiet if self.inner is None else self.inner.tripped

    def step(self, tick: SupervisorInput) -> np.ndarray:
        self.ticks.append(tick)
        return tick.tau if self.inner is None else self.inner.step(tick)

    def record(self, env: int = 0) -> dict:
        return super().record(env) if self.inner is None else self.inner.record(env)

    def command(self, command: Command) -> Command:
        return command if self.inner is None else self.inner.command(command)

    def phase(self, env: int, tick: int) -> str | None:
        """The inner supervisor's safe-mode phase, where it has one."""
        phase = getattr(self.inner, "phase", None)
        return None if phase is None else phase(env, tick)


__all__ = ["TickRecorder"]
