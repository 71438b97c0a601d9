"""A custom safety supervisor: a geofence that stops the robot once it leaves a disc.

``Geofence`` implements ``Supervisor`` (``reset``, ``step``, ``tripped``, ``record``): every
1 kHz tick it reads the estimated base position from the controller's ``SupervisorInput`` and,
once the base is more than ``radius_m`` from where it started, takes the robot over for good
with the default safe mode (``SafeMode``: a damped stop, a crouch to the lying pose, the
torques released). Recovery is a new start: ``reset``. The shipped policy trots at 1 m/s on
flat ground with a 1 m fence; ``SupervisorMonitor`` adds the record to the run's summary and
ends the run once the robot lies still.

    python examples/custom_supervisor.py
"""

from __future__ import annotations

import json
import logging

import numpy as np

from hiercontrol.deploy import load_deployment
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.evaluation.episode import run_episode
from hiercontrol.evaluation.supervision import SupervisorMonitor
from hiercontrol.interfaces import Supervisor, SupervisorInput
from hiercontrol.rates import Rates
from hiercontrol.robots import Robot
from hiercontrol.supervisor import SafeModeConfig
from hiercontrol.supervisor.safe_mode import SafeMode
from hiercontrol.types import Measurement


class Geofence(Supervisor):
    """Trips an env whose base leaves a disc of ``radius_m`` around its first position."""

    def __init__(self, robot: Robot, radius_m: float = 1.0):
        self.radius_m = radius_m
        self.safe = SafeMode(robot, SafeModeConfig())

    def reset(self, meas: Measurement, rates: Rates) -> None:
        n = meas.num_envs
        self.dt, self.centre = rates.physics_dt, None
        self.safe.reset(n)
        self._tripped = np.zeros(n, bool)
        self.trip_tick = np.full(n, -1)
        self.where = np.zeros((n, 2))
        self.no_fault = np.zeros((n, 12), bool)  # every encoder trusted

    @property
    def tripped(self) -> np.ndarray:
        return self._tripped

    def step(self, tick: SupervisorInput) -> np.ndarray:
        xy = tick.state.base_pos[:, :2]
        if self.centre is None:
            self.centre = xy.copy()
        out = ((xy - self.centre) ** 2).sum(1) > self.radius_m**2
        new = out & ~self._tripped
        if new.any():
            self.trip_tick[new], self.where[new] = tick.tick, xy[new]
            self._tripped |= new
        if not self._tripped.any():
            return tick.tau
        elapsed = (tick.tick - self.trip_tick) * self.dt
        safe = self.safe.torque(elapsed, tick.meas.q, tick.meas.qd, self.no_fault)
        return np.where(self._tripped[:, None], safe, tick.tau)

    def phase(self, env: int, tick: int) -> str | None:
        """The safe mode's phase (``SupervisorMonitor`` ends the run at ``rest``)."""
        if not self._tripped[env]:
            return None
        return self.safe.phase((tick - int(self.trip_tick[env])) * self.dt)

    def record(self, env: int = 0) -> dict:
        if not self._tripped[env]:
            return {"fired": False, "reason": None, "tick": None, "time": None}
        t = int(self.trip_tick[env])
        x, y = (round(float(v), 3) for v in self.where[env])
        return {"fired": True, "reason": "geofence", "tick": t, "time": round(t * self.dt, 3),
                "x": x, "y": y}  # fmt: skip


def main() -> dict:
    logging.basicConfig(level=logging.WARNING)
    dep = load_deployment("default")  # law, policy and Rates it was trained for
    reference = dep.reference("trot", 1.0)
    fence = Geofence(dep.robot, radius_m=1.0)
    res = run_episode(dep.robot, GroundTruthEstimator(), reference, dep.law, dep.policy, 1.0,
                      duration=5.0, rates=dep.rates, supervisor=fence,
                      monitors=[SupervisorMonitor(fence)])  # fmt: skip
    rec = res.extra["supervisor"]
    print(f"geofence tripped at t={rec['time']:.3f} s, x={rec['x']:.2f} m; the robot lies at "
          f"{rec['final_height']:.3f} m, tilted {rec['final_tilt_deg']:.1f} deg, still at "
          f"t={res.sim_time:.2f} s")  # fmt: skip
    return {"fell": res.fell, "sim_time": round(res.sim_time, 3), "supervisor": rec}


if __name__ == "__main__":
    print("summary " + json.dumps(main()))
