"""Constant-action policies: eq. 3's nominal gains, or zero target offsets for fixed PD."""

from __future__ import annotations

import numpy as np

from hiercontrol.interfaces import Policy
from hiercontrol.policies.observation import OBS_DIM


class NominalPolicy(Policy):
    """The same action for every env and step: 0 by default (open loop around the reference).

    ``action`` (action_dim,) sets another constant, e.g. ``law.encode_gains(gains)``.
    """

    def __init__(self, action_dim: int, obs_dim: int = OBS_DIM, action: np.ndarray | None = None):
        if action_dim <= 0:
            raise ValueError(f"NominalPolicy.action_dim must be > 0, got {action_dim}")
        self.action_dim, self.obs_dim = action_dim, obs_dim
        if action is None:
            action = np.zeros(action_dim)
        action = np.asarray(action, dtype=float)
        if action.shape != (action_dim,) or np.any(np.abs(action) > 1):
            raise ValueError(f"NominalPolicy.action must be {action_dim} values in [-1, 1]")
        self.action = action

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.repeat(self.action[None], obs.shape[0], axis=0)
