"""Parameters of the trot reference (section 2.1 of the paper)."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class TrotConfig(BaseModel):
    """Parameters of the trot reference; paper values as defaults, SI units.

    ``lift_share``/``land_share`` (choice) set how much of the swing is IK of the Cartesian
    lift-off/touch-down curve; the rest is joint-space interpolation. The (vx, vy) table spans
    ``[vx_min, vx_max] x [-vy_max, vy_max]`` with spacing at most ``vx_step``/``vy_step``.
    ``gravity_feedforward`` (extension, choice: on) adds the static support torque of the stance
    legs to the reference as ``Reference.tau_ff``; off gives the paper's law exactly.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    h_torso_ref: float = Field(0.30, gt=0, description="torso (hip) height above ground, m")
    period: float = Field(0.25, gt=0, description="gait period T, s")
    stance_ratio: float = Field(0.3, gt=0, lt=1, description="stance share mu of the period")
    h_raise: float = Field(0.12, ge=0, description="foot raise above the stance height, m")
    x_foot0: float = Field(0.0, description="nominal foot x offset from the hip joint, m")
    y_foot0: float = Field(0.08, ge=0, description="lateral foot offset from the hip joint, m")
    phase_offsets: tuple[float, float, float, float] = (0.0, 0.5, 0.5, 0.0)  # FR, FL, RR, RL
    vx_min: float = Field(-1.0, description="table range, m/s")
    vx_max: float = Field(3.0, description="table range, m/s")
    vx_step: float = Field(0.05, gt=0, description="largest table spacing in vx, m/s")
    vy_max: float = Field(0.0, ge=0, description="table covers vy in [-vy_max, vy_max], m/s")
    vy_step: float = Field(0.05, gt=0, description="largest table spacing in vy, m/s")
    phase_samples: int = Field(400, ge=16, description="table samples per period")
    lift_share: float = Field(0.2, gt=0, lt=0.5, description="IK lift-off share of the swing")
    land_share: float = Field(0.2, gt=0, lt=0.5, description="IK touch-down share of the swing")
    gravity_feedforward: bool = Field(True, description="static support torque as tau_ff")

    @field_validator("phase_offsets")
    @classmethod
    def _offsets_in_unit(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if any(not 0.0 <= x < 1.0 for x in v):
            raise ValueError(f"each phase offset must be in [0, 1), got {v}")
        return v

    @model_validator(mode="after")
    def _range(self) -> TrotConfig:
        if self.vx_min > self.vx_max:
            raise ValueError(f"vx_min ({self.vx_min}) must not exceed vx_max ({self.vx_max})")
        return self

    @property
    def gait(self) -> tuple[float, float, float]:
        """(T, mu, h_torso_ref): the gait parameters the policy observes (Table 1)."""
        return (self.period, self.stance_ratio, self.h_torso_ref)

    def check_command(self, v: float, vy: float = 0.0) -> None:
        """Raise if a command lies outside the table (queries would clip it)."""
        if not self.vx_min <= v <= self.vx_max:
            raise ValueError(
                f"cmd_vel={v} m/s is outside the reference table [{self.vx_min}, {self.vx_max}]"
            )
        if abs(vy) > self.vy_max:
            raise ValueError(
                f"cmd_vy={vy} m/s is outside the reference table [-{self.vy_max}, {self.vy_max}]"
                " (reference.vy_max)"
            )

    def vx_grid(self) -> np.ndarray:
        """Table velocities in x, uniform from vx_min to vx_max."""
        n = int(np.ceil((self.vx_max - self.vx_min) / self.vx_step - 1e-9)) + 1
        return np.linspace(self.vx_min, self.vx_max, max(n, 1))

    def vy_grid(self) -> np.ndarray:
        """Table velocities in y, uniform and symmetric; just 0 when vy_max is 0."""
        if self.vy_max == 0:
            return np.zeros(1)
        n = int(np.ceil(2 * self.vy_max / self.vy_step - 1e-9)) + 1
        return np.linspace(-self.vy_max, self.vy_max, n)
