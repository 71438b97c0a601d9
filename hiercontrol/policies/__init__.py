"""Policies and the Table 1 observation builder."""

from hiercontrol.policies.mlp import MLPPolicy, TracedMLPPolicy
from hiercontrol.policies.nominal import NominalPolicy
from hiercontrol.policies.observation import OBS_DIM, OBS_LAYOUT, build_observation, obs_slices
from hiercontrol.policies.process import ProcessPolicy
from hiercontrol.policies.threaded import ThreadedPolicy

__all__ = ["OBS_DIM", "OBS_LAYOUT", "MLPPolicy", "NominalPolicy", "ProcessPolicy",
           "ThreadedPolicy", "TracedMLPPolicy", "build_observation", "obs_slices"]  # fmt: skip
