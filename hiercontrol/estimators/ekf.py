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
    fk_vel_z_std: float = Field(0.2, gt=0, description="vertical stance foot velocity noise, m/s")
    touchdown_vel_std: float = Field(
        0.6, ge=0, description="extra foot velocity noise at touchdown (the foot still slides), m/s"
    )
    touchdown_tau: float = Field(
        0.012, gt=0, description="time constant of the touchdown velocity noise's decay, s"
    )
    touchdown_s: float = Field(
        0.02, gt=0, description="a stance foot's extra drift ramps down over this time, s"
    )
    rolling: bool = Field(True, description="the spherical foot rolls without slipping")
    lost_contact_s: float = Field(0.25, gt=0, description="no stance foot this long: flag it, s")
    lost_contact_vel_std: float = Field(
        0.5, gt=0, description="zero-velocity pseudo-measurement std while contact is lost, m/s"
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


class EKFEstimator(StateEstimator):
    """IMU + leg-kinematics EKF returning a :class:`RobotState` like the ground truth's.

    ``contacts``: ``"force"`` thresholds ``foot_force`` (default: lower error, see
    docs/estimation.md), ``"reference"`` takes the reference's stance flags (the force sensors
    on the first tick, before there is a reference). ``orientation``: ``"gyro"`` integrates the
    gyro alone (the paper), ``"complementary"`` corrects roll and pitch with the accelerometer
    and estimates the gyro bias (default: lower error). ``dt`` is the update (control) period.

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
        pin_idx = robot.pin_from_canonical
        self._qqd_idx = np.concatenate((6 + pin_idx, 18 + pin_idx))  # raw -> pin q, qd
        self._qpin = pin.neutral(self._model)  # base at the origin, identity orientation
        self._vpin = np.zeros(self._model.nv)
        self._jac = np.empty((4, 6, self._model.nv))
        qd_lim = c.joint_vel_factor * robot.qd_limit
        lo = np.concatenate(
            [[-c.gyro_limit] * 3, [-c.accel_limit] * 3, robot.q_lower - c.joint_margin]
            + [-qd_lim, [-c.force_limit] * 4]
        )
        hi = np.concatenate(
            [[c.gyro_limit] * 3, [c.accel_limit] * 3, robot.q_upper + c.joint_margin]
            + [qd_lim, [c.force_limit] * 4]
        )
        self._lo, self._hi, self._mid, self._half = lo, hi, (lo + hi) / 2, (hi - lo) / 2
        # Relative coordinates r_i = p_foot_i - p: x' = [x, acc, roll] @ G, P' = F P F^T + Q
        f = np.eye(18)
        f[0:3, 3:6] = dt * np.eye(3)
        f[6:, 3:6] = np.tile(-dt * np.eye(3), (4, 1))
        self._f, self._ft = f, f.T.copy()
        b = np.zeros((18, 15))
        b[0:3, 0:3] = 0.5 * dt * dt * np.eye(3)
        b[3:6, 0:3] = dt * np.eye(3)
        b[6:, 0:3] = np.tile(-0.5 * dt * dt * np.eye(3), (4, 1))
        b[6:, 3:] = dt * np.eye(12)
        self._g_prop = np.concatenate((f, b), axis=1).T.copy()  # (33, 18)
        self._qv = (c.accel_std * dt) ** 2
        # Per-leg tables over ticks since touchdown (0: swing; the last entry holds on): the
        # velocity measurement's information (1 / variance) horizontally and vertically, and
        # the foot's process variance.
        k = np.arange(max(round(8 * c.touchdown_tau / dt), round(c.touchdown_s / dt)) + 2)
        extra = (c.touchdown_vel_std * np.exp(-k * dt / c.touchdown_tau)) ** 2
        # Vertically the foot sinks into the ground at touchdown and rises back before lift-off:
        # unweighted over the stance that averages out, down-weighted touchdowns would not.
        info = np.stack((1.0 / (c.fk_vel_std**2 + extra), np.full(k.size, c.fk_vel_z_std**-2)), 1)
        info[0] = 0.0
        self._vel_info = info  # (K, 2)
        trust = np.minimum(k * dt / c.touchdown_s, 1.0)
        foot_var = (c.foot_stance_std**2 + (1 - trust) * c.foot_touchdown_std**2) * dt
        foot_var[0] = c.foot_swing_std**2 * dt
        self._foot_var = np.repeat(foot_var[:, None], 3, axis=1)  # (K, 3)
        self._kmax = k[-1]
        # rolling foot: centre velocity r (w x e_z) = w @ roll, w the calf's angular velocity
        r = robot.foot_radius if c.rolling else 0.0
        self._roll = np.array([[0.0, -r, 0.0], [r, 0.0, 0.0], [0.0, 0.0, 0.0]])
        # Mahony's error kp (a / g) x up as one product with the outer product a up^T
        self._cross_kp = _LEVI_CIVITA * (c.mahony_kp / GRAVITY)
        self._ki_over_kp = c.mahony_ki / c.mahony_kp if c.mahony_kp > 0 else 0.0
        self._lost_ticks = round(c.lost_contact_s / dt)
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
    def gyro_bias(self) -> np.ndarray:
        """(N, 3) gyro bias estimate, rad/s (0 with ``orientation="gyro"``)."""
        return self._bias.copy()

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
        self._ticks = np.zeros((n, 4), np.int64)
        self._contacts = np.ones((n, 4), bool)
        self._rvar = np.full((n, 15), self.config.fk_pos_std**2)
        self._x = np.zeros((n, 18))
        self._cov = np.zeros((n, 18, 18))
        self._count = 0
        xy = meas.qpos[:, :2] if meas.qpos is not None else np.zeros((n, 2))
        self._reset_envs(np.ones(n, bool), raw, xy)

    def _reset_envs(self, envs: np.ndarray, raw: np.ndarray, xy: np.ndarray) -> None:
        """Restart ``envs`` at rest from the kinematics of ``raw``, the lowest foot on the
        ground at height 0, base x and y at ``xy`` (N, 2)."""
        fk, _ = self._kinematics(raw)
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

    def _kinematics(self, raw: np.ndarray, omega: np.ndarray | None = None):
        """Foot centres fk(q) (N, 4, 3) and twists (N, 4, 6): foot-centre velocity
        J(q) qd + omega x fk(q) and the calf's angular velocity, in the trunk frame.

        One Jacobian pass per env; the positions are read off the same Jacobians.
        """
        n = raw.shape[0]
        fk, twist = np.empty((n, 4, 3)), np.empty((n, 4, 6))
        m, d, jac, qp, vp = self._model, self._data, self._jac, self._qpin, self._vpin
        flat = jac.reshape(24, -1)
        qqd = raw[:, self._qqd_idx]
        for i in range(n):
            qp[7:] = qqd[i, :12]
            vp[6:] = qqd[i, 12:]
            vp[3:6] = raw[i, :3] if omega is None else omega[i]
            pin.computeJointJacobians(m, d, qp)
            for k, fid in enumerate(self._fids):
                jac[k] = pin.getFrameJacobian(m, d, fid, _LWA)
            fk[i] = jac[:, _POS_ROW, _POS_COL]
            twist[i] = (flat @ vp).reshape(4, 6)
        return fk, twist

    def update(self, meas: Measurement, ref: Reference | None = None) -> RobotState:
        if self._x is None or self._x.shape[0] != meas.num_envs:
            self.reset(meas)
        c = self.config
        raw = self._raw(meas)
        ok = None
        if self.flags.any():
            self.flags[:] = 0
        if not (np.abs(raw - self._mid) <= self._half).all():  # NaN compares False: a fault
            raw, ok = self._screen(raw)
        self._last_raw = raw
        n = raw.shape[0]
        gyro, accel, force = raw[:, 0:3], raw[:, 3:6], raw[:, 30:34]

        # contacts: the reference's stance flags, or the force sensors
        if self.contacts == "reference" and ref is not None:
            contacts = ref.stance
        else:
            contacts = force > c.contact_threshold
            if ok is not None and not ok[:, 4].all():  # broken sensor: reference, else last
                fallback = ref.stance if ref is not None else self._contacts
                contacts = np.where(ok[:, 4:5], contacts, fallback)
        self._contacts = contacts
        self._ticks = ticks = np.minimum((self._ticks + 1) * contacts, self._kmax)

        # orientation: the gyro, with Mahony's accelerometer feedback on roll and pitch
        omega = gyro - self._bias
        if self.orientation == "complementary":
            # the specific force is not normalised: the error is linear in it, so the gait's
            # accelerations average out over a stride (normalising or gating on |a| biased it)
            outer = (accel[:, :, None] * self._rot[:, 2, None, :]).reshape(n, 9)
            err = outer @ self._cross_kp  # kp (a / g) x up
            if ok is not None:
                err *= ok[:, 1:2]
            self._bias -= (self._ki_over_kp * self.dt) * err
            integrate_quat(self._quat, omega + err, self.dt)
        else:
            integrate_quat(self._quat, omega, self.dt)
        rot = self._rot = quat_to_matrix(self._quat)

        # leg kinematics; the stance feet's velocities averaged with their information weights
        # (horizontal, vertical) before one rotation into the world frame with everything else
        fk, twist = self._kinematics(raw, omega)
        w = self._vel_info[ticks].transpose(0, 2, 1)  # (N, 2, 4)
        wsum = w.sum(2)
        body = np.concatenate(
            (fk, twist[:, :, 3:], accel[:, None], (w @ twist).reshape(n, 4, 3)), 1
        )
        world = body @ rot.transpose(0, 2, 1)  # fk 0:4, calf w 4:8, accel 8, sums 9:13
        roll = world[:, 4:8] @ self._roll  # (N, 4, 3) foot-centre velocity while rolling
        vsum = world[:, 10::2] @ self._roll - world[:, 9:13:2]  # (N, 2, 3)
        vmeas = (vsum / np.maximum(wsum, 1e-12)[:, :, None]).reshape(n, 6)[:, _VSEL]

        # process: the IMU's world-frame acceleration drives v; stance feet roll
        acc = world[:, 8] + self._g
        if ok is not None and not ok[:, 1].all():  # no accelerometer: constant velocity
            acc[~ok[:, 1]] = 0.0
        x = self._x = np.concatenate((self._x, acc, roll.reshape(n, 12)), 1) @ self._g_prop
        cov = self._f @ self._cov @ self._ft
        diag = cov.reshape(n, 324)[:, ::19]
        diag[:, 3:6] += self._qv
        diag[:, 6:] += self._foot_var[ticks].reshape(n, 12)
        if ok is not None and not ok[:, 1].all():  # dead reckoning without the IMU: uncertain
            diag[~ok[:, 1], 3:6] += 1e4 * self._qv

        # measurements: base velocity (3) and relative foot positions (12), selecting x[3:]
        y = np.concatenate((vmeas, world[:, :4].reshape(n, 12)), 1) - x[:, 3:]
        rvar = self._rvar
        rvar[:, :3] = 1.0 / np.maximum(wsum[:, _WSEL], 1.0 / _SKIP)
        if not wsum[:, 1].all() or ok is not None:
            rvar, y = self._degraded(ok, wsum, rvar.copy(), y, x)
        elif self._since_contact.any():
            self._since_contact[:] = 0
        solved, failed = kalman_solve(cov, rvar, y)  # S^-1 [H P | y]
        pht = cov[:, :, 3:]  # P H^T
        x += (pht @ solved[:, :, 18:])[:, :, 0]
        cov -= pht @ solved[:, :, :18]
        self._cov = cov
        self._count += 1
        if self._count % 16 == 0:  # rounding makes it drift from symmetric, slowly
            cov += cov.transpose(0, 2, 1)
            cov *= 0.5
        self._check_health(raw, failed)
        return RobotState.trusted(
            base_pos=x[:, :3].copy(),
            base_quat=self._quat.copy(),
            base_lin_vel=(x[:, None, 3:6] @ rot)[:, 0],
            base_ang_vel=omega,
            gravity=-rot[:, 2],
            q=raw[:, 6:18],
            qd=raw[:, 18:30],
            contacts=contacts,
        )

    def _screen(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Replace out-of-range or non-finite sensors by their last good reading; flag them.

        Returns the cleaned reading and ``ok`` (N, 5): gyro, accel, q, qd, foot force fine."""
        in_range = (raw >= self._lo) & (raw <= self._hi)
        ok = np.stack([in_range[:, s].all(1) for s in _SENSORS], axis=1)
        raw = raw.copy()
        for j, s in enumerate(_SENSORS):
            raw[~ok[:, j], s] = self._last_raw[~ok[:, j], s]
        self._flag(~ok, range(5))
        return raw, ok

    def _degraded(self, ok, wsum, rvar, y, x) -> tuple[np.ndarray, np.ndarray]:
        """Measurement noise and innovations without contact or with broken joint sensors."""
        none = wsum[:, 1] == 0
        self._since_contact = np.where(none, self._since_contact + 1, 0)
        lost = none & (self._since_contact > self._lost_ticks)
        y[none, :3] = 0.0  # no stance foot: no velocity measurement (rvar is _SKIP)
        # contact lost for long: a weak v = 0 keeps the dead reckoning from running away
        rvar[lost, :3] = self.config.lost_contact_vel_std**2
        y[lost, :3] = -x[lost, 3:6]
        self._flag(lost[:, None], [5])
        if ok is not None:
            for bad, cols in ((~ok[:, 2] | ~ok[:, 3], slice(0, 3)), (~ok[:, 2], slice(3, 15))):
                rvar[bad, cols] = _SKIP  # the kinematics need q (and qd for the velocity)
                y[bad, cols] = 0.0
        return rvar, y

    def _check_health(self, raw: np.ndarray, failed: np.ndarray) -> None:
        """Reset envs whose covariance blew up or whose state went non-finite."""
        diag = self._cov.reshape(-1, 324)[:, ::19]
        lim = self.config.covariance_limit
        if diag.min() > 0 and diag.max() < lim and np.isfinite(self._x.sum()) and not failed.any():
            return  # NaN fails every comparison above
        bad_quat = ~np.isfinite(self._quat).all(1)
        fine = ((diag > 0) & (diag < lim)).all(1) & np.isfinite(self._x).all(1)
        bad = ~fine | bad_quat | failed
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


def _levi_civita() -> np.ndarray:
    """L (9, 3) with a x b = (a b^T).reshape(9) @ L (numpy's cross costs ~20x more at N=1)."""
    eps = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps[j, k, i], eps[k, j, i] = 1.0, -1.0
    return eps.reshape(9, 3)


_LEVI_CIVITA = _levi_civita()
_SENSORS = (slice(0, 3), slice(3, 6), slice(6, 18), slice(18, 30), slice(30, 34))
_VSEL = np.array([0, 1, 5])  # x, y of the horizontal mean; z of the vertical mean
_WSEL = np.array([0, 0, 1])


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
