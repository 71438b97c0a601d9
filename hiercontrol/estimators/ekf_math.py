"""Small batched kernels of the EKF: quaternion integration, the blockwise Kalman solve."""

from __future__ import annotations

import math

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
    """Per foot frame, what :func:`legs_one` needs, for legs built like the A1's and Go1's:
    a hip joint about x at (x, y, 0) on the trunk, then thigh and calf joints about y at
    (0, y, 0) and (0, 0, z), the foot frame at (0, 0, z) on the calf, nothing rotated.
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


def legs_one(chains: list[tuple], vals: list[float], w0: float, w1: float, w2: float):
    """Closed-form leg kinematics of one robot in the trunk frame, as Python floats (what
    :meth:`EKFEstimator._kinematics` takes from Pinocchio, in far fewer calls).

    ``vals`` the raw sensor vector, ``w`` the trunk's angular velocity. Returns, per leg, the
    foot centre p, its velocity J(q) qd + w x p and the calf's angular velocity.
    """
    cos, sin = math.cos, math.sin
    pos, vel, omg = [], [], []
    for i1, i2, i3, hx, hy, d, lc, lf in chains:
        q2, d1, d2, d3 = vals[i2], vals[i1 + 12], vals[i2 + 12], vals[i3 + 12]
        c1, s1, c2, s2 = cos(vals[i1]), sin(vals[i1]), cos(q2), sin(q2)
        q23 = q2 + vals[i3]
        w3x, w3z = sin(q23) * lf, cos(q23) * lf  # calf joint to foot, Ry(q2 + q3) (0, 0, lf)
        w2x, w2z = s2 * lc + w3x, c2 * lc + w3z  # thigh joint to foot
        uy, uz = c1 * d - s1 * w2z, s1 * d + c1 * w2z  # Rx(q1) (w2x, d, w2z), hip to foot
        px, py, pz = hx + w2x, hy + uy, uz
        # thigh and calf: qd_k (R e_y) x (R w_k) = R (qd_k (w_kz, 0, -w_kx)); hip: qd1 e_x x u
        a = d2 * w2z + d3 * w3z
        b = -(d2 * w2x + d3 * w3x)
        pos.append((px, py, pz))
        vel.append(
            (
                a + (w1 * pz - w2 * py),
                -d1 * uz - s1 * b + (w2 * px - w0 * pz),
                d1 * uy + c1 * b + (w0 * py - w1 * px),
            )
        )
        d23 = d2 + d3
        omg.append((w0 + d1, w1 + d23 * c1, w2 + d23 * s1))
    return pos, vel, omg


class KalmanSolveOne:
    """:func:`kalman_solve` for one env on buffers that persist between calls: the same Eigen
    factorisation of the same block-diagonal matrix, so the same numbers, in a few calls.

    The right-hand side is kept transposed (Eigen's column-major order, which eigenpy takes
    without a copy), so that the innovations are one contiguous run of 20 numbers.
    """

    def __init__(self, fk_var: float) -> None:
        self._block = np.zeros((10, 10))  # the off-diagonal blocks stay 0
        step = self._block.strides[1]
        # both 5x5 diagonal blocks as one (2, 5, 5) view, and the diagonal
        self._blocks = np.lib.stride_tricks.as_strided(
            self._block, shape=(2, 5, 5), strides=(55 * step, 10 * step, step)
        )
        self._diag = self._block.reshape(100)[::11]
        self._fk_var = fk_var
        self._r_feet = np.array(([0.0] + [fk_var] * 4) * 2)  # the velocity rows' are added apart
        self._rhs_t = np.empty((8, 10))  # [H P | y]^T
        self._rhs_cov = self._rhs_t[:6].reshape(6, 2, 5)
        self._rhs_y = self._rhs_t[6:].reshape(20)
        self._llt = eigenpy.LLT(10)
        self._ok = eigenpy.ComputationInfo.Success

    def __call__(
        self, cov: np.ndarray, var_h: float, var_v: float, var_f: float, ys: list
    ) -> np.ndarray | None:
        """S^-1 [H P | y] (2, 5, 8), or ``None`` where S is not positive definite.

        ``cov`` (2, 6, 6) the predicted covariance; the measurement variances: velocity
        (horizontal, vertical), foot positions; ``ys`` the innovations, 20 numbers: x of the
        velocity and the feet, then z, then y, then 5 zeros.
        """
        self._blocks[:] = cov[:, 1:, 1:]
        if var_f == self._fk_var:
            self._diag += self._r_feet
        else:
            self._diag += [0.0] + [var_f] * 4 + [0.0] + [var_f] * 4
        block = self._block
        block[0, 0] += var_h
        block[5, 5] += var_v
        self._rhs_cov[:] = cov[:, 1:].transpose(2, 0, 1)
        self._rhs_y[:] = ys
        llt = self._llt
        llt.compute(block)
        if llt.info() != self._ok:
            return None
        return llt.solve(self._rhs_t.T).reshape(2, 5, 8)
