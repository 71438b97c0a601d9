"""State estimators: ground truth from the simulator (training), EKF for deployment."""

from hiercontrol.estimators.ground_truth import GroundTruthEstimator

__all__ = ["GroundTruthEstimator"]
