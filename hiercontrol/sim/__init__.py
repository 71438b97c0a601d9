"""Simulation: MuJoCo worlds and stepping."""

from hiercontrol.sim.single import Simulation, SimulationDiverged

__all__ = ["Simulation", "SimulationDiverged"]
