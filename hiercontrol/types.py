"""Typed, batched containers that flow between the four layers.

Every array carries a leading env dimension ``N`` (one robot is a batch of one). Joint arrays use
the library's canonical order FR, FL, RR, RL x hip, thigh, calf; leg arrays use FR, FL, RR, RL.
Quaternions are (w, x, y, z); velocities are expressed in the body (torso) frame.
Shapes are checked on construction and a mismatch names the field.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from hiercontrol.xp import Array, is_torch_array

NUM_JOINTS = 12
NUM_LEGS = 4
LEG_NAMES = ("FR", "FL", "RR", "RL")
JOINT_KINDS = ("hip", "thigh", "calf")
#: each leg's mirror image in the sagittal (x-z) plane
MIRROR_LEG = {"FR": "FL", "FL": "FR", "RR": "RL", "RL": "RR"}


def check_shape(owner: str, name: str, value: Array, shape: tuple[int | None, ...]) -> None:
    """Raise ``ValueError`` naming ``owner.name`` when ``value`` does not have ``shape``.

    ``None`` in ``shape`` matches any size (used for the env dimension). Torch tensors (the
    Warp device path) are checked like numpy arrays.
    """
    if not (isinstance(value, np.ndarray) or is_torch_array(value)):
        raise TypeError(f"{owner}.{name} must be a numpy array, got {type(value).__name__}")
    if value.ndim != len(shape) or any(
        s is not None and s != v for s, v in zip(shape, value.shape, strict=False)
    ):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{owner}.{name} must have shape {want}, got {value.shape}")


class _Batched:
    """Shape checking and env-dimension helpers shared by the containers."""

    _shapes: dict[str, tuple[int | None, ...]] = {}
    #: fields that must hold booleans (a 0/1 int array would invert wrongly under ``~``)
    _bool_fields: tuple[str, ...] = ()
    _trailing: tuple[tuple[str, tuple[int | None, ...]], ...] = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        # (name, trailing shape) pairs, precomputed: the check runs at 1 kHz.
        cls._trailing = tuple((k, tuple(v[1:])) for k, v in cls._shapes.items())

    def __post_init__(self) -> None:
        n = None
        for name, trailing in self._trailing:
            value = getattr(self, name)
            if value is None:
                continue
            shape: Any = getattr(value, "shape", None)
            if shape is None or shape[1:] != trailing or len(shape) != len(trailing) + 1:
                check_shape(type(self).__name__, name, value, self._shapes[name])
            if (
                name in self._bool_fields
                and value.dtype != np.bool_
                and str(value.dtype) != ("torch.bool")
            ):
                raise TypeError(
                    f"{type(self).__name__}.{name} must be a bool array, got {value.dtype}"
                )
            if n is None:
                n = shape[0]
            elif shape[0] != n:
                raise ValueError(
                    f"{type(self).__name__}.{name} has {shape[0]} envs, expected {n} like the "
                    "other fields"
                )

    @classmethod
    def trusted(cls, **fields_):
        """Build without the shape check, for producers whose shapes hold by construction
        (estimators and references on the 1 kHz path, where the check costs more than the work).
        Omitted optional fields read as their defaults."""
        obj = object.__new__(cls)
        obj.__dict__.update(fields_)
        return obj

    @property
    def num_envs(self) -> int:
        return getattr(self, self._trailing[0][0]).shape[0]

    def index(self, env_ids: np.ndarray | slice):
        """The same container restricted to ``env_ids`` (arrays are views where numpy allows)."""
        kwargs = {}
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            kwargs[f.name] = None if value is None else value[env_ids]
        return type(self)(**kwargs)


@dataclass
class RobotState(_Batched):
    """Estimated (or true) state of N robots."""

    base_pos: np.ndarray  # (N, 3) world frame, m
    base_quat: np.ndarray  # (N, 4) world-from-body, (w, x, y, z)
    base_lin_vel: np.ndarray  # (N, 3) body frame, m/s
    base_ang_vel: np.ndarray  # (N, 3) body frame, rad/s
    gravity: np.ndarray  # (N, 3) unit gravity direction in the body frame
    q: np.ndarray  # (N, 12) joint positions, rad
    qd: np.ndarray  # (N, 12) joint velocities, rad/s
    contacts: np.ndarray  # (N, 4) bool, foot in contact

    _shapes = {
        "base_pos": (None, 3),
        "base_quat": (None, 4),
        "base_lin_vel": (None, 3),
        "base_ang_vel": (None, 3),
        "gravity": (None, 3),
        "q": (None, NUM_JOINTS),
        "qd": (None, NUM_JOINTS),
        "contacts": (None, NUM_LEGS),
    }
    _bool_fields = ("contacts",)


@dataclass
class Reference(_Batched):
    """Reference joint trajectory sample for N robots at one instant."""

    q: np.ndarray  # (N, 12) q_ref, rad
    qd: np.ndarray  # (N, 12) q̇_ref, rad/s
    stance: np.ndarray  # (N, 4) bool, the leg's reference is in stance
    phase: np.ndarray  # (N, 4) gait phase ϕ_k in [0, 1)
    #: (N, 12) model-based feed-forward torque along the reference (static gravity share of the
    #: stance legs), added by the joint law; ``None`` for the paper's law without it.
    tau_ff: np.ndarray | None = None

    _shapes = {
        "q": (None, NUM_JOINTS),
        "qd": (None, NUM_JOINTS),
        "stance": (None, NUM_LEGS),
        "phase": (None, NUM_LEGS),
        "tau_ff": (None, NUM_JOINTS),
    }
    _bool_fields = ("stance",)


@dataclass
class Command(_Batched):
    """Locomotion command: planar velocity in the torso (heading) frame, yaw rate and yaw target.

    ``yaw`` is the commanded heading, integrated from ``yaw_rate`` by whoever owns the command.
    """

    v_xy: np.ndarray  # (N, 2) m/s
    yaw_rate: np.ndarray  # (N,) rad/s
    yaw: np.ndarray  # (N,) rad

    _shapes = {"v_xy": (None, 2), "yaw_rate": (None,), "yaw": (None,)}

    @classmethod
    def forward(cls, v: float | np.ndarray, num_envs: int = 1) -> Command:
        """Straight-ahead command ``v`` m/s with zero yaw rate and heading 0."""
        vx = np.broadcast_to(np.asarray(v, dtype=float), (num_envs,))
        v_xy = np.stack([vx, np.zeros(num_envs)], axis=1)
        return cls(v_xy=v_xy, yaw_rate=np.zeros(num_envs), yaw=np.zeros(num_envs))


@dataclass
class LawParams(_Batched):
    """Parameters of a joint law for N robots: one set for stance (index 0), one for swing (1).

    The law picks the set per leg from the reference's stance flag at every control tick.
    ``q_offset`` is added to q_ref (the fixed-PD baseline's action); it is zero for eq. 3.
    """

    kp: np.ndarray  # (N, 2, 12) Nm/rad
    kd: np.ndarray  # (N, 2, 12) Nms/rad
    tau_ff: np.ndarray  # (N, 2, 12) Nm
    q_offset: np.ndarray  # (N, 2, 12) rad

    _shapes = {k: (None, 2, NUM_JOINTS) for k in ("kp", "kd", "tau_ff", "q_offset")}


@dataclass
class Measurement(_Batched):
    """What the robot's sensors report at one tick, plus the simulator's truth when available.

    The privileged fields, for the ground-truth estimator only: ``qpos``/``qvel`` in MuJoCo's
    convention (free joint first, world-frame linear velocity), and the base's true body-frame
    linear velocity and gravity direction (computed by MuJoCo's sensors, optional).
    """

    imu_quat: np.ndarray  # (N, 4) IMU orientation (w, x, y, z)
    gyro: np.ndarray  # (N, 3) body angular velocity, rad/s
    accel: np.ndarray  # (N, 3) specific force in the IMU frame, m/s²
    q: np.ndarray  # (N, 12) encoder positions
    qd: np.ndarray  # (N, 12) encoder velocities
    foot_force: np.ndarray  # (N, 4) normal contact force per foot, N
    tau: np.ndarray | None = None  # (N, 12) the motors' torque readings (a drive's current), Nm
    qpos: np.ndarray | None = None  # (N, 19)
    qvel: np.ndarray | None = None  # (N, 18)
    true_lin_vel: np.ndarray | None = None  # (N, 3) body frame
    true_gravity: np.ndarray | None = None  # (N, 3) body frame, unit

    _shapes = {
        "imu_quat": (None, 4),
        "gyro": (None, 3),
        "accel": (None, 3),
        "q": (None, NUM_JOINTS),
        "qd": (None, NUM_JOINTS),
        "foot_force": (None, NUM_LEGS),
        "tau": (None, NUM_JOINTS),
        "qpos": (None, 19),
        "qvel": (None, 18),
        "true_lin_vel": (None, 3),
        "true_gravity": (None, 3),
    }
