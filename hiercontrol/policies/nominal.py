"""The policy that always outputs 0: eq. 3's nominal gains, or zero target offsets for fixed PD."""

from __future__ import annotations

import numpy as np

from hiercontrol.interfaces import Policy
from hiercontrol.policies.observation import OBS_DIM


class NominalPolicy(Policy):
    """Action 0 for every env: the open-loop baseline (reference tracked with nominal gains)."""

    def __init__(self, action_dim: int, obs_dim: int = OBS_DIM):
        if action_dim <= 0:
            raise ValueError(f"NominalPolicy.action_dim must be > 0, got {action_dim}")
        self.action_dim, self.obs_dim = action_dim, obs_dim

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((obs.shape[0], self.action_dim))
