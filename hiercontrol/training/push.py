"""Pushes: a random change of the base's velocity at random times, the recovery event.

The paper's training has none. On the course, what the floating blocks leave in the base's
motion fells the randomised policies on the slippery patch 0.5 m later and not 2 m later: a
recovery event is the lever tried on it (what it did: docs/training.md). Each env is pushed at
a policy step with probability ``dt / interval_s`` (Poisson times, mean ``interval_s`` apart);
a push adds U[-v, v] to the base's world-frame x and y velocity and U[-w, w] to its
body-frame angular velocity (legged_gym's ``push_robots``, mjlab's
``push_by_setting_velocity``). ``interval_s = 0`` (the default) pushes never and draws nothing.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field


class PushConfig(BaseModel):
    """When and how hard the base is pushed (``interval_s`` 0: never)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    interval_s: float = Field(0.0, ge=0, le=60, description="mean time between pushes, s")
    lin_vel: float = Field(0.5, ge=0, le=2.0, description="x and y velocity change, m/s")
    ang_vel: float = Field(0.5, ge=0, le=5.0, description="angular velocity change, rad/s")

    @property
    def enabled(self) -> bool:
        return self.interval_s > 0 and (self.lin_vel > 0 or self.ang_vel > 0)


def push(
    cfg: PushConfig, state: np.ndarray, qvel0: int, dt: float, rng: np.random.Generator
) -> np.ndarray:
    """Push some of the envs of ``state`` (N, nstate), in place; the pushed envs' indices.

    ``qvel0`` is the column of the free joint's first velocity (world x); the body-frame
    angular velocity follows the linear one, as MuJoCo lays out a free joint.
    """
    if not cfg.enabled:
        return np.zeros(0, dtype=np.int64)
    ids = np.flatnonzero(rng.random(state.shape[0]) < dt / cfg.interval_s)
    if ids.size:
        dv = rng.uniform(-1.0, 1.0, size=(ids.size, 5))
        state[ids, qvel0 : qvel0 + 2] += cfg.lin_vel * dv[:, :2]
        state[ids, qvel0 + 3 : qvel0 + 6] += cfg.ang_vel * dv[:, 2:]
    return ids
