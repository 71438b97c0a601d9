"""The simulator's truth as the state estimate (what training uses, per the paper)."""

from __future__ import annotations

from hiercontrol.interfaces import StateEstimator
from hiercontrol.robots.conventions import quat_to_matrix
from hiercontrol.types import Measurement, Reference, RobotState


class GroundTruthEstimator(StateEstimator):
    """Reads the privileged fields of a :class:`Measurement`.

    Body-frame velocity and gravity come from the simulator's sensors when present, else they
    are rotated out of ``qpos``/``qvel``.
    Contacts come from the foot touch sensors: force above ``contact_threshold`` newtons.
    """

    def __init__(self, contact_threshold: float = 1.0):
        if contact_threshold < 0:
            raise ValueError(f"contact_threshold must be >= 0, got {contact_threshold}")
        self.contact_threshold = contact_threshold

    def update(self, meas: Measurement, ref: Reference | None = None) -> RobotState:
        qpos, qvel = meas.qpos, meas.qvel
        if qpos is None or qvel is None:
            raise ValueError(
                "GroundTruthEstimator needs Measurement.qpos and .qvel (simulator truth)"
            )
        quat = qpos[:, 3:7]
        lin_body, gravity = meas.true_lin_vel, meas.true_gravity
        if lin_body is None or gravity is None:
            rot = quat_to_matrix(quat)  # body-frame vectors are R^T v, the row vector v R
            lin_body, gravity = (qvel[:, None, :3] @ rot)[:, 0], -rot[:, 2]
        return RobotState.trusted(
            base_pos=qpos[:, :3],
            base_quat=quat,
            base_lin_vel=lin_body,
            base_ang_vel=qvel[:, 3:6],
            gravity=gravity,
            q=meas.q,
            qd=meas.qd,
            contacts=meas.foot_force > self.contact_threshold,
        )
