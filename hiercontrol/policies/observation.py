"""The observation of Table 1 (67 values), built once for training, evaluation and deployment."""

from __future__ import annotations

import numpy as np

from hiercontrol.types import Command, Reference, RobotState
from hiercontrol.xp import Array, device, namespace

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


#: sign of each non-joint field under the sagittal mirror (y -> -y): polar vectors flip y,
#: axial ones (angular velocity) flip x and z; yaw quantities flip
_MIRROR_SIGNS = {
    "base_lin_vel": (1, -1, 1),
    "base_ang_vel": (-1, 1, -1),
    "gravity": (1, -1, 1),
    "cmd_v_xy": (1, -1),
    "cmd_yaw_rate": (-1,),
    "sin_cos_dyaw": (-1, 1),
    "period": (1,),
    "stance_ratio": (1,),
    "h_torso_ref": (1,),
}


_JOINT_FIELDS = ("q_ref", "qd_ref", "q_err", "qd_err")


def observation_mirror(
    joint_perm: np.ndarray, joint_sign: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(perm, sign) with ``sign * obs[:, perm]`` the observation of the robot's mirror image.

    Joint fields follow the robot's joint mirror (``Robot.joint_mirror``); the stance flags
    swap (FR+RL <-> FL+RR: the mirror image trots half a period later).
    """
    perm, sign = np.arange(OBS_DIM), np.ones(OBS_DIM)
    for name, sl in _SLICES.items():
        if name in _MIRROR_SIGNS:
            sign[sl] = _MIRROR_SIGNS[name]
        elif name == "stance_pairs":
            perm[sl] = perm[sl][::-1]
        elif name in _JOINT_FIELDS:
            perm[sl], sign[sl] = sl.start + joint_perm, joint_sign
        else:
            raise ValueError(f"observation field {name!r} has no mirror rule")
    return perm, sign


def build_observation(
    state: RobotState,
    ref: Reference,
    command: Command,
    period: float,
    stance_ratio: float,
    h_torso_ref: float,
) -> Array:
    """Table 1 observation (N, 67), numpy or torch like ``state`` (the Warp device path).

    Velocities are in the body frame. Δyaw = yaw_cmd - yaw enters as (sin, cos).
    stance_1 is the FR+RL pair's reference stance flag, stance_2 the FL+RR pair's (SPEC choice).
    """
    n = state.num_envs
    xp = namespace(state.base_quat)
    quat = state.base_quat
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    dyaw = command.yaw - xp.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    out = xp.empty((n, OBS_DIM), dtype=quat.dtype, device=device(quat))
    sl = _SLICES
    out[:, sl["base_lin_vel"]] = state.base_lin_vel
    out[:, sl["base_ang_vel"]] = state.base_ang_vel
    out[:, sl["gravity"]] = state.gravity
    out[:, sl["cmd_v_xy"]] = command.v_xy
    out[:, sl["cmd_yaw_rate"]] = command.yaw_rate[:, None]
    out[:, sl["sin_cos_dyaw"]] = xp.stack([xp.sin(dyaw), xp.cos(dyaw)], axis=1)
    out[:, sl["period"]] = period
    out[:, sl["stance_ratio"]] = stance_ratio
    out[:, sl["h_torso_ref"]] = h_torso_ref
    out[:, sl["q_ref"]] = ref.q
    out[:, sl["qd_ref"]] = ref.qd
    out[:, sl["q_err"]] = ref.q - state.q
    out[:, sl["qd_err"]] = ref.qd - state.qd
    out[:, sl["stance_pairs"]] = xp.astype(ref.stance[:, :2], out.dtype)  # FR (+RL), FL (+RR)
    return out


_SLICES = obs_slices()

#: what :func:`build_observation` reads, in the order :func:`pack_inputs` lays it out in a row:
#: (container, field, size); the stance flags as 0/1, the gait as (period, stance_ratio,
#: h_torso_ref). A policy beside the loop (:class:`~hiercontrol.policies.process.ProcessPolicy`)
#: is handed this row and builds the observation there, with the same function.
INPUT_LAYOUT: tuple[tuple[str, str, int], ...] = (
    ("state", "base_quat", 4),
    ("state", "base_lin_vel", 3),
    ("state", "base_ang_vel", 3),
    ("state", "gravity", 3),
    ("state", "q", 12),
    ("state", "qd", 12),
    ("ref", "q", 12),
    ("ref", "qd", 12),
    ("ref", "stance", 4),
    ("command", "v_xy", 2),
    ("command", "yaw_rate", 1),
    ("command", "yaw", 1),
    ("gait", "gait", 3),
)
INPUT_DIM = sum(size for _, _, size in INPUT_LAYOUT)


def pack_inputs(
    state: RobotState, ref: Reference, command: Command, gait: np.ndarray, out: np.ndarray
) -> np.ndarray:
    """:func:`build_observation`'s inputs as rows of ``out`` (N, :data:`INPUT_DIM`) float64:
    one copy (numpy); ``gait`` (N, 3) is (period, stance_ratio, h_torso_ref) per env."""
    return np.concatenate(
        (state.base_quat, state.base_lin_vel, state.base_ang_vel, state.gravity, state.q,
         state.qd, ref.q, ref.qd, ref.stance, command.v_xy, command.yaw_rate[:, None],
         command.yaw[:, None], gait),
        axis=1,
        out=out,
    )  # fmt: skip


def unpack_inputs(inputs: np.ndarray) -> tuple[RobotState, Reference, Command, tuple]:
    """(state, ref, command, (period, stance_ratio, h_torso_ref)) of rows packed by
    :func:`pack_inputs`: each field a contiguous copy, as the loop's own arrays are, so that
    :func:`build_observation` computes the same numbers on them. The fields it does not read
    (base position, contacts, phase) are zeros."""
    parts: dict[str, dict[str, np.ndarray]] = {"state": {}, "ref": {}, "command": {}, "gait": {}}
    i, n = 0, inputs.shape[0]
    for owner, name, size in INPUT_LAYOUT:
        parts[owner][name] = inputs[:, i : i + size].copy()
        i += size
    st, rf, cm = parts["state"], parts["ref"], parts["command"]
    state = RobotState.trusted(base_pos=np.zeros((n, 3)), contacts=np.zeros((n, 4), bool), **st)
    stance = rf.pop("stance") != 0.0
    ref = Reference.trusted(stance=stance, phase=np.zeros((n, 4)), **rf)
    command = Command.trusted(v_xy=cm["v_xy"], yaw_rate=cm["yaw_rate"][:, 0].copy(),
                              yaw=cm["yaw"][:, 0].copy())  # fmt: skip
    gait = tuple(float(v) for v in parts["gait"]["gait"][0])
    return state, ref, command, gait


def observation_from_inputs(inputs: np.ndarray) -> np.ndarray:
    """:func:`build_observation` of rows packed by :func:`pack_inputs` (the same numbers)."""
    state, ref, command, gait = unpack_inputs(inputs)
    return build_observation(state, ref, command, *gait)
