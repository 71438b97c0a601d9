"""Model-based feed-forward along a reference: each stance leg carries its share of the weight.

The paper's joint law (eq. 2) has only the policy's feed-forward; with the nominal action
(kp = 12 Nm/rad, tau_ff = 0) the A1 cannot carry its own weight (measured: it sinks onto its
belly within 0.5 s of standing). Computing the static support torque offline, along the offline
reference, keeps the 1 kHz path free of dynamics and lets the nominal policy stand and trot.
It is an extension (``gravity_feedforward=False`` gives the paper's law exactly).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hiercontrol.references.ik import LegKinematics
from hiercontrol.robots.model import Robot

GRAVITY = 9.81


def leg_jacobians(kin: LegKinematics, q: np.ndarray) -> np.ndarray:
    """Foot Jacobians (M, 4, 3, 3) in the trunk frame: d foot_k / d (hip, thigh, calf)_k."""
    m = q.shape[0]
    jac = np.empty((m, 4, 3, 3))
    for j in range(3):
        qd = np.zeros_like(q)
        qd[:, j::3] = 1.0  # legs are independent: one joint kind of every leg at once
        jac[..., j] = kin.foot_velocity(q, qd)
    return jac


def support_torque(
    kin: LegKinematics, q: np.ndarray, stance: np.ndarray, leg_force: np.ndarray | float
) -> np.ndarray:
    """Joint torques (M, 12) so that each stance foot pushes down with ``leg_force`` newtons.

    tau_k = -J_k^T (0, 0, f) (the ground pushes up with f on the foot); swing legs get 0.
    The trunk is taken as level, as in the reference.
    """
    jac = leg_jacobians(kin, q)
    f = np.broadcast_to(np.asarray(leg_force, dtype=float), stance.shape) * stance
    tau = -jac[:, :, 2, :] * f[..., None]  # J^T (0,0,f) picks the z row
    return tau.reshape(q.shape[0], 12)


def balanced_forces(robot: Robot, kin: LegKinematics, q: np.ndarray) -> np.ndarray:
    """Vertical foot forces (4,) holding the robot statically at pose ``q`` (1, 12), feet down.

    The minimum-norm solution of: forces sum to the weight, and their moments about the
    centre of mass vanish (the A1's COM sits 9 mm behind the hips' centre, so equal shares pitch
    it backwards).
    """
    data = robot.pin_model.createData()
    com = pin.centerOfMass(
        robot.pin_model, data, robot.pin_q(np.zeros(3), np.array([1.0, 0, 0, 0]), q[0])
    )
    feet = kin.fk(q)[0]
    a = np.vstack([np.ones(4), feet[:, 0], feet[:, 1]])
    b = robot.mass * GRAVITY * np.array([1.0, com[0], com[1]])
    return a.T @ np.linalg.solve(a @ a.T, b)
