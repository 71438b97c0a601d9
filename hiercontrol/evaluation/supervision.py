"""The run's ``supervisor`` record: when and why the supervisor took over, and how the robot
came to rest (its first body contact after that: time, part and the base's downward speed;
the final height and tilt)."""

from __future__ import annotations

import math

from hiercontrol.controller import MultiRateController
from hiercontrol.interfaces import Supervisor
from hiercontrol.robots.model import Robot
from hiercontrol.sim.single import Simulation

#: a tripped run ends once the safe mode is at rest and the base this still, m/s ...
REST_SPEED = 0.05
#: ... for this long, s
REST_S = 0.2


def tilt_deg(sim: Simulation) -> float:
    """The base's tilt from upright, degrees."""
    x, y = sim.data.qpos[4:6]
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))


class SupervisorMonitor:
    """A Monitor: adds ``supervisor`` to the summary and ends a tripped run once the robot lies
    still (a supervisor whose ``phase(env, tick)`` says ``rest``, the base under
    :data:`REST_SPEED` for :data:`REST_S`)."""

    def __init__(self, supervisor: Supervisor):
        self.supervisor = supervisor

    def reset(self, sim: Simulation, ctrl: MultiRateController) -> None:
        self.ctrl, self.still = ctrl, 0
        self.touchdown: tuple[float, float, str] | None = None  # time, downward speed, part
        self.max_tilt = 0.0
        self.end: dict = {}

    def step(self, sim: Simulation, ctrl: MultiRateController) -> bool:
        if not self.supervisor.tripped[0]:
            return False
        self.max_tilt = max(self.max_tilt, tilt_deg(sim))
        if self.touchdown is None and sim.fell():
            part = ",".join(sim.body_contacts())
            self.touchdown = (sim.time, max(0.0, -float(sim.data.qvel[2])), part)
        phase = getattr(self.supervisor, "phase", None)
        at_rest = phase is not None and phase(0, ctrl.step_count - 1) == "rest"
        slow = math.hypot(*sim.data.qvel[:3]) < REST_SPEED
        self.still = self.still + 1 if at_rest and slow else 0
        self.end = {"height": float(sim.data.qpos[2]), "tilt_deg": tilt_deg(sim)}
        return self.still * ctrl.rates.physics_dt >= REST_S

    def summary(self) -> dict:
        rec = dict(self.supervisor.record(0))
        if rec.get("fired"):
            td = self.touchdown
            rec |= {
                "touchdown_time": None if td is None else round(td[0], 4),
                "touchdown_speed": None if td is None else round(td[1], 4),
                "touchdown_part": None if td is None else td[2],
                "max_tilt_deg": round(self.max_tilt, 2),
                "final_height": round(self.end.get("height", math.nan), 4),
                "final_tilt_deg": round(self.end.get("tilt_deg", math.nan), 2),
            }
        return {"supervisor": rec}


def supervision(
    name: str, robot: Robot, config: str | None = None
) -> tuple[Supervisor | None, list[SupervisorMonitor]]:
    """The supervisor named ``name`` (``default`` or ``none``, see
    :func:`~hiercontrol.supervisor.make_supervisor`) with ``config`` (``FIELD=V[,...]``, see
    :func:`~hiercontrol.supervisor.config.parse_supervisor_config`) and the monitor that
    records it and ends a tripped run at rest; ``(None, [])`` for ``none``. One per run: both
    keep its state."""
    from hiercontrol.supervisor import make_supervisor
    from hiercontrol.supervisor.config import parse_supervisor_config

    if config and name == "none":
        raise ValueError("--supervisor-config tunes a supervisor: it needs --supervisor default")
    supervisor = make_supervisor(name, robot, parse_supervisor_config(config))
    return supervisor, [] if supervisor is None else [SupervisorMonitor(supervisor)]
