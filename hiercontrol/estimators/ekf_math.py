"""Small batched kernels of the EKF: quaternion integration, the blockwise Kalman solve; the
legs' description for the compiled batch-of-one step (:mod:`~hiercontrol.estimators.ekf_kernel`).
"""

from __future__ import annotations

import eigenpy
import mujoco
import numpy as np


def levi_civita() -> np.ndarray:
    """L (9, 3) with a x b = (a b^T).reshape(9) @ L (numpy's cross costs ~20x more at N=1)."""
    eps = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps[j, k, i], eps[k, j, i] = 1.0, -1.0
    return eps.reshape(9, 3)


_LEVI_CIVITA = levi_civita()


def integrate_quat(quat: np.ndarray, omega: np.ndarray, dt: float) -> None:
    """quat <- quat * exp(omega dt / 2), normalised, in place; ``omega`` (N, 3) body frame."""
    if quat.shape[0] == 1:  # deployment: MuJoCo's C routine beats any numpy expression
        mujoco.mju_quatIntegrate(quat[0], omega[0], dt)
        mujoco.mju_normalize4(quat[0])
        return
    norm = np.sqrt((omega * omega).sum(1))
    half = 0.5 * dt * norm
    axis = omega / np.where(norm > 0, norm, 1.0)[:, None]
    w2, v2 = np.cos(half)[:, None], np.sin(half)[:, None] * axis
    w1, v1 = quat[:, :1], quat[:, 1:]
    cross = (v1[:, :, None] * v2[:, None, :]).reshape(-1, 9) @ _LEVI_CIVITA
    out = np.concatenate((w1 * w2 - (v1 * v2).sum(1, keepdims=True), w1 * v2 + w2 * v1 + cross), 1)
    quat[:] = out / np.sqrt((out * out).sum(1, keepdims=True))


def kalman_solve(cov: np.ndarray, rvar: np.ndarray, ypad: np.ndarray):
    """S^-1 [H P | y] (N, 2, 5, 8) per axis block, H selecting states 1..5 of (p, v, r_1..r_4),
    S = H P H^T + diag(rvar); y: x and y innovations for the horizontal block, z (and a zero
    column) for the vertical one. Returns it with a (N,) mask of envs whose S was not positive
    definite (their rows are 0). At batch 1 a Cholesky solve through Eigen (eigenpy ships with
    Pinocchio), whose call costs a fraction of numpy.linalg's at this size.
    """
    n = cov.shape[0]
    s = cov[:, :, 1:, 1:] + 0.0
    s.reshape(n, 2, 25)[:, :, ::6] += rvar
    ys = ypad.reshape(n, 2, 2, 5).transpose(0, 1, 3, 2)  # (N, 2, 5, 2)
    rhs = np.concatenate((cov[:, :, 1:], ys), axis=3)
    failed = np.zeros(n, bool)
    if n > 1:
        try:
            return np.linalg.solve(s, rhs), failed
        except np.linalg.LinAlgError:
            pass
    out = np.zeros_like(rhs)
    block = np.zeros((10, 10))  # both axis blocks in one block-diagonal factorisation
    for i in range(n):
        block[:5, :5], block[5:, 5:] = s[i, 0], s[i, 1]
        llt = eigenpy.LLT(block)
        if llt.info() != eigenpy.ComputationInfo.Success:
            failed[i] = True
        else:
            out[i] = llt.solve(rhs[i].reshape(10, 8)).reshape(2, 5, 8)
    return out, failed


def leg_chains(model, frame_ids, q_index) -> list[tuple] | None:
    """Per foot frame, what :func:`~hiercontrol.estimators.ekf_kernel.leg_kinematics` needs,
    for legs built like the A1's and Go1's: a hip joint about x at (x, y, 0) on the trunk, then
    thigh and calf joints about y at (0, y, 0) and (0, 0, z), the foot frame at (0, 0, z) on
    the calf, nothing rotated.
    ``None`` for other kinematics (the filter then asks Pinocchio).

    Each entry: the raw indices of the hip, thigh and calf positions (``q_index(joint
    name)``, velocities 12 further on), hip x and y, thigh y, calf z, foot z.
    """
    chains = []
    for fid in frame_ids:
        frame = model.frames[fid]
        calf = frame.parentJoint
        thigh = model.parents[calf]
        hip = model.parents[thigh]
        kinds = [model.joints[j].shortname() for j in (hip, thigh, calf)]
        placements = [model.jointPlacements[j] for j in (hip, thigh, calf)] + [frame.placement]
        t = [pl.translation for pl in placements]
        if (
            kinds != ["JointModelRX", "JointModelRY", "JointModelRY"]
            or model.parents[hip] != 1
            or any(not np.array_equal(pl.rotation, np.eye(3)) for pl in placements)
            or t[0][2] != 0
            or t[1][0] != 0
            or t[1][2] != 0
            or any(t[k][0] != 0 or t[k][1] != 0 for k in (2, 3))
        ):
            return None
        idx = tuple(q_index(model.names[j]) for j in (hip, thigh, calf))
        chains.append(idx + tuple(float(v) for v in (t[0][0], t[0][1], t[1][1], t[2][2], t[3][2])))
    return chains
