"""Extended Kalman filter from the IMU and leg kinematics (Bloesch et al. 2013, without the
orientation in the filter state), batched over envs.

State (18 per env, world frame): base position p, base velocity v, the four foot positions.
Process: the accelerometer, rotated by the orientation estimate with gravity removed, drives v;
the feet stay put, a swing foot with huge process noise. Measurements from Pinocchio: each foot's
position relative to the base, ``p_foot - p = R fk(q)``, and the stance feet's zero velocity,
``v = -R (J(q) qd + omega x fk(q))``. Orientation comes from the gyro, integrated alone or in a
complementary (Mahony) filter with the accelerometer. See docs/estimation.md.
"""

from __future__ import annotations

from typing import Literal

import eigenpy
import mujoco
import numpy as np
import pinocchio as pin
from pydantic import BaseModel, ConfigDict, Field

from hiercontrol.interfaces import StateEstimator
from hiercontrol.robots.conventions import quat_to_matrix
from hiercontrol.robots.model import Robot
from hiercontrol.types import Measurement, Reference, RobotState

ORIENTATIONS = ("gyro", "complementary")
CONTACT_SOURCES = ("reference", "force")
#: fault names, in the bit order of :attr:`EKFEstimator.flags`
FAULTS = ("gyro", "accel", "q", "qd", "foot_force", "no_contact", "covariance_reset")
GRAVITY = 9.81
_SKIP = 1e8  # measurement variance that switches a measurement off without changing shapes
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# In a LOCAL_WORLD_ALIGNED frame Jacobian at the identity base pose, the block of the base's
# angular velocity is -[p_foot]x: the foot position is read from it, no extra Pinocchio call.
_POS_ROW, _POS_COL = np.array([1, 2, 0]), np.array([5, 3, 4])


class EKFConfig(BaseModel):
    """Noise model and limits of :class:`EKFEstimator` (SI units; std per sample at the filter
    rate unless a rate is named). Tuned on the default sensor noise (docs/estimation.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    accel_std: float = Field(1.0, gt=0, description="acceleration input error std, m/s^2")
    foot_stance_std: float = Field(0.03, gt=0, description="stance foot drift, m/sqrt(s)")
    foot_touchdown_std: float = Field(
        0.1, ge=0, description="extra stance foot drift right after touchdown, m/sqrt(s)"
    )
    foot_swing_std: float = Field(100.0, gt=0, description="swing foot process noise, m/sqrt(s)")
    fk_pos_std: float = Field(0.005, gt=0, description="relative foot position noise, m")
    fk_vel_std: float = Field(0.05, gt=0, description="horizontal stance foot velocity noise, m/s")
    fk_vel_z_std: float = Field(0.3, gt=0, description="vertical stance foot velocity noise, m/s")
    touchdown_s: float = Field(
        0.02, ge=0, description="trust in a stance foot ramps from 0 to 1 over this time, s"
    )
    rolling: bool = Field(True, description="the spherical foot rolls without slipping")
    lost_contact_s: float = Field(0.25, gt=0, description="no stance foot this long: flag it, s")
    lost_contact_vel_std: float = Field(
        0.5, gt=0, description="zero-velocity pseudo-measurement std while contact is lost, m/s"
    )
    mahony_kp: float = Field(1.0, ge=0, description="complementary filter tilt gain, rad/s")
    mahony_ki: float = Field(0.05, ge=0, description="complementary filter gyro-bias gain, 1/s^2")
    accel_gate: float = Field(
        0.2, gt=0, description="tilt correction only while | |a| - g | < gate * g"
    )
    contact_threshold: float = Field(20.0, ge=0, description="foot force for contact, N")
    gyro_limit: float = Field(35.0, gt=0, description="|gyro| above this is a fault, rad/s")
    accel_limit: float = Field(160.0, gt=0, description="|accel| above this is a fault, m/s^2")
    joint_margin: float = Field(0.1, ge=0, description="allowed excursion past URDF limits, rad")
    joint_vel_factor: float = Field(2.0, gt=0, description="|qd| above this x limit is a fault")
    force_limit: float = Field(5000.0, gt=0, description="|foot force| above this is a fault, N")
    covariance_limit: float = Field(1e6, gt=0, description="a variance above this resets, m^2")


class EKFEstimator(StateEstimator):
    """IMU + leg-kinematics EKF returning a :class:`RobotState` like the ground truth's.

    ``contacts``: ``"reference"`` uses the reference's stance flags (the force sensors on the
    first tick, when there is no reference yet), ``"force"`` thresholds ``foot_force``.
    ``orientation``: ``"gyro"`` integrates the gyro alone (the paper), ``"complementary"``
    corrects roll and pitch with the accelerometer and estimates the gyro bias (default: lower
    error, see docs/estimation.md). ``dt`` is the update period (the control period).

    Bad input never reaches the output as NaN: a non-finite or out-of-range sensor is replaced
    by its last good value and its update skipped; :attr:`flags` (bit i = ``FAULTS[i]``, last
    tick), :attr:`fault_counts`, :attr:`last_reason` and :attr:`health` report it.
    """

    def __init__(
        self,
        robot: Robot,
        contacts: Literal["reference", "force"] = "force",
        orientation: Literal["gyro", "complementary"] = "complementary",
        dt: float = 0.001,
        config: EKFConfig | None = None,
    ):
        if contacts not in CONTACT_SOURCES:
            raise ValueError(f"contacts must be one of {CONTACT_SOURCES}, got {contacts!r}")
        if orientation not in ORIENTATIONS:
            raise ValueError(f"orientation must be one of {ORIENTATIONS}, got {orientation!r}")
        if not dt > 0:
            raise ValueError(f"dt must be > 0 s, got {dt}")
        self.robot, self.contacts, self.orientation, self.dt = robot, contacts, orientation, dt
        self.config = c = config or EKFConfig()
        self._model = robot.pin_model
        self._data = self._model.createData()
        self._fids = [self._model.getFrameId(f) for f in robot.foot_names]
        self._pin_idx = robot.pin_from_canonical
        self._qpin = pin.neutral(self._model)  # base at the origin, identity orientation
        self._vpin = np.zeros(self._model.nv)
        self._jac = np.empty((4, 6, self._model.nv))
        qd_lim = c.joint_vel_factor * robot.qd_limit
        self._lo = np.concatenate(
            [[-c.gyro_limit] * 3, [-c.accel_limit] * 3, robot.q_lower - c.joint_margin]
            + [-qd_lim, [-c.force_limit] * 4]
        )
        self._hi = np.concatenate(
            [[c.gyro_limit] * 3, [c.accel_limit] * 3, robot.q_upper + c.joint_margin]
            + [qd_lim, [c.force_limit] * 4]
        )
        self._sensor_slices = (slice(0, 3), slice(3, 6), slice(6, 18), slice(18, 30), slice(30, 34))
        self._q_base = np.array([1e-12] * 3 + [(c.accel_std * dt) ** 2] * 3)
        self._foot_var = (
            c.foot_stance_std**2 * dt,
            c.foot_touchdown_std**2 * dt,
            c.foot_swing_std**2 * dt,
        )
        self._touchdown_ticks = max(round(c.touchdown_s / dt), 1)
        self._lost_ticks = round(c.lost_contact_s / dt)
        self._radius = robot.foot_radius if c.rolling else 0.0
        self._p0 = np.array([1e-4] * 3 + [0.1**2] * 3 + [c.fk_pos_std**2] * 12)
        self._g = np.array([0.0, 0.0, -GRAVITY])
        self._x: np.ndarray | None = None

    # -- public state ------------------------------------------------------------------------

    @property
    def state_vector(self) -> np.ndarray:
        """(N, 18) world-frame [p, v, p_foot FR, FL, RR, RL] (foot centres)."""
        x = self._x.copy()
        x[:, 6:] += np.tile(x[:, :3], 4)
        return x

    @property
    def covariance(self) -> np.ndarray:
        """(N, 18, 18) covariance of :attr:`state_vector`.

        The filter keeps it in relative coordinates (foot minus base), an exact linear change of
        variables in which the measurement matrix is a selection; this maps it back.
        """
        t = np.eye(18)
        t[6:, :3] = np.tile(np.eye(3), (4, 1))
        return t @ self._cov @ t.T

    @property
    def health(self) -> dict:
        """Per-env fault summary: last tick's faults, counts since reset, last reason."""
        return {
            "ok": bool(not self.flags.any()),
            "faults_now": [[f for i, f in enumerate(FAULTS) if b >> i & 1] for b in self.flags],
            "counts": {k: v.tolist() for k, v in self.fault_counts.items()},
            "last_reason": list(self.last_reason),
            "ticks_since_contact": self._since_contact.tolist(),
        }

    # -- filter ------------------------------------------------------------------------------

    def reset(self, meas: Measurement) -> None:
        """Start at rest: orientation from the IMU's quaternion, height from the lowest foot
        on the ground, x and y from ``meas.qpos`` when the simulator gives it (else 0)."""
        n = meas.num_envs
        raw = np.clip(np.nan_to_num(self._raw(meas)), self._lo, self._hi)  # a usable reading
        self._last_raw = raw
        quat = np.array(meas.imu_quat, dtype=float)
        norm = np.linalg.norm(quat, axis=1)
        good = np.isfinite(norm) & (norm > 0.5)
        quat[good] /= norm[good, None]
        quat[~good] = (1.0, 0.0, 0.0, 0.0)
        self._quat = quat
        self._bias = np.zeros((n, 3))
        self._rot = quat_to_matrix(self._quat)
        self.flags = np.zeros(n, np.int64)
        self.fault_counts = {f: np.zeros(n, np.int64) for f in FAULTS}
        self.last_reason = [""] * n
        self._since_contact = np.zeros(n, np.int64)
        self._stance_ticks = np.zeros((n, 4), np.int64)
        self._contacts = np.ones((n, 4), bool)
        self._x = np.zeros((n, 18))
        self._cov = np.zeros((n, 18, 18))
        xy = meas.qpos[:, :2] if meas.qpos is not None else np.zeros((n, 2))
        self._reset_envs(np.ones(n, bool), raw, xy)

    def _reset_envs(self, envs: np.ndarray, raw: np.ndarray, xy: np.ndarray) -> None:
        """Restart ``envs`` at rest from the kinematics of ``raw``, the lowest foot on the
        ground at height 0, base x and y at ``xy`` (N, 2)."""
        fk, _, _ = self._kinematics(raw[:, 6:18], raw[:, 18:30], raw[:, 0:3])
        rel = np.matmul(fk, self._rot.transpose(0, 2, 1))
        x = self._x
        x[envs, :2] = xy[envs]
        x[envs, 2] = self.robot.foot_radius - rel[envs, :, 2].min(1)
        x[envs, 3:6] = 0.0
        x[envs, 6:] = rel[envs].reshape(-1, 12)
        self._cov[envs] = np.diag(self._p0)

    @staticmethod
    def _raw(meas: Measurement) -> np.ndarray:
        return np.concatenate((meas.gyro, meas.accel, meas.q, meas.qd, meas.foot_force), axis=1)

    def _kinematics(
        self, q: np.ndarray, qd: np.ndarray, omega: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Foot centres fk(q), their velocities J(q) qd + omega x fk(q) and the calves' angular
        velocities, each (N, 4, 3) in the trunk frame, from one Jacobian pass per env (the
        positions are read off the same Jacobians)."""
        n = q.shape[0]
        fk, twist = np.empty((n, 4, 3)), np.empty((n, 4, 6))
        m, d, jac, qp, vp = self._model, self._data, self._jac, self._qpin, self._vpin
        flat = jac.reshape(24, -1)
        for i in range(n):
            qp[7:] = q[i, self._pin_idx]
            vp[3:6] = omega[i]
            vp[6:] = qd[i, self._pin_idx]
            pin.computeJointJacobians(m, d, qp)
            for k, fid in enumerate(self._fids):
                jac[k] = pin.getFrameJacobian(m, d, fid, _LWA)
            fk[i] = jac[:, _POS_ROW, _POS_COL]
            twist[i] = (flat @ vp).reshape(4, 6)
        return fk, twist[:, :, :3], twist[:, :, 3:]

    def update(self, meas: Measurement, ref: Reference | None = None) -> RobotState:
        if self._x is None or self._x.shape[0] != meas.num_envs:
            self.reset(meas)
        c, dt = self.config, self.dt
        raw = self._raw(meas)
        in_range = (raw >= self._lo) & (raw <= self._hi)  # NaN compares False: a fault too
        if self.flags.any():
            self.flags[:] = 0
        if in_range.all():
            ok = None
        else:
            ok = np.stack([in_range[:, s].all(1) for s in self._sensor_slices], axis=1)
            for j, s in enumerate(self._sensor_slices):  # hold the last good reading
                raw[~ok[:, j], s] = self._last_raw[~ok[:, j], s]
            self._flag(~ok, range(5))
        self._last_raw = raw
        gyro, accel, q, qd, force = (raw[:, s] for s in self._sensor_slices)

        # contacts: the reference's stance flags, or the force sensors
        if self.contacts == "reference" and ref is not None:
            contacts = ref.stance
        elif ok is None or ok[:, 4].all():
            contacts = force > c.contact_threshold
        else:  # broken force sensor: the reference if any, else the last contacts
            fallback = ref.stance if ref is not None else self._contacts
            contacts = np.where(ok[:, 4:5], force > c.contact_threshold, fallback)
        self._contacts = contacts
        self._stance_ticks = ticks = np.where(contacts, self._stance_ticks + 1, 0)
        trust = np.minimum(ticks * (1.0 / self._touchdown_ticks), 1.0)  # 0 in swing

        # orientation
        omega = gyro - self._bias
        corr = omega
        if self.orientation == "complementary":
            norm = np.sqrt((accel * accel).sum(1))
            gate = np.abs(norm - GRAVITY) < c.accel_gate * GRAVITY
            if ok is not None:
                gate &= ok[:, 1]
            # measured minus estimated "up" direction in the body frame (Mahony's error)
            err = np.cross(accel / np.maximum(norm, 1e-9)[:, None], self._rot[:, 2])
            err *= gate[:, None]
            corr = omega + c.mahony_kp * err
            self._bias -= (c.mahony_ki * dt) * err
        integrate_quat(self._quat, corr, dt)
        rot = self._rot = quat_to_matrix(self._quat)

        # leg kinematics, rotated into the world frame in one product: foot positions relative
        # to the base, foot-centre velocities relative to the base, rolling velocities
        fk, lin, ang = self._kinematics(q, qd, omega)
        roll = self._radius * np.cross(ang, rot[:, None, 2])  # centre over the contact point
        world = np.matmul(np.concatenate((fk, lin - roll, roll), axis=1), rot.transpose(0, 2, 1))
        n = q.shape[0]

        # process: the IMU's acceleration in the world frame drives v; stance feet roll
        x, cov = self._x, self._cov
        acc = (rot @ accel[:, :, None])[:, :, 0] + self._g
        st, td, sw = self._foot_var
        foot_var = np.where(contacts, st + (1.0 - trust) * td, sw)
        qdiag = np.concatenate((np.broadcast_to(self._q_base, (n, 6)), foot_var.repeat(3, 1)), 1)
        if ok is not None and not ok[:, 1].all():  # no accelerometer: constant velocity
            acc[~ok[:, 1]] = 0.0
            qdiag[~ok[:, 1], 3:6] *= 1e4
        xb = x.reshape(n, 6, 3)  # blocks p, v, r_1..r_4 (a view)
        dp = xb[:, 1] * dt + (0.5 * dt * dt) * acc
        xb[:, 0] += dp
        xb[:, 1] += acc * dt
        xb[:, 2:] += world[:, 8:] * dt - dp[:, None]  # relative coordinates: r = p_foot - p
        _propagate(cov, dt)
        cov.reshape(n, 324)[:, ::19] += qdiag

        # measurements: relative foot positions (all feet) and the base velocity from the
        # stance feet, averaged with weights (horizontal: the trust ramp; vertical: contact)
        weights = np.stack((trust, contacts.astype(float)), axis=1)  # (N, 2, 4)
        wsum = weights.sum(2)
        vel = -(weights @ world[:, 4:8]) / np.maximum(wsum, 1e-9)[:, :, None]  # (N, 2, 3)
        y = np.empty((n, 15))
        y[:, :2] = vel[:, 0, :2] - x[:, 3:5]
        y[:, 2] = vel[:, 1, 2] - x[:, 5]
        y[:, 3:] = world[:, :4].reshape(n, 12) - x[:, 6:]
        rvar = np.empty((n, 15))
        rvar[:, :2] = c.fk_vel_std**2 / np.maximum(wsum[:, :1], 1e-3)
        rvar[:, 2] = c.fk_vel_z_std**2 / np.maximum(wsum[:, 1], 1e-3)
        rvar[:, 3:] = c.fk_pos_std**2
        self._since_contact = np.where(wsum[:, 1] > 0, 0, self._since_contact + 1)
        if not (wsum > 0).all():
            lost = self._since_contact > self._lost_ticks
            for k, axes in ((0, slice(0, 2)), (1, slice(2, 3))):
                none = wsum[:, k] == 0
                # no trusted stance foot: no velocity measurement; long lost: a weak v = 0
                rvar[none, axes] = np.where(lost[none, None], c.lost_contact_vel_std**2, _SKIP)
                y[none, axes] = np.where(lost[none, None], -x[none, 3:6][:, axes], 0.0)
            self._flag(lost[:, None], [5])
        if ok is not None:
            bad_q, bad_qd = ~ok[:, 2], ~ok[:, 3]
            rvar[bad_q | bad_qd, :3] = _SKIP
            y[bad_q | bad_qd, :3] = 0.0
            rvar[bad_q, 3:] = _SKIP
            y[bad_q, 3:] = 0.0
        solved, failed = kalman_solve(cov, rvar, y)
        pht = cov[:, :, 3:]  # P H^T
        x += (pht @ solved[:, :, 18:])[:, :, 0]
        cov -= pht @ solved[:, :, :18]
        cov += cov.transpose(0, 2, 1)  # numpy buffers the overlapping transpose
        cov *= 0.5
        self._check_health(raw, failed)
        return RobotState.trusted(
            base_pos=x[:, :3].copy(),
            base_quat=self._quat.copy(),
            base_lin_vel=(x[:, None, 3:6] @ rot)[:, 0],
            base_ang_vel=omega,
            gravity=-rot[:, 2],
            q=q,
            qd=qd,
            contacts=contacts,
        )

    def _check_health(self, raw: np.ndarray, failed: np.ndarray) -> None:
        """Reset envs whose covariance blew up or whose state went non-finite."""
        diag = self._cov.reshape(-1, 324)[:, ::19]
        fine = ((diag > 0) & (diag < self.config.covariance_limit)).all(1)
        if fine.all() and not failed.any() and np.isfinite(self._x).all():
            return
        bad_quat = ~np.isfinite(self._quat).all(1)
        bad = ~fine | ~np.isfinite(self._x).all(1) | bad_quat | failed
        self._quat[bad_quat] = (1.0, 0.0, 0.0, 0.0)
        self._rot[bad_quat] = np.eye(3)
        self._bias[bad] = 0.0
        keep_xy = np.isfinite(self._x[:, :2]).all(1)
        self._reset_envs(bad, raw, np.where(keep_xy[:, None], self._x[:, :2], 0.0))
        self._flag(bad[:, None], [6])

    def _flag(self, bad: np.ndarray, faults) -> None:
        """Record faults: ``bad`` (N, len(faults)) bool."""
        for j, f in enumerate(faults):
            hit = bad[:, j]
            if hit.any():
                self.flags[hit] |= 1 << f
                self.fault_counts[FAULTS[f]][hit] += 1
                for i in np.flatnonzero(hit):
                    self.last_reason[i] = FAULTS[f]


def _propagate(cov: np.ndarray, dt: float) -> None:
    """cov <- F cov F^T in place for the relative coordinates (p += v dt, r_i -= v dt).

    Row then column operations on 3-blocks (p, v, r_1..r_4) instead of two 18x18 products.
    """
    n = cov.shape[0]
    blocks = cov.reshape(n, 6, 3, 18)  # a view: cov stays C-contiguous (in-place updates only)
    rows = blocks[:, 1] * dt
    blocks[:, 0] += rows
    blocks[:, 2:] -= rows[:, None]
    blocks = cov.reshape(n, 18, 6, 3)
    cols = blocks[:, :, 1] * dt
    blocks[:, :, 0] += cols
    blocks[:, :, 2:] -= cols[:, :, None]


def integrate_quat(quat: np.ndarray, omega: np.ndarray, dt: float) -> None:
    """quat <- quat * exp(omega dt / 2), normalised, in place; ``omega`` (N, 3) body frame."""
    if quat.shape[0] == 1:  # deployment: MuJoCo's C routine beats any numpy expression
        mujoco.mju_quatIntegrate(quat[0], omega[0], dt)
        mujoco.mju_normalize4(quat[0])
        return
    norm = np.sqrt((omega * omega).sum(1))
    half = 0.5 * dt * norm
    axis = omega / np.where(norm > 0, norm, 1.0)[:, None]
    dq = np.concatenate((np.cos(half)[:, None], np.sin(half)[:, None] * axis), axis=1)
    w1, v1 = quat[:, :1], quat[:, 1:]
    w2, v2 = dq[:, :1], dq[:, 1:]
    out = np.concatenate(
        (w1 * w2 - (v1 * v2).sum(1, keepdims=True), w1 * v2 + w2 * v1 + np.cross(v1, v2)), axis=1
    )
    quat[:] = out / np.sqrt((out * out).sum(1, keepdims=True))


def kalman_solve(cov: np.ndarray, rvar: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """S^-1 [H P | y] (N, 15, 19) for H selecting states 3..17, S = H P H^T + diag(rvar).

    Returns it with a (N,) mask of envs whose S was not positive definite (their rows are 0).
    A Cholesky solve: at batch 1 through Eigen (eigenpy ships with Pinocchio), whose call costs
    a fraction of numpy.linalg's at this size.
    """
    n = cov.shape[0]
    s = cov[:, 3:, 3:].copy()
    s.reshape(n, 225)[:, ::16] += rvar
    rhs = np.concatenate((cov[:, 3:, :], y[:, :, None]), axis=2)
    failed = np.zeros(n, bool)
    if n > 1:
        try:
            return np.linalg.solve(s, rhs), failed
        except np.linalg.LinAlgError:
            pass
    out = np.zeros_like(rhs)
    for i in range(n):
        llt = eigenpy.LLT(s[i])
        if llt.info() != eigenpy.ComputationInfo.Success:
            failed[i] = True
        else:
            out[i] = llt.solve(rhs[i])
    return out, failed
