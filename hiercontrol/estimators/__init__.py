"""State estimators: ground truth from the simulator (training), EKF for deployment."""

from __future__ import annotations

from hiercontrol.estimators.ekf import EKFConfig, EKFEstimator
from hiercontrol.estimators.ground_truth import GroundTruthEstimator
from hiercontrol.interfaces import StateEstimator
from hiercontrol.robots.model import Robot

#: names :func:`make_estimator` accepts
ESTIMATORS = ("ground-truth", "ekf")


def make_estimator(name: str, robot: Robot, **kwargs) -> StateEstimator:
    """Build an estimator by its CLI name; ``kwargs`` go to its constructor.

    ``ground-truth``: :class:`GroundTruthEstimator` (``robot`` unused); ``ekf``:
    :class:`EKFEstimator` (e.g. ``contacts="force"``, ``orientation="gyro"``).
    """
    if name == "ground-truth":
        return GroundTruthEstimator(**kwargs)
    if name == "ekf":
        return EKFEstimator(robot, **kwargs)
    raise ValueError(f"unknown estimator {name!r}; available: {', '.join(ESTIMATORS)}")


__all__ = ["ESTIMATORS", "EKFConfig", "EKFEstimator", "GroundTruthEstimator", "make_estimator"]
