"""Thresholds of :class:`~hiercontrol.supervisor.default.DefaultSupervisor`'s detectors and the
timing of its safe mode (SI units). The defaults keep clean runs quiet with a margin over what
they reach (docs/robustness.md, "Safety supervisor")."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

from hiercontrol.overrides import override_fields
from hiercontrol.supervisor.schema import SCHEMA_VERSION, ramp_fits


class SafeModeConfig(BaseModel):
    """The safe mode: a damped stop (joint damping only), then a crouch to ``lying_pose`` under a
    stiffness that ramps up from zero, a hold, and a ramp back to damping only (lying at rest)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kd: float = Field(3.0, gt=0, le=20, description="joint damping throughout, Nms/rad")
    damping_s: float = Field(0.3, ge=0, le=5, description="damping only before the crouch, s")
    crouch_kp: float = Field(40.0, gt=0, le=200, description="stiffness of the crouch, Nm/rad")
    crouch_s: float = Field(1.0, gt=0, le=10, description="time to reach the lying pose, s")
    ramp_s: float = Field(0.2, gt=0, le=5, description="stiffness ramp up and down, s")
    hold_s: float = Field(0.5, ge=0, le=10, description="lying pose held before the release, s")
    lying_pose: tuple[float, float, float] = Field(
        (0.0, 1.2, -2.6), description="hip, thigh, calf of every leg, rad"
    )

    @model_validator(mode="after")
    def _ramp_fits(self) -> SafeModeConfig:
        why = ramp_fits(self.ramp_s, self.crouch_s)  # the rule a bundle checks too
        if why is not None:
            raise ValueError(why)
        return self


class SupervisorConfig(BaseModel):
    """One threshold per detector; a run whose signal passes it trips the supervisor."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    # encoders
    range_margin: float = Field(0.1, ge=0, le=1, description="reading past the joint range, rad")
    jump_speed: float = Field(
        60.0, gt=0, le=1000, description="reading change per tick over dt above this, rad/s"
    )
    stuck_s: float = Field(0.01, gt=0, le=1, description="reading unchanged this long, s")
    stuck_resolution: float = Field(
        0.0, ge=0, le=0.01, description="a change at most this is no change (encoder LSB), rad"
    )
    stuck_velocity: float = Field(
        0.5, gt=0, le=50, description="... while |qd| read or referenced is above this, rad/s"
    )
    stuck_torque: float = Field(
        0.5, gt=0, le=100, description="... or the torque on it changed more since, Nm"
    )
    # motors: a torque reading short of the command (a loose joint)
    motor_share: float = Field(
        0.25,
        ge=0,
        le=1,
        description="torque reading under this share of the command is a shortfall (0: off)",
    )
    motor_min_torque: float = Field(2.0, ge=0, le=100, description="... of a command over this, Nm")
    motor_s: float = Field(0.02, gt=0, le=1, description="... for this long, s")
    # a locked joint (its motor short, the joint still): the policy walks on it, so it stops
    # the gait itself before the safe mode (whose damped stop at speed strikes a hip); 0.5 s
    # stopped 40 of 40 flat runs at 1 m/s, 1 s 39 of 40, 2 s 18 of 20 (docs/robustness.md)
    locked_stop_s: float = Field(
        0.5,
        ge=0,
        le=10,
        description="a locked joint: the command ramps to zero over this, s (0: left to the "
        "policy, untripped)",
    )
    locked_stand_s: float = Field(
        1.0, ge=0, le=10, description="... then the policy stands this long, s"
    )
    # IMU and estimator
    imu_frozen_s: float = Field(0.01, gt=0, le=1, description="IMU readings unchanged, s")
    imu_quat_tolerance: float = Field(
        0.1, gt=0, le=1, description="|quaternion norm - 1| above this is a lost IMU"
    )
    innovation_gate: float = Field(
        1000.0, gt=0, description="estimator's normalised innovation squared above this"
    )
    innovation_s: float = Field(0.1, gt=0, le=1, description="... for this long, s")
    velocity_std_gate: float = Field(
        1.0, gt=0, le=100, description="estimator's velocity std above this, m/s"
    )
    # policy
    policy_periods: float = Field(
        2.0, ge=1, le=100, description="no action for this many policy periods"
    )
    # a fall in progress
    max_tilt_deg: float = Field(45.0, gt=0, le=180, description="torso tilt from upright, deg")
    min_height: float = Field(0.12, ge=0, le=1, description="torso height over its lowest foot, m")
    # 10 rad/s tripped a stair stumble the policy recovered from (course start 131: 10.2)
    max_tilt_rate: float = Field(15.0, gt=0, le=100, description="roll-pitch rate, rad/s")
    # torque saturation
    saturation_share: float = Field(
        0.99, gt=0, le=1, description="|torque| at this share of its limit is saturated"
    )
    saturation_s: float = Field(0.2, gt=0, le=10, description="saturated this long, s")
    # a loose joint: moving, but not where its law drives it (off by default: on the course
    # the variable-impedance policy holds its joints up to 1.2 rad off the reference)
    tracking_error: float = Field(
        0.0,
        ge=0,
        le=3.2,
        description="|target - reading| of a moving joint above this, rad (0: off)",
    )
    tracking_s: float = Field(0.05, gt=0, le=10, description="... for this long, s")
    safe_mode: SafeModeConfig = Field(default_factory=SafeModeConfig)


def parse_supervisor_config(text: str | None) -> SupervisorConfig:
    """``FIELD=V[,...]`` (``--supervisor-config``; ``safe_mode.FIELD=V`` for the safe mode's) as
    a :class:`SupervisorConfig`: the defaults with those fields. None or empty: the defaults."""
    return override_fields(SupervisorConfig(), text, "--supervisor-config")


__all__ = ["SCHEMA_VERSION", "SafeModeConfig", "SupervisorConfig", "parse_supervisor_config"]
