"""Quaternion, velocity-frame and joint-order conversions between MuJoCo and Pinocchio.

MuJoCo: quaternion (w, x, y, z); free-joint linear velocity in the world frame, angular in the
body frame. Pinocchio: quaternion (x, y, z, w); free-flyer velocity (linear and angular) in the
body frame. Joint arrays inside hiercontrol use the canonical order (``Robot.joint_names``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hiercontrol.xp import Array, const, namespace


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) to Pinocchio (x, y, z, w)."""
    return q[..., [1, 2, 3, 0]]


def quat_xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """Pinocchio (x, y, z, w) to MuJoCo (w, x, y, z)."""
    return q[..., [3, 0, 1, 2]]


def _quat_matrix_basis() -> np.ndarray:
    """C (16, 9) with R.ravel() = kron(q, q) @ C for a unit quaternion q = (w, x, y, z)."""
    c = np.zeros((4, 4, 3, 3))
    w, x, y, z = range(4)
    for a, b, i, j, s in [
        (w, w, 0, 0, 1), (x, x, 0, 0, 1), (y, y, 0, 0, -1), (z, z, 0, 0, -1),
        (w, w, 1, 1, 1), (x, x, 1, 1, -1), (y, y, 1, 1, 1), (z, z, 1, 1, -1),
        (w, w, 2, 2, 1), (x, x, 2, 2, -1), (y, y, 2, 2, -1), (z, z, 2, 2, 1),
        (x, y, 0, 1, 2), (w, z, 0, 1, -2), (x, z, 0, 2, 2), (w, y, 0, 2, 2),
        (x, y, 1, 0, 2), (w, z, 1, 0, 2), (y, z, 1, 2, 2), (w, x, 1, 2, -2),
        (x, z, 2, 0, 2), (w, y, 2, 0, -2), (y, z, 2, 1, 2), (w, x, 2, 1, 2),
    ]:  # fmt: skip
        c[a, b, i, j] += s
    return c.reshape(16, 9)


_QUAT_BASIS = _quat_matrix_basis()


def quat_to_matrix(q: Array) -> Array:
    """Rotation matrices (N, 3, 3) world-from-body from unit quaternions (N, 4) (w, x, y, z)."""
    if q.shape[0] == 1 and isinstance(
        q, np.ndarray
    ):  # the deployment case: one C call beats any numpy expression
        r = np.empty((1, 3, 3))
        mujoco.mju_quat2Mat(r.reshape(9), q[0])
        return r
    # One outer product and one matmul: cheap at batch 1, where numpy call overhead dominates.
    # numpy or torch (the device path) alike
    qq = (q[:, :, None] * q[:, None, :]).reshape(q.shape[0], 16)
    return (qq @ const(_QUAT_BASIS, q)).reshape(q.shape[0], 3, 3)


def rotate_inverse(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Express world vectors ``v`` (N, 3) in the body frame of orientations ``q`` (N, 4)."""
    if q.shape[0] == 1:  # deployment: two C calls instead of building the matrix
        out, qc = np.empty((1, 3)), np.empty(4)
        mujoco.mju_negQuat(qc, q[0])
        mujoco.mju_rotVecQuat(out[0], np.ascontiguousarray(v[0]), qc)
        return out
    return np.matmul(v[:, None, :], quat_to_matrix(q))[:, 0]


def quat_to_rpy(q: Array) -> Array:
    """Roll, pitch, yaw (N, 3) (ZYX convention) from quaternions (N, 4) (w, x, y, z)."""
    xp = namespace(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = xp.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = xp.asin(xp.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = xp.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return xp.stack([roll, pitch, yaw], axis=-1)


def mj_to_pin_q(qpos: np.ndarray, pin_from_mj: np.ndarray) -> np.ndarray:
    """MuJoCo qpos (N, 7 + nj) to Pinocchio q (N, 7 + nj)."""
    return np.concatenate(
        [qpos[:, :3], quat_wxyz_to_xyzw(qpos[:, 3:7]), qpos[:, 7:][:, pin_from_mj]], axis=1
    )


def mj_to_pin_v(qpos: np.ndarray, qvel: np.ndarray, pin_from_mj: np.ndarray) -> np.ndarray:
    """MuJoCo qvel (N, 6 + nj) to Pinocchio v (N, 6 + nj): linear velocity into the body frame."""
    lin_body = rotate_inverse(qpos[:, 3:7], qvel[:, :3])
    return np.concatenate([lin_body, qvel[:, 3:6], qvel[:, 6:][:, pin_from_mj]], axis=1)


def pin_to_mj_q(q: np.ndarray, mj_from_pin: np.ndarray) -> np.ndarray:
    """Pinocchio q (N, 7 + nj) to MuJoCo qpos (N, 7 + nj)."""
    return np.concatenate(
        [q[:, :3], quat_xyzw_to_wxyz(q[:, 3:7]), q[:, 7:][:, mj_from_pin]], axis=1
    )
