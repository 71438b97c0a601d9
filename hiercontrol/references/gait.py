"""One period of the trot reference (eq. 1) for a set of command velocities.

Per leg-local phase (the leg is in stance while ``phi < mu``, spec choice) and swing phase u
(0 at lift-off, 1 at touch-down):

* stance: IK of a foot moving backwards in the torso frame at the command velocity, stride
  ``L = v mu T`` centred on the nominal foot (hip + (x_foot0, +-y_foot0)), foot-sphere centre
  ``h_torso_ref - foot_radius`` below the hip;
* lift-off ``u < lift_share`` and touch-down ``u >= 1 - land_share``: IK of a Cartesian swing
  curve (cubic Hermite in x, y matching the stance position and velocity at both ends; height
  ``h_raise * 16 u^2 (1-u)^2``, so the vertical velocity is zero at both ends);
* the middle: joint-space cubic Hermite through three knots, the ends of the two IK segments
  and an apex knot at u = 0.5 (values and slopes from the IK of the curve, so q is C1). The apex
  knot's height is corrected until the highest sampled foot point of the joint segment sits
  exactly ``h_raise`` above the stance height (joint interpolation bulges above its knots).

q̇_ref is the periodic central difference of the table in phase, times 1/T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hiercontrol.references.config import TrotConfig
from hiercontrol.references.ik import LegKinematics
from hiercontrol.robots.model import Robot


@dataclass
class GaitTable:
    """One period of the reference for V velocities (leg-local phase, i.e. offsets not applied)."""

    v_xy: np.ndarray  # (V, 2)
    phase: np.ndarray  # (P,) leg-local phase samples i/P
    q: np.ndarray  # (V, P, 12)
    qd: np.ndarray  # (V, P, 12)
    target: np.ndarray  # (V, P, 4, 3) design foot positions (meaningful where ``cartesian``)
    cartesian: np.ndarray  # (P,) bool, sample is IK of a Cartesian target
    stance: np.ndarray  # (P,) bool
    foot0: np.ndarray  # (4, 3) nominal (mid-stance) foot positions in the trunk frame


def nominal_feet(kin: LegKinematics, cfg: TrotConfig, foot_radius: float) -> np.ndarray:
    """Mid-stance foot centres (4, 3) in the trunk frame."""
    side = np.sign(kin.lateral)  # + for left legs
    foot0 = kin.hip.copy()
    foot0[:, 0] += cfg.x_foot0
    foot0[:, 1] += side * cfg.y_foot0
    foot0[:, 2] -= cfg.h_torso_ref - foot_radius
    return foot0


def _hermite(tau: np.ndarray, p0, m0, p1, m1) -> np.ndarray:
    t2, t3 = tau * tau, tau * tau * tau
    return (
        (2 * t3 - 3 * t2 + 1) * p0
        + (t3 - 2 * t2 + tau) * m0
        + (3 * t2 - 2 * t3) * p1
        + (t3 - t2) * m1
    )


def _swing_curve(u: np.ndarray, foot0: np.ndarray, v: np.ndarray, cfg: TrotConfig, h: float):
    """Cartesian swing curve and its u-derivative, (V, S, 4, 3) each, for u (S,), v (V, 2)."""
    mu, T = cfg.stance_ratio, cfg.period
    vv = v[:, None, None, :]  # (V, 1, 1, 2)
    half = 0.5 * vv * mu * T
    m = -vv * (1 - mu) * T  # the stance velocity in units of the swing phase
    start, end = foot0[:, :2] - half, foot0[:, :2] + half
    s = u[None, :, None, None]
    h00, h01, h1 = 2 * s**3 - 3 * s**2 + 1, 3 * s**2 - 2 * s**3, 2 * s**3 - 3 * s**2 + s
    d00, d01, d1 = 6 * s**2 - 6 * s, 6 * s - 6 * s**2, 6 * s**2 - 6 * s + 1
    p = np.empty((v.shape[0], u.size, 4, 3))
    dp = np.empty_like(p)
    p[..., :2] = h00 * start + h01 * end + h1 * m  # equal end slopes: h10 + h11 = h1
    dp[..., :2] = d00 * start + d01 * end + d1 * m
    uu = u[None, :, None]
    p[..., 2] = foot0[:, 2] + h * 16 * uu**2 * (1 - uu) ** 2
    dp[..., 2] = h * 32 * uu * (1 - uu) * (1 - 2 * uu)
    return p, dp


def build_gait_table(
    kin: LegKinematics, cfg: TrotConfig, v_xy: np.ndarray, foot_radius: float
) -> GaitTable:
    """Compute one period of the reference for each velocity in ``v_xy`` (V, 2)."""
    v = np.asarray(v_xy, dtype=float).reshape(-1, 2)
    P, mu, T = cfg.phase_samples, cfg.stance_ratio, cfg.period
    a, b = cfg.lift_share, cfg.land_share
    phase = np.arange(P) / P
    stance = phase < mu
    u = (phase - mu) / (1 - mu)
    joint = ~stance & (u >= a) & (u < 1 - b)
    foot0 = nominal_feet(kin, cfg, foot_radius)

    target = np.empty((v.shape[0], P, 4, 3))
    stride = v[:, None, None, :] * mu * T
    target[:, stance, :, :2] = (
        foot0[:, :2] + (0.5 - phase[stance] / mu)[None, :, None, None] * stride
    )
    target[:, stance, :, 2] = foot0[:, 2]
    target[:, ~stance] = _swing_curve(u[~stance], foot0, v, cfg, cfg.h_raise)[0]
    q: np.ndarray = np.empty((v.shape[0], P, 4, 3))
    q[:, ~joint] = _ik(kin, target[:, ~joint], v).reshape(v.shape[0], -1, 4, 3)

    # Joint-space middle: knots at u = a (end of lift-off), 0.5 (apex) and 1 - b (touch-down).
    pa, dpa = _swing_curve(np.array([a, 1 - b]), foot0, v, cfg, cfg.h_raise)
    qa, ma = _ik(kin, pa, v), kin.velocity_ik(pa, dpa)  # (V, 2, 12)
    pm, dpm = _swing_curve(np.array([0.5]), foot0, v, cfg, cfg.h_raise)
    uj = u[joint]
    first = uj < 0.5
    h_knot = np.full((v.shape[0], 4), cfg.h_raise)
    for _ in range(20 if uj.size else 0):
        pm[:, 0, :, 2] = foot0[:, 2] + h_knot
        qm, mm = _ik(kin, pm, v)[:, 0], kin.velocity_ik(pm, dpm)[:, 0]
        qj = np.empty((v.shape[0], uj.size, 12))
        d0, d1 = 0.5 - a, 0.5 - b
        tau = ((uj[first] - a) / d0)[None, :, None]
        qj[:, first] = _hermite(tau, qa[:, :1], d0 * ma[:, :1], qm[:, None], d0 * mm[:, None])
        tau = ((uj[~first] - 0.5) / d1)[None, :, None]
        qj[:, ~first] = _hermite(tau, qm[:, None], d1 * mm[:, None], qa[:, 1:], d1 * ma[:, 1:])
        excess = (kin.fk(qj)[..., 2] - foot0[:, 2]).max(axis=1) - cfg.h_raise
        if np.abs(excess).max() < 1e-7:
            break
        h_knot -= excess
    if uj.size:
        q[:, joint] = qj.reshape(v.shape[0], -1, 4, 3)
    q = q.reshape(v.shape[0], P, 12)
    qd = (np.roll(q, -1, axis=1) - np.roll(q, 1, axis=1)) * (P / 2.0) / T
    return GaitTable(v, phase, q, qd, target, ~joint, stance, foot0)


def _ik(kin: LegKinematics, p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """IK with the failing command velocity named in the error."""
    try:
        return kin.ik(p)
    except ValueError as err:
        for i in range(p.shape[0]):
            try:
                kin.ik(p[i])
            except ValueError as e:
                vx, vy = v[i]
                raise ValueError(
                    f"trot reference at command ({vx:.3f}, {vy:.3f}) m/s: {e}"
                ) from err
        raise


def check_joint_limits(robot: Robot, table: GaitTable, tol: float = 1e-9) -> None:
    """Raise ``ValueError`` naming joint, command and phase where the table leaves the limits."""
    bad = (table.q < robot.q_lower - tol) | (table.q > robot.q_upper + tol)
    if np.any(bad):
        iv, ip, j = np.argwhere(bad)[0]
        vx, vy = table.v_xy[iv]
        raise ValueError(
            f"trot reference leaves the joint limits of {robot.joint_names[j]} at command "
            f"({vx:.3f}, {vy:.3f}) m/s, phase {table.phase[ip]:.3f}: q = {table.q[iv, ip, j]:.3f} "
            f"not in [{robot.q_lower[j]:.3f}, {robot.q_upper[j]:.3f}]"
        )
