"""Robot models: ``load_robot("a1")`` gives the Pinocchio model, MuJoCo spec and joint order."""

from hiercontrol.robots.model import ROBOTS, Robot, available_robots, load_robot

__all__ = ["ROBOTS", "Robot", "available_robots", "load_robot"]
