"""Tuning of :class:`~hiercontrol.estimators.ekf.EKFEstimator` (noises, gates, rates)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from hiercontrol.overrides import override_fields


class EKFConfig(BaseModel):
    """Noise model and limits of :class:`EKFEstimator` (SI units; std per sample at the filter
    rate unless a rate is named). Tuned on the default sensor noise (docs/estimation.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    accel_std: float = Field(1.0, gt=0, description="acceleration input error std, m/s^2")
    foot_stance_std: float = Field(0.03, gt=0, description="stance foot drift, m/sqrt(s)")
    foot_swing_std: float = Field(100.0, gt=0, description="swing foot process noise, m/sqrt(s)")
    fk_pos_std: float = Field(0.005, gt=0, description="relative foot position noise, m")
    fk_vel_std: float = Field(0.05, gt=0, description="horizontal stance foot velocity noise, m/s")
    fk_vel_z_std: float = Field(0.2, gt=0, description="vertical stance foot velocity noise, m/s")
    touchdown_vel_std: float = Field(
        0.6, ge=0, description="extra foot velocity noise at touchdown (the foot still slides), m/s"
    )
    touchdown_tau: float = Field(
        0.012, gt=0, description="time constant of the touchdown velocity noise's decay, s"
    )
    rolling: bool = Field(True, description="the spherical foot rolls without slipping")
    update_every: int = Field(4, ge=1, le=20, description="filter step every this many ticks")
    lost_contact_s: float = Field(0.25, gt=0, description="no stance foot this long: flag it, s")
    lost_contact_vel_std: float = Field(
        0.1, gt=0, description="zero-velocity pseudo-measurement std while contact is lost, m/s"
    )
    mahony_kp: float = Field(0.3, ge=0, description="complementary filter tilt gain, rad/s")
    mahony_ki: float = Field(0.02, ge=0, description="complementary filter gyro-bias gain, 1/s^2")
    contact_threshold: float = Field(20.0, ge=0, description="foot force for contact, N")
    gyro_limit: float = Field(35.0, gt=0, description="|gyro| above this is a fault, rad/s")
    accel_limit: float = Field(160.0, gt=0, description="|accel| above this is a fault, m/s^2")
    joint_margin: float = Field(0.1, ge=0, description="allowed excursion past URDF limits, rad")
    joint_vel_factor: float = Field(2.0, gt=0, description="|qd| above this x limit is a fault")
    force_limit: float = Field(5000.0, gt=0, description="|foot force| above this is a fault, N")
    covariance_limit: float = Field(1e6, gt=0, description="a variance above this resets, m^2")
    gyro_calibration_s: float = Field(
        1.0,
        ge=0,
        le=10,
        description="the robot stands still this long before the start; the mean gyro reading "
        "is the initial bias (the yaw axis's is observable no other way), s",
    )


def parse_ekf(text: str) -> EKFConfig:
    """``FIELD=V[,...]`` (``--ekf``) as an :class:`EKFConfig`: the defaults with those fields."""
    return override_fields(EKFConfig(), text, "--ekf")
