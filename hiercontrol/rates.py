"""The one timing model: physics, control and policy rates and the policy latency.

Deployment (:class:`hiercontrol.controller.MultiRateController`) and training
(:class:`hiercontrol.training.window.WindowRunner`, built from ``EnvConfig.rates``) both take
their decimations and delay from a :class:`Rates`, so the two cannot disagree about timing.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Rates(BaseModel):
    """Rates of the layers. Each must divide the physics rate; the latency is whole physics steps.

    Estimator, reference generator and joint law run at ``control_hz``; the policy at
    ``policy_hz``; an action computed from the observation at t acts from t + ``latency_s``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    physics_hz: int = Field(1000, gt=0)
    control_hz: int = Field(1000, gt=0)
    policy_hz: int = Field(50, gt=0)
    latency_s: float = Field(0.02, ge=0.0, le=1.0)

    @model_validator(mode="after")
    def _divides(self) -> Rates:
        if self.physics_hz % self.control_hz:
            raise ValueError(
                f"control_hz={self.control_hz} must divide physics_hz={self.physics_hz}"
            )
        if self.control_hz % self.policy_hz:
            raise ValueError(f"policy_hz={self.policy_hz} must divide control_hz={self.control_hz}")
        # New parameters are picked up on control ticks, so the latency is whole control periods.
        steps = self.latency_s * self.control_hz
        if abs(steps - round(steps)) > 1e-6:
            raise ValueError(
                f"latency_s={self.latency_s} must be a multiple of the control period "
                f"1/{self.control_hz} s"
            )
        return self

    @property
    def physics_dt(self) -> float:
        return 1.0 / self.physics_hz

    @property
    def policy_dt(self) -> float:
        """Seconds per policy step: ``policy_decimation`` physics steps."""
        return self.policy_decimation * self.physics_dt

    @property
    def control_decimation(self) -> int:
        return self.physics_hz // self.control_hz

    @property
    def policy_decimation(self) -> int:
        return self.physics_hz // self.policy_hz

    @property
    def latency_steps(self) -> int:
        return round(self.latency_s * self.physics_hz)


__all__ = ["Rates"]
