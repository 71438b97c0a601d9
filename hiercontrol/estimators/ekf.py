"""Extended Kalman filter from the IMU and leg kinematics (Bloesch et al. 2013, without the
orientation in the filter state), batched over envs.

State (18 per env, world frame): base position p, base velocity v, the four foot positions.
Process: the accelerometer, rotated by the orientation estimate with gravity removed, drives v;
stance feet stay put (rolling), a swing foot has huge process noise. Measurements from Pinocchio:
each foot's position relative to the base, ``p_foot - p = R fk(q)``, and the base velocity from
the stance feet, ``v = -R (J(q) qd + omega x fk(q))``. Orientation comes from the gyro, integrated
alone or in a complementary (Mahony) filter with the accelerometer. See docs/estimation.md.

Every noise is isotropic or split horizontal / vertical in the world frame, so the covariance of
x, y and z decouples exactly: one 6x6 block (p, v, 4 feet along one axis) shared by x and y, one
for z. The filter runs on those blocks (an 18x18 matrix would cost the same arithmetic in 9x the
numpy calls' work, and numpy's per-call overhead is what bounds a batch of one). One file: the
filter's config, state, prediction and updates are one concept and are read together.

A batch of one (deployment) runs its own copy of the step, :meth:`EKFEstimator._update_one`:
there a numpy call costs microseconds whatever its size, so the filter step is one compiled
call (:mod:`hiercontrol.estimators.ekf_kernel`, numba) on flat arrays that the attributes here
view. It reproduces the batched path's libraries operation for operation (OpenBLAS's FMA sums,
Eigen's Cholesky and solves, MuJoCo's quaternion steps): S is ill-conditioned (a swing foot's
variance against the kinematics' noise), and rounding changes in the covariance reach 1e-12 in
the velocity within a few hundred steps, where those in the states stay at 1e-15.
tests/test_ekf_reference.py holds both paths to a recorded run.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from hiercontrol.estimators.ekf_config import EKFConfig
from hiercontrol.estimators.ekf_math import integrate_quat, kalman_solve, leg_chains, levi_civita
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
_SENSORS = (slice(0, 3), slice(3, 6), slice(6, 18), slice(18, 30), slice(30, 34))
_VSEL = np.array([0, 1, 5])  # x, y of the horizontally weighted mean; z of the vertical one
_AXIS_GROUP = (0, 0, 1)  # x and y share the horizontal covariance block, z has its own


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
        self.calibration_s = c.gyro_calibration_s
        self._bias0: np.ndarray | None = None  # from calibrate(): the bias a reset starts at
        self._model = robot.pin_model
        self._data = self._model.createData()
        self._fids = [self._model.getFrameId(f) for f in robot.foot_names]
        pin_idx = robot.pin_from_canonical
        self._qqd_idx = np.concatenate((6 + pin_idx, 18 + pin_idx))  # raw -> pin q, qd
        self._qpin = pin.neutral(self._model)  # base at the origin, identity orientation
        self._vpin = np.zeros(self._model.nv)
        qd_lim = c.joint_vel_factor * robot.qd_limit
        lo = np.concatenate(
            [np.full(3, -c.gyro_limit), np.full(3, -c.accel_limit), robot.q_lower - c.joint_margin]
            + [-qd_lim, np.full(4, -c.force_limit)]
        )
        hi = np.concatenate(
            [np.full(3, c.gyro_limit), np.full(3, c.accel_limit), robot.q_upper + c.joint_margin]
            + [qd_lim, np.full(4, c.force_limit)]
        )
        self._lo, self._hi, self._mid, self._inv_half = lo, hi, (lo + hi) / 2, 2 / (hi - lo)
        # One axis, relative coordinates r_i = p_foot_i - p, state (p, v, r_1..r_4). A step of
        # m ticks (h = m dt) with the window's mean acceleration a: x' = [F | b] [x; a] with
        # F = I + h E (E, v into p and the r_i) and b = (h^2/2, h, -h^2/2 x4); the covariance
        # P' = F P F^T + Q_m, Q_m = sum_j F_j Q F_j^T exactly for the per-tick process noise
        self._every = c.update_every
        e = np.zeros((6, 6))
        e[0, 1], e[2:, 1] = 1.0, -1.0
        ev, qv = np.eye(6)[1], (c.accel_std * dt) ** 2
        # by window length m: ([F | b], gravity's share, F, F^T, Q_m)
        self._steps: dict[int, tuple[np.ndarray, ...]] = {}
        for m in range(1, self._every + 1):
            h = m * dt
            b = np.array([0.5 * h * h, h] + [-0.5 * h * h] * 4)
            f = np.eye(6) + h * e
            us = [ev + j * dt * e @ ev for j in range(m)]
            qm = qv * sum((np.outer(u, u) for u in us), np.zeros((6, 6)))
            g_share = b[:, None] * np.array([0.0, 0.0, -GRAVITY])
            self._steps[m] = (np.concatenate((f, b[:, None]), 1), g_share, f, f.T.copy(), qm)
        # Velocity measurement information (1 / variance) per leg, horizontal and vertical, by
        # ticks since touchdown (0: swing; the last entry holds on). Vertically the foot sinks
        # into the ground at touchdown and rises back before lift-off: unweighted over the
        # stance that averages out, down-weighted it would not.
        k = np.arange(round(8 * c.touchdown_tau / dt) + 2)
        extra = (c.touchdown_vel_std * np.exp(-k * dt / c.touchdown_tau)) ** 2
        info = np.stack((1.0 / (c.fk_vel_std**2 + extra), np.full(k.size, c.fk_vel_z_std**-2)), 1)
        info[0] = 0.0
        self._info, self._kmax = info, k[-1]
        self._foot_var = (c.foot_stance_std**2 * dt, c.foot_swing_std**2 * dt)  # per tick
        # rolling foot: centre velocity r (w x e_z) = w @ roll, w the calf's angular velocity
        r = robot.foot_radius if c.rolling else 0.0
        self._roll = np.array([[0.0, -r, 0.0], [r, 0.0, 0.0], [0.0, 0.0, 0.0]])
        # Mahony's error kp (a / g) x up as one product with the outer product a up^T
        self._cross_kp = levi_civita() * (c.mahony_kp / GRAVITY)
        self._ki_over_kp = c.mahony_ki / c.mahony_kp if c.mahony_kp > 0 else 0.0
        self._lost_ticks = round(c.lost_contact_s / dt)
        self._p0 = np.diag([1e-4, 0.1**2] + [c.fk_pos_std**2] * 4)
        self._g = np.array([0.0, 0.0, -GRAVITY])
        self._kern: Any = None  # the compiled batch-of-one step, loaded on the first reset to N = 1
        self._x = np.empty((0, 6, 3))  # no envs until reset
        # the last update's innovations and S^-1 [H P | y], for :attr:`innovation`
        self._nis: np.ndarray | None = None
        self._nis_terms: tuple[np.ndarray, np.ndarray] = (np.zeros((0, 4, 5)), np.zeros(0))
        self._nis_one: bool | None = None  # batch of one: whether the last step solved

    def _init_one(self) -> None:
        """Constants and buffers of the batch-of-one path (:meth:`_update_one`); loads the
        compiled step (numba's import and its cache: a fraction of a second, once a process;
        compiling it, the first time on a machine: seconds)."""
        from hiercontrol.estimators import ekf_kernel as kern

        c = self.config
        names = self.robot.joint_names
        self._chains = leg_chains(self._model, self._fids, lambda j: 6 + names.index(j))
        stance_var, swing_var = self._foot_var
        foot_var = {  # contact ticks in the window -> the foot's process noise
            m: [k * stance_var + (m - k) * swing_var for k in range(m + 1)] for m in self._steps
        }
        self._kern = kern
        self._cf, self._ci = kern.pack_constants(
            dt=self.dt,
            kp_g=float(self._cross_kp[5, 0]),
            ki_over_kp=self._ki_over_kp,
            roll_r=float(self._roll[1, 0]),
            fk_var=c.fk_pos_std**2,
            lost_var=c.lost_contact_vel_std**2,
            cov_limit=c.covariance_limit,
            threshold=c.contact_threshold,
            steps={m: s[2:] for m, s in self._steps.items()},
            foot_var_by_ticks=foot_var,
            info=self._info,
            kmax=int(self._kmax),
            lost_ticks=self._lost_ticks,
            complementary=self.orientation == "complementary",
            reference=self.contacts == "reference",
            chains=self._chains,
            lo=self._lo,
            hi=self._hi,
        )
        # _screen's ok (gyro, accel, q, qd, foot force) as tick's bits
        self._ok_bits = np.array([0, kern.OK_ACCEL, kern.OK_Q, kern.OK_QD, kern.OK_FORCE])
        self._wk = wk = np.zeros(kern.WK_SIZE)
        self._solved_one = wk[kern.SOLVED : kern.SOLVED + 80].reshape(2, 5, 8)
        self._ys_one = wk[kern.YS : kern.YS + 20]  # [x, z, y, 0] x (v, 4 feet)
        self._kin_one = wk[kern.KIN : kern.KIN + 36].reshape(4, 9)
        kern.warm_up(self._cf, self._ci)  # compiled (or loaded) now, not on the first tick

    # -- public state ------------------------------------------------------------------------

    @property
    def state_vector(self) -> np.ndarray:
        """(N, 18) world-frame [p, v, p_foot FR, FL, RR, RL] (foot centres)."""
        x = self._x
        feet = x[:, 2:] + x[:, :1]
        return np.concatenate((x[:, 0], x[:, 1], feet.reshape(-1, 12)), axis=1)

    @property
    def covariance(self) -> np.ndarray:
        """(N, 18, 18) covariance of :attr:`state_vector`, assembled from the axis blocks."""
        n = self._x.shape[0]
        idx = np.array([[a, 3 + a] + [6 + 3 * leg + a for leg in range(4)] for a in range(3)])
        rel = np.zeros((n, 18, 18))
        for a in range(3):
            rel[:, idx[a][:, None], idx[a][None, :]] = self._cov[:, _AXIS_GROUP[a]]
        t = np.eye(18)
        t[6:, :3] = np.tile(np.eye(3), (4, 1))
        return t @ rel @ t.T

    def calibrate(self, gyro: np.ndarray) -> None:
        """Gyro readings (N, T, 3) of the robot standing still (``config.gyro_calibration_s``
        of them before the start): their mean is the bias every later :meth:`reset` (and a
        covariance reset) starts from. Without it the yaw axis's bias is never estimated (the
        accelerometer sees roll and pitch only) and the heading drifts by it."""
        gyro = np.asarray(gyro, dtype=float)
        if gyro.ndim != 3 or gyro.shape[2] != 3 or gyro.shape[1] < 1:
            raise ValueError(f"calibrate: gyro must have shape (N, T, 3), got {gyro.shape}")
        if not np.isfinite(gyro).all():
            raise ValueError("calibrate: the gyro readings must be finite")
        self._bias0 = gyro.mean(axis=1)

    def _initial_bias(self, n: int) -> np.ndarray:
        if self._bias0 is None:
            return np.zeros((n, 3))
        if self._bias0.shape[0] != n:
            raise ValueError(f"calibrated for {self._bias0.shape[0]} envs, reset with {n}")
        return self._bias0.copy()

    @property
    def gyro_bias(self) -> np.ndarray:
        """(N, 3) gyro bias estimate, rad/s (0 with ``orientation="gyro"``)."""
        return self._bias.copy()

    @property
    def innovation(self) -> np.ndarray:
        """(N,) normalised innovation squared y^T S^-1 y of the last filter step's kinematic
        measurements (about their count, 15, when the noise model holds; 0 before the first)."""
        if self._nis is None and self._nis_one is not None:  # batch of one
            y = self._ys_one.reshape(2, 2, 5).transpose(1, 2, 0)
            sy = self._solved_one[..., 6:].copy()  # S^-1 y (2, 5, 2)
            self._nis = np.array([float((y * sy).sum()) if self._nis_one else 0.0])
        if self._nis is None:
            ypad, solved = self._nis_terms
            n = ypad.shape[0]
            ys = ypad.reshape(n, 2, 2, 5).transpose(0, 1, 3, 2)
            self._nis = (ys * solved[..., 6:]).sum((1, 2, 3))
        return self._nis

    @property
    def velocity_std(self) -> np.ndarray:
        """(N, 3) standard deviation of the world-frame base velocity estimate, m/s."""
        v = self._cov[:, :, 1, 1]
        return np.sqrt(v[:, _AXIS_GROUP])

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
        self._bias = self._initial_bias(n)
        self._rot = quat_to_matrix(self._quat)
        self._x = np.zeros((n, 6, 3))  # (p, v, r_1..r_4) x axes
        self._cov = np.zeros((n, 2, 6, 6))
        self.flags = np.zeros(n, np.int64)
        self.fault_counts = {f: np.zeros(n, np.int64) for f in FAULTS}
        self.last_reason = [""] * n
        self._since_contact = np.zeros(n, np.int64)
        self._ticks = np.zeros((n, 4), np.int64)
        self._contacts = np.ones((n, 4), bool)
        self._rvar = np.full((n, 2, 5), self.config.fk_pos_std**2)
        self._ypad = np.zeros((n, 4, 5))  # innovations x, y, z and a zero row (z's 2nd column)
        self._one = n == 1
        self._nis, self._nis_one = np.zeros(n), None
        self._calls = 0
        self._flagged = False
        # the window's sums, accumulated tick by tick: contact ticks per leg, IMU readings
        self._m, self._csum, self._rsum = 0, np.zeros((n, 4), np.int64), np.zeros((n, 6))
        self._acc_bad = np.zeros(n, bool)
        self._dev = np.empty((n, 34))
        if self._one:
            if self._kern is None:
                self._init_one()
            self._views_one()
        xy = meas.qpos[:, :2] if meas.qpos is not None else np.zeros((n, 2))
        self._reset_envs(np.ones(n, bool), raw, xy)
        self._set_output()

    def _views_one(self) -> None:
        """Batch of one: the state moved into the compiled step's flat arrays, the attributes
        made views of them (everything else changes them in place)."""
        k = self._kern
        self._fs, self._ist = fs, ist = np.zeros(k.FS_SIZE), np.zeros(k.IST_SIZE, np.int64)
        for name, at, shape in (
            ("_x", k.X, (1, 6, 3)),
            ("_cov", k.COV, (1, 2, 6, 6)),
            ("_quat", k.QUAT, (1, 4)),
            ("_rot", k.ROT, (1, 3, 3)),
            ("_bias", k.BIAS, (1, 3)),
        ):
            view = fs[at : at + math.prod(shape)].reshape(shape)
            view[:] = getattr(self, name)
            setattr(self, name, view)
        self._since_contact = ist[k.SINCE : k.SINCE + 1]
        ist[k.CON : k.CON + 4] = 1  # a broken force sensor on the first tick: all in stance

    def _reset_envs(self, envs: np.ndarray, raw: np.ndarray, xy: np.ndarray) -> None:
        """Restart ``envs`` at rest from the kinematics of ``raw``, the lowest foot on the
        ground at height 0, base x and y at ``xy`` (N, 2)."""
        fk, _ = self._kinematics(raw)
        rel = np.matmul(fk, self._rot.transpose(0, 2, 1))  # (N, 4, 3) world frame
        x = self._x
        x[envs, 0, :2] = xy[envs]
        x[envs, 0, 2] = self.robot.foot_radius - rel[envs, :, 2].min(1)
        x[envs, 1] = 0.0
        x[envs, 2:] = rel[envs]
        self._cov[envs] = self._p0

    @staticmethod
    def _raw(meas: Measurement) -> np.ndarray:
        return np.concatenate((meas.gyro, meas.accel, meas.q, meas.qd, meas.foot_force), axis=1)

    def _kinematics(self, raw: np.ndarray, omega: np.ndarray | None = None):
        """Foot centres fk(q) (N, 4, 3) and twists (N, 4, 6): foot-centre velocity
        J(q) qd + omega x fk(q) and the calf's angular velocity, in the trunk frame.

        One Jacobian pass per env; the positions are read off the same Jacobians.
        """
        m, d, qp, vp, fids = self._model, self._data, self._qpin, self._vpin, self._fids
        qqd = raw[:, self._qqd_idx]
        fks, twists = [], []
        for i in range(raw.shape[0]):
            qp[7:] = qqd[i, :12]
            vp[6:] = qqd[i, 12:]
            vp[3:6] = raw[i, :3] if omega is None else omega[i]
            pin.computeJointJacobians(m, d, qp)
            jac = np.array([pin.getFrameJacobian(m, d, f, _LWA) for f in fids])  # (4, 6, 18)
            fks.append(jac[:, _POS_ROW, _POS_COL])
            twists.append(jac @ vp)
        if len(fks) == 1:
            return fks[0][None], twists[0][None]
        return np.stack(fks), np.stack(twists)

    def update(self, meas: Measurement, ref: Reference | None = None) -> RobotState:
        """Screen the sensors and return the estimate; every ``update_every``-th call (the
        first after a reset included) first runs the filter on the buffered IMU samples."""
        if self._x.shape[0] != meas.num_envs:
            self.reset(meas)
        if self._one:
            return self._update_one(meas, ref)
        raw = self._raw(meas)
        ok = None
        if self._flagged:
            self.flags[:] = 0
            self._flagged = False
        # |raw - mid| / half <= 1 everywhere, in place; NaN makes max() NaN and fails too
        dev = np.subtract(raw, self._mid, out=self._dev)
        if not np.abs(np.multiply(dev, self._inv_half, out=dev), out=dev).max() <= 1.0:
            raw, ok = self._screen(raw)
        self._last_raw = raw

        # contacts: the reference's stance flags, or the force sensors
        if self.contacts == "reference" and ref is not None:
            contacts = ref.stance
        else:
            contacts = raw[:, 30:34] > self.config.contact_threshold
            if ok is not None and not ok[:, 4].all():  # broken sensor: reference, else last
                fallback = ref.stance if ref is not None else self._contacts
                contacts = np.where(ok[:, 4:5], contacts, fallback)
        self._contacts = contacts
        self._csum += contacts
        self._rsum += raw[:, :6]
        self._m += 1
        if ok is not None:
            self._acc_bad |= ~ok[:, 1]
        if self._calls % self._every == 0:
            self._filter(raw, ok, contacts)
        self._calls += 1
        pos, quat, vel, grav = self._out
        return RobotState.trusted(
            base_pos=pos,
            base_quat=quat,
            base_lin_vel=vel,
            base_ang_vel=raw[:, 0:3] - self._bias,
            gravity=grav,
            q=raw[:, 6:18],
            qd=raw[:, 18:30],
            contacts=contacts,
        )

    def _filter(self, raw, ok, contacts) -> None:
        """One filter step over the buffered ticks: orientation, IMU propagation, covariance,
        kinematic measurements; refreshes the base part of the output."""
        n, dt, m = raw.shape[0], self.dt, self._m
        step, g_share, f, ft, qm = self._steps[m]
        csum, rsum = self._csum, self._rsum  # contact ticks per leg (int), IMU readings
        self._m, self._csum, self._rsum = 0, np.zeros_like(csum), np.zeros_like(rsum)
        mean = rsum * (1.0 / m)
        gyro, accel = mean[:, :3] - self._bias, mean[:, 3:6]
        omega = raw[:, 0:3] - self._bias
        # ticks since touchdown per leg (at most one contact change per window)
        full = csum == m
        ticks = np.minimum(np.where(contacts, np.where(full, self._ticks + m, csum), 0), self._kmax)
        self._ticks = ticks
        stance_var, swing_var = self._foot_var
        foot_var = csum * stance_var + (m - csum) * swing_var

        # orientation: the gyro, with Mahony's accelerometer feedback on roll and pitch; the
        # specific force is not normalised: the error is linear in it, so the gait's
        # accelerations average out over a stride (normalising or gating on |a| biased it)
        if self.orientation == "complementary":
            err = (accel[:, :, None] * self._rot[:, 2, None, :]).reshape(n, 9) @ self._cross_kp
            if self._acc_bad.any():
                err[self._acc_bad] = 0.0
            self._bias -= (self._ki_over_kp * m * dt) * err
            gyro = gyro + err
        integrate_quat(self._quat, gyro, m * dt)
        rot = self._rot
        rot[:] = quat_to_matrix(self._quat)

        # process, per axis: the IMU's mean world-frame acceleration drives v over the window
        racc = accel[:, None] @ rot.transpose(0, 2, 1)  # (N, 1, 3)
        if self._acc_bad.any():  # no accelerometer: constant velocity
            racc[self._acc_bad, 0] = -self._g
        x = self._x = step @ np.concatenate((self._x, racc), 1) + g_share
        cov = f @ self._cov @ ft + qm  # (N, 2, 6, 6)
        diag = cov.reshape(n, 2, 36)[:, :, ::7]
        diag[:, :, 2:] += foot_var[:, None]
        if self._acc_bad.any():  # dead reckoning without the IMU: uncertain
            cov[self._acc_bad] += 1e4 * qm
            self._acc_bad[:] = False

        # leg kinematics; the stance feet's velocities summed with their information weights
        # (horizontal, vertical), rotated into the world frame in one product with the rest
        fk, twist = self._kinematics(raw, omega)
        w = self._info[ticks].transpose(0, 2, 1)  # (N, 2, 4)
        wsum = w.sum(2)
        body = np.concatenate((fk, twist[:, :, 3:], (w @ twist).reshape(n, 4, 3)), 1)
        world = body @ rot.transpose(0, 2, 1)  # fk 0:4, calf omega 4:8, sums 8:12
        vsum = world[:, 9::2] @ self._roll - world[:, 8:12:2]  # (N, 2, 3)
        vmeas = (vsum / np.maximum(wsum, 1e-12)[:, :, None]).reshape(n, 6)[:, _VSEL]
        # rolling stance feet move their centres over the window
        x[:, 2:] += world[:, 4:8] @ (self._roll * (m * dt))

        # measurements per axis: v and the four relative foot positions (H selects x[1:])
        ypad = self._ypad
        ypad[:, :3, 0] = vmeas
        ypad[:, :3, 1:] = world[:, :4].transpose(0, 2, 1)
        ypad[:, :3] -= x[:, 1:].transpose(0, 2, 1)
        rvar = self._rvar
        rvar[:, :, 0] = 1.0 / np.maximum(wsum, 1.0 / _SKIP)
        if ok is not None or not wsum[:, 1].all():
            rvar, ypad = self._degraded(ok, wsum, rvar.copy(), ypad, x, m)
        elif self._since_contact.any():
            self._since_contact[:] = 0
        solved, failed = kalman_solve(cov, rvar, ypad)  # S^-1 [H P | y], (N, 2, 5, 8)
        self._nis, self._nis_terms, self._nis_one = None, (ypad, solved), None  # summed when read
        pht = cov[:, :, :, 1:]  # P H^T
        dx = pht @ solved[..., 6:]  # (N, 2, 6, 2): x and y in the horizontal block, z
        x[:, :, :2] += dx[:, 0]
        x[:, :, 2] += dx[:, 1, :, 0]
        cov -= pht @ solved[..., :6]
        cov += cov.transpose(0, 1, 3, 2)  # rounding drifts it from symmetric
        cov *= 0.5
        self._cov = cov
        lim = self.config.covariance_limit  # one cheap test; NaN fails every comparison
        if failed.any() or not (math.isfinite(x.sum()) and 0 < diag.min() and diag.max() < lim):
            self._recover(raw, failed)
        self._set_output()

    def _update_one(self, meas: Measurement, ref: Reference | None) -> RobotState:
        """:meth:`update` at batch 1, the deployment case: the range check, the contacts and
        the window's sums in one compiled call, the filter step in another, since a numpy call
        costs microseconds at any size and the 1 kHz tick has room for few (see
        docs/estimation.md)."""
        raw = np.concatenate((meas.gyro, meas.accel, meas.q, meas.qd, meas.foot_force), axis=1)
        if self._flagged:
            self.flags[:] = 0
            self._flagged = False
        k, fs, ist, cf, ci = self._kern, self._fs, self._ist, self._cf, self._ci
        stance = None if ref is None else ref.stance
        contacts = np.empty((1, 4), bool)  # fresh: the output holds it
        if k.tick(raw[0], stance, fs, ist, cf, ci, contacts, 0):  # a reading out of range
            raw, ok = self._screen(raw)
            bits = ok[0] @ self._ok_bits
            k.tick(raw[0], stance, fs, ist, cf, ci, contacts, k.OK_SCREENED | int(bits))
        self._last_raw = raw
        self._contacts = contacts
        if self._calls % self._every == 0:
            self._filter_one(raw)
        self._calls += 1
        pos, quat, vel, grav = self._out
        return RobotState.trusted(
            base_pos=pos,
            base_quat=quat,
            base_lin_vel=vel,
            base_ang_vel=raw[:, 0:3] - self._bias,
            gravity=grav,
            q=raw[:, 6:18],
            qd=raw[:, 18:30],
            contacts=contacts,
        )

    def _filter_one(self, raw) -> None:
        """:meth:`_filter` at batch 1, to rounding: one call of the compiled step
        (:func:`~hiercontrol.estimators.ekf_kernel.filter_step`) on the window
        :func:`~hiercontrol.estimators.ekf_kernel.tick` summed."""
        k = self._kern
        if self._chains is None:  # Pinocchio's kinematics, omega before the bias update
            fk, twist = self._kinematics(raw, raw[:, :3] - self._bias)
            self._kin_one[:, :3], self._kin_one[:, 3:] = fk[0], twist[0]
        out = np.empty((1, 13))  # fresh: the output holds views of it until the next step
        status = k.filter_step(raw[0], self._fs, self._ist, self._cf, self._ci, self._wk, out)
        self._nis, self._nis_one = None, not status & k.FAILED  # summed when read
        if status & k.LOST:
            self._flag(np.ones((1, 1), bool), [5])
        if status & k.RECOVER:
            self._recover(raw, np.array([bool(status & k.FAILED)]))
            self._set_output()
            return
        self._out = (out[:, :3], out[:, 9:], out[:, 3:6], out[:, 6:9])

    def _set_output(self) -> None:
        """The base part of the estimate, held until the next filter step (fresh arrays)."""
        x, rot = self._x, self._rot
        self._out = (x[:, 0].copy(), self._quat.copy(), (x[:, 1:2] @ rot)[:, 0], -rot[:, 2])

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

    def _degraded(self, ok, wsum, rvar, ypad, x, m) -> tuple[np.ndarray, np.ndarray]:
        """Measurement noise and innovations without contact or with broken joint sensors.

        No stance foot: no velocity measurement (its variance is already _SKIP); contact lost
        for long: a weak v = 0 keeps the dead reckoning from running away."""
        none = wsum[:, 1] == 0
        self._since_contact = np.where(none, self._since_contact + m, 0)
        lost = none & (self._since_contact > self._lost_ticks)
        if lost.any():
            rvar[lost, :, 0] = self.config.lost_contact_vel_std**2
            ypad[lost, :3, 0] = -x[lost, 1]
            self._flag(lost[:, None], [5])
        if ok is not None:
            for bad, cols in ((~ok[:, 2] | ~ok[:, 3], slice(0, 1)), (~ok[:, 2], slice(1, 5))):
                rvar[bad, :, cols] = _SKIP  # the kinematics need q (and qd for the velocity)
                ypad[bad, :, cols] = 0.0
        return rvar, ypad

    def _recover(self, raw: np.ndarray, failed: np.ndarray) -> None:
        """Reset envs whose covariance blew up or whose state went non-finite."""
        d = self._cov.reshape(self._cov.shape[0], 2, 36)[:, :, ::7]
        fine = ((d > 0) & (d < self.config.covariance_limit)).all((1, 2))
        fine &= np.isfinite(self._x).all((1, 2)) & ~failed
        bad_quat = ~np.isfinite(self._quat).all(1)
        bad = ~fine | bad_quat
        self._quat[bad_quat] = (1.0, 0.0, 0.0, 0.0)
        self._rot[bad_quat] = np.eye(3)
        self._bias[bad] = self._initial_bias(len(bad))[bad]
        xy = self._x[:, 0, :2]
        self._reset_envs(bad, raw, np.where(np.isfinite(xy), xy, 0.0))
        self._flag(bad[:, None], [6])

    def _flag(self, bad: np.ndarray, faults) -> None:
        """Record faults: ``bad`` (N, len(faults)) bool."""
        for j, f in enumerate(faults):
            hit = bad[:, j]
            if hit.any():
                self._flagged = True
                self.flags[hit] |= 1 << f
                self.fault_counts[FAULTS[f]][hit] += 1
                for i in np.flatnonzero(hit):
                    self.last_reason[i] = FAULTS[f]
