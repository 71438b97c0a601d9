"""The observation of Table 1 (67 values), built once for training, evaluation and deployment."""

from __future__ import annotations

import numpy as np

from hiercontrol.robots.conventions import quat_to_rpy
from hiercontrol.types import Command, Reference, RobotState

#: (name, size) in the order the policy sees them (Table 1).
OBS_LAYOUT: tuple[tuple[str, int], ...] = (
    ("base_lin_vel", 3),
    ("base_ang_vel", 3),
    ("gravity", 3),
    ("cmd_v_xy", 2),
    ("cmd_yaw_rate", 1),
    ("sin_cos_dyaw", 2),
    ("period", 1),
    ("stance_ratio", 1),
    ("h_torso_ref", 1),
    ("q_ref", 12),
    ("qd_ref", 12),
    ("q_err", 12),
    ("qd_err", 12),
    ("stance_pairs", 2),
)
OBS_DIM = sum(size for _, size in OBS_LAYOUT)


def obs_slices() -> dict[str, slice]:
    """Where each Table 1 field sits in the observation vector."""
    out, i = {}, 0
    for name, size in OBS_LAYOUT:
        out[name] = slice(i, i + size)
        i += size
    return out


def build_observation(
    state: RobotState,
    ref: Reference,
    command: Command,
    period: float,
    stance_ratio: float,
    h_torso_ref: float,
) -> np.ndarray:
    """Table 1 observation (N, 67).

    Velocities are in the body frame. Δyaw = yaw_cmd - yaw enters as (sin, cos).
    stance_1 is the FR+RL pair's reference stance flag, stance_2 the FL+RR pair's (SPEC choice).
    """
    n = state.num_envs
    dyaw = command.yaw - quat_to_rpy(state.base_quat)[:, 2]
    ones = np.ones((n, 1))
    return np.concatenate(
        [
            state.base_lin_vel,
            state.base_ang_vel,
            state.gravity,
            command.v_xy,
            command.yaw_rate[:, None],
            np.sin(dyaw)[:, None],
            np.cos(dyaw)[:, None],
            period * ones,
            stance_ratio * ones,
            h_torso_ref * ones,
            ref.q,
            ref.qd,
            ref.q - state.q,
            ref.qd - state.qd,
            ref.stance[:, [0, 1]].astype(float),
        ],
        axis=1,
    )
