"""Observation noise: what the policy sees in training, a deployed estimator's error on it.

The paper trains on the simulator's truth and models no sensor noise. A deployed policy reads a
state estimate (the EKF: velocity off by about 0.1 m/s on the course, docs/estimation.md) and
noisy encoders. Each field is a half-width ``s``: every policy step adds U[-s, s] to that field
of the actor's observation (legged_gym's noise model); the critic keeps the truth. All zero
(the default) is the paper's noise-free observation, and draws nothing from the generator.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hiercontrol.policies.observation import OBS_DIM, obs_slices

#: config field -> the Table 1 fields it perturbs (an encoder's error enters q_err and qd_err)
_FIELDS = {
    "base_lin_vel": ("base_lin_vel",),
    "base_ang_vel": ("base_ang_vel",),
    "gravity": ("gravity",),
    "joint_pos": ("q_err",),
    "joint_vel": ("qd_err",),
}


class ObservationNoiseConfig(BaseModel):
    """Half-widths of the uniform noise on the actor's observation (0: none)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    base_lin_vel: float = Field(0.0, ge=0, le=1.0, description="m/s, body frame")
    base_ang_vel: float = Field(0.0, ge=0, le=2.0, description="rad/s, body frame")
    gravity: float = Field(0.0, ge=0, le=0.5, description="unit gravity vector, body frame")
    joint_pos: float = Field(0.0, ge=0, le=0.2, description="rad, on every joint's q_err")
    joint_vel: float = Field(0.0, ge=0, le=5.0, description="rad/s, on every joint's qd_err")

    def half_widths(self) -> np.ndarray:
        """(OBS_DIM,) half-width of each observation column."""
        out, sl = np.zeros(OBS_DIM), obs_slices()
        for key, fields in _FIELDS.items():
            for name in fields:
                out[sl[name]] = getattr(self, key)
        return out

    @property
    def enabled(self) -> bool:
        return any(getattr(self, key) > 0 for key in _FIELDS)


class ObservationNoise:
    """Draws the noise of :class:`ObservationNoiseConfig` for a batch of observations."""

    def __init__(self, cfg: ObservationNoiseConfig):
        self.cfg = cfg
        self.scale = cfg.half_widths()
        self.columns = np.flatnonzero(self.scale)  # only these draw

    def sample(self, rng: np.random.Generator, num_envs: int) -> np.ndarray:
        """(num_envs, OBS_DIM) float64 noise: U[-s, s] per column, zero where s = 0."""
        out = np.zeros((num_envs, OBS_DIM))
        if self.columns.size:
            u = rng.uniform(-1.0, 1.0, size=(num_envs, self.columns.size))
            out[:, self.columns] = u * self.scale[self.columns]
        return out
