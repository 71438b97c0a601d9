"""Properties of the trot reference at one command (the paper's JTG design limits) and Fig. 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hiercontrol.references.config import TrotConfig
from hiercontrol.references.gait import GaitTable, build_gait_table
from hiercontrol.references.ik import LegKinematics
from hiercontrol.robots.model import Robot
from hiercontrol.types import JOINT_KINDS, LEG_NAMES

#: the paper's JTG design limits (section 2.1)
JOINT_VELOCITY_LIMIT = 40.0  # rad/s
FOOT_RAISE_LIMIT = 0.12  # m


def _table(robot: Robot, config: TrotConfig, cmd_vel: float) -> tuple[LegKinematics, GaitTable]:
    kin = LegKinematics(robot)
    return kin, build_gait_table(kin, config, np.array([[cmd_vel, 0.0]]), robot.foot_radius)


def reference_report(robot: Robot, config: TrotConfig, cmd_vel: float) -> dict:
    """Numbers of the reference at forward command ``cmd_vel`` m/s (inside the table's range).

    ``ik_max_error`` is the FK(IK) error over the Cartesian parts (stance, lift-off,
    touch-down); ``stance_velocity_error`` the largest deviation of the stance foot's velocity
    (torso frame) from ``-cmd_vel`` over the inner 80 % of the stance.
    """
    config.check_command(cmd_vel)
    kin, tab = _table(robot, config, cmd_vel)
    q, qd = tab.q[0], tab.qd[0]
    feet = kin.fk(q)  # (P, 4, 3)
    ik_err = np.linalg.norm(feet - tab.target[0], axis=-1)[tab.cartesian]
    raise_ = feet[..., 2] - tab.foot0[:, 2]
    inner = tab.stance & (np.abs(tab.phase / config.stance_ratio - 0.5) < 0.4)
    v_foot = kin.foot_velocity(q[inner], qd[inner])
    v_err = np.abs(v_foot - np.array([-cmd_vel, 0.0, 0.0])).max() if inner.any() else 0.0
    by_kind = np.abs(qd).reshape(-1, 4, 3).max(axis=(0, 1))
    in_limits = bool(np.all((q >= robot.q_lower - 1e-9) & (q <= robot.q_upper + 1e-9)))
    max_qd, max_raise = float(np.abs(qd).max()), float(raise_.max())
    return {
        "robot": robot.name,
        "cmd_vel": float(cmd_vel),
        "period": config.period,
        "stance_ratio": config.stance_ratio,
        "h_raise": config.h_raise,
        "phase_samples": config.phase_samples,
        "max_joint_velocity": max_qd,
        "max_joint_velocity_by_kind": dict(zip(JOINT_KINDS, map(float, by_kind), strict=True)),
        "max_foot_raise": max_raise,
        "ik_max_error": float(ik_err.max()),
        "stance_velocity_error": float(v_err),
        "within_joint_limits": in_limits,
        "joint_velocity_limit": JOINT_VELOCITY_LIMIT,
        "foot_raise_limit": FOOT_RAISE_LIMIT,
        "meets_design_limits": bool(
            max_qd < JOINT_VELOCITY_LIMIT and max_raise <= FOOT_RAISE_LIMIT + 1e-6 and in_limits
        ),
    }


def plot_foot_trajectory(
    robot: Robot, config: TrotConfig, cmd_vel: float, path: str | Path, leg: str = "FR"
) -> Path:
    """Draw Fig. 2 for ``leg`` to a PNG: the foot in the hip frame, and relative to the ground.

    Left: foot-centre x-z relative to the hip joint (torso frame axes). Right: the same over
    two strides while the torso moves at ``cmd_vel``; the ground is z = 0. Stance, the IK parts
    of the swing and its joint-space part are coloured apart.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    k = LEG_NAMES.index(leg)
    config.check_command(cmd_vel)
    kin, tab = _table(robot, config, cmd_vel)
    P, T = config.phase_samples, config.period
    rel = kin.fk(tab.q[0])[:, k] - kin.hip[k]  # (P, 3), leg-local phase
    # Two periods of time, in the leg's own phase (offset applied), closed at the end.
    t = np.arange(2 * P + 1) * T / P
    idx = np.round((t / T + config.phase_offsets[k]) * P).astype(int) % P
    parts = {
        "stance": tab.stance,
        "swing (IK)": tab.cartesian & ~tab.stance,
        "swing (joint space)": ~tab.cartesian,
    }
    colors = {"stance": "tab:red", "swing (IK)": "tab:blue", "swing (joint space)": "tab:green"}

    fig = Figure(figsize=(11, 4.2), constrained_layout=True)
    FigureCanvasAgg(fig)
    ax_hip, ax_gnd = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 2.2]})
    x_gnd = cmd_vel * t + rel[idx, 0]
    z_gnd = config.h_torso_ref + rel[idx, 2]
    ax_hip.plot(rel[:, 0], rel[:, 2], color="0.8", lw=1)
    ax_gnd.plot(x_gnd, z_gnd, color="0.8", lw=1)
    for name, mask in parts.items():
        ax_hip.plot(rel[mask, 0], rel[mask, 2], ".", ms=3, color=colors[name], label=name)
        sel = mask[idx]
        big = name == "stance"  # a stance foot stands still on the ground: one point per step
        ax_gnd.plot(
            x_gnd[sel], z_gnd[sel], "o" if big else ".", ms=6 if big else 3, color=colors[name]
        )
    ax_gnd.plot(cmd_vel * t, np.full(t.shape, config.h_torso_ref), "k--", lw=1, label="hip")
    ax_gnd.legend(loc="center right", fontsize=8)
    ax_hip.plot(0.0, 0.0, "k+", ms=10)
    ax_hip.set(xlabel="x in hip frame (m)", ylabel="z in hip frame (m)", aspect="equal")
    ax_hip.set_title(f"{robot.name} {leg} foot, hip frame, {cmd_vel:g} m/s")
    ax_hip.legend(loc="center", fontsize=8)
    ax_gnd.axhline(0.0, color="0.4", lw=1)
    ax_gnd.set(xlabel="x relative to ground (m)", ylabel="z above ground (m)", aspect="equal")
    ax_gnd.set_title(
        f"relative to the ground, two strides (T = {T:g} s, mu = {config.stance_ratio:g})"
    )
    path = Path(path)
    fig.savefig(path, dpi=120)
    return path
