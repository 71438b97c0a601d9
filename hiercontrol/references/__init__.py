"""Reference generators: the trot of eq. 1 (offline table, leg IK) and standing still."""

from hiercontrol.references.config import TrotConfig
from hiercontrol.references.ik import LegKinematics
from hiercontrol.references.report import plot_foot_trajectory, reference_report
from hiercontrol.references.stand import StandReference
from hiercontrol.references.trot import TrotReference

__all__ = [
    "LegKinematics",
    "StandReference",
    "TrotConfig",
    "TrotReference",
    "plot_foot_trajectory",
    "reference_report",
]
