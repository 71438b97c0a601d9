"""Robot descriptions from example-robot-data: one Pinocchio model and one MuJoCo spec per robot."""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import pinocchio as pin

from hiercontrol.types import JOINT_KINDS, LEG_NAMES, MIRROR_LEG

if TYPE_CHECKING:
    import mujoco

TorqueLimits = Literal["default", "paper", "urdf"]


@dataclass(frozen=True)
class RobotInfo:
    """Registry entry: where the URDF lives and what the paper (if any) says about it."""

    urdf: str  # relative to example-robot-data's robots folder
    paper_torque_limits: tuple[float, float, float] | None = None  # hip, thigh, calf
    armature: float = 0.01  # reflected rotor inertia, kg m² (choice: the URDF has none)


ROBOTS: dict[str, RobotInfo] = {
    "a1": RobotInfo("a1_description/urdf/a1.urdf", paper_torque_limits=(20.0, 55.0, 55.0)),
    "go1": RobotInfo("go1_description/urdf/go1.urdf"),
}


def available_robots() -> list[str]:
    """Names ``load_robot`` accepts."""
    return sorted(ROBOTS)


def erd_share() -> Path:
    """``<cmeel.prefix>/share`` of the installed example-robot-data (no machine paths)."""
    dist = importlib.metadata.distribution("example-robot-data")
    return Path(str(dist.locate_file("cmeel.prefix/share")))


def joint_name(leg: str, kind: str) -> str:
    """URDF joint name of ``kind`` (hip, thigh, calf) on ``leg`` (FR, FL, RR, RL)."""
    return f"{leg}_{kind}_joint"


@dataclass(frozen=True)
class Robot:
    """A quadruped: Pinocchio model (free-flyer), MuJoCo spec factory and canonical joint order.

    Canonical joint order is FR, FL, RR, RL x hip, thigh, calf (the paper's); ``pin_from_canonical``
    maps a canonical joint array into Pinocchio's order (``a[:, pin_from_canonical]``).
    """

    name: str
    urdf_path: Path
    urdf_xml: str = field(repr=False)
    pin_model: pin.Model = field(repr=False)
    torque_limits: np.ndarray  # (12,) Nm
    q_lower: np.ndarray  # (12,)
    q_upper: np.ndarray  # (12,)
    qd_limit: np.ndarray  # (12,)
    armature: float
    joint_names: tuple[str, ...] = tuple(joint_name(g, k) for g in LEG_NAMES for k in JOINT_KINDS)
    foot_names: tuple[str, ...] = tuple(f"{g}_foot" for g in LEG_NAMES)

    @cached_property
    def pin_from_canonical(self) -> np.ndarray:
        """Index array: pin-ordered joints = canonical[:, pin_from_canonical]."""
        pin_names = list(self.pin_model.names)[2:]  # universe, root_joint
        return np.array([self.joint_names.index(n) for n in pin_names])

    @cached_property
    def canonical_from_pin(self) -> np.ndarray:
        return np.argsort(self.pin_from_canonical)

    def body_touch_sensors(self, model: mujoco.MjModel) -> slice:
        """Sensordata span of the touch sensors around bodies that must not touch the ground."""
        ids = [i for i in range(model.nsensor) if model.sensor(i).name.endswith("_touch")]
        if not ids:
            raise ValueError("model has no body touch sensors: build it with Robot.mj_spec()")
        adr = model.sensor_adr[ids]
        if not np.array_equal(adr, np.arange(adr[0], adr[0] + len(ids))):
            raise ValueError("body touch sensors are not contiguous in sensordata")
        return slice(int(adr[0]), int(adr[-1]) + 1)

    @cached_property
    def mass(self) -> float:
        return float(sum(i.mass for i in self.pin_model.inertias))

    @cached_property
    def foot_radius(self) -> float:
        root = ET.fromstring(self.urdf_xml)
        foot = self.foot_names[0]
        sphere = root.find(f"link[@name='{foot}']/collision/geometry/sphere")
        if sphere is None:
            raise ValueError(f"{self.name}: the foot link {foot!r} has no sphere collision")
        return float(sphere.attrib["radius"])

    def pin_q(self, base_pos: np.ndarray, base_quat_wxyz: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration (19,) from base pose and canonical joint positions (12,)."""
        quat = np.asarray(base_quat_wxyz)[[1, 2, 3, 0]]
        return np.concatenate([base_pos, quat, np.asarray(q)[self.pin_from_canonical]])

    def foot_positions(self, q: np.ndarray) -> np.ndarray:
        """Foot positions (N, 4, 3) in the trunk frame for canonical joint positions (N, 12)."""
        data = self.pin_model.createData()
        frames = [self.pin_model.getFrameId(f) for f in self.foot_names]
        out = np.empty((q.shape[0], 4, 3))
        for n in range(q.shape[0]):
            pin.framesForwardKinematics(
                self.pin_model, data, self.pin_q(np.zeros(3), np.array([1.0, 0, 0, 0]), q[n])
            )
            for k, fid in enumerate(frames):
                out[n, k] = data.oMf[fid].translation
        return out

    def foot_kinematics(self) -> Callable[[np.ndarray], list[np.ndarray]]:
        """A function of canonical joint positions (12,) to the four foot positions (3,) in the
        trunk frame (:meth:`foot_positions` for one configuration, with its own Pinocchio data
        made once: the supervisor's fall detector calls it at the control rate)."""
        model = self.pin_model
        data, qp = model.createData(), pin.neutral(model)
        frames, idx = [model.getFrameId(f) for f in self.foot_names], self.pin_from_canonical

        def feet(q: np.ndarray) -> list[np.ndarray]:
            qp[7:] = q[idx]
            pin.forwardKinematics(model, data, qp)  # and the four feet's frames, not all of them
            return [pin.updateFramePlacement(model, data, f).translation for f in frames]

        return feet

    @cached_property
    def joint_mirror(self) -> tuple[np.ndarray, np.ndarray]:
        """(perm, sign): a canonical joint array mirrored in the sagittal plane is
        ``sign * a[:, perm]`` (FR <-> FL, RR <-> RL).

        The signs come from the kinematics, not a convention: each joint's foot motion,
        reflected (y -> -y), must equal its mirror joint's motion times ``sign``. Raises
        ``ValueError`` for a robot that is not left-right symmetric.
        """
        perm = np.array([self.joint_names.index(joint_name(MIRROR_LEG[g], k))
                         for g in LEG_NAMES for k in JOINT_KINDS])  # fmt: skip
        flip = np.array([1.0, -1.0, 1.0])
        # hips at 0: a mirror-symmetric pose whichever way the hip axes point
        q0 = np.clip(np.tile([0.0, 0.8, -1.5], 4), self.q_lower, self.q_upper)
        eps = 1e-4
        batch = np.repeat(q0[None], 13, axis=0)
        batch[1:] += eps * np.eye(12)
        feet = self.foot_positions(batch)  # (13, 4, 3)
        legs = perm.reshape(4, 3)[:, 0] // 3
        if not np.allclose(feet[0][legs] * flip, feet[0], atol=1e-6):
            raise ValueError(f"robot {self.name!r} is not left-right symmetric")
        sign = np.empty(12)
        for j in range(12):
            leg, mleg = j // 3, perm[j] // 3
            reflected = (feet[1 + j, leg] - feet[0, leg]) * flip
            mirrored = feet[1 + perm[j], mleg] - feet[0, mleg]
            for s in (1.0, -1.0):
                if np.allclose(reflected, s * mirrored, atol=1e-3 * eps):
                    sign[j] = s
                    break
            else:
                raise ValueError(
                    f"robot {self.name!r}: {self.joint_names[j]} has no mirror image in "
                    f"{self.joint_names[perm[j]]}"
                )
        lower = np.where(sign > 0, self.q_lower[perm], -self.q_upper[perm])
        upper = np.where(sign > 0, self.q_upper[perm], -self.q_lower[perm])
        for what, a, b in (("joint lower limits", lower, self.q_lower),
                           ("joint upper limits", upper, self.q_upper),
                           ("torque limits", self.torque_limits[perm], self.torque_limits),
                           ("velocity limits", self.qd_limit[perm], self.qd_limit)):  # fmt: skip
            if not np.allclose(a, b, atol=1e-6):
                raise ValueError(f"robot {self.name!r}: its {what} are not left-right symmetric")
        return perm, sign

    def mj_spec(self, trim_shanks: bool = True) -> mujoco.MjSpec:
        """A fresh MuJoCo spec: free base, 1 ms step, floor, foot sites, IMU, 36 actuators.

        Actuators per joint (canonical order) let affine laws run inside MuJoCo:
        ``motor_<j>`` (force = ctrl), ``kp_<j>`` (force = -ctrl * q), ``kd_<j>``
        (force = -ctrl * qd). The joint's actuatorfrcrange clamps their sum to ``torque_limits``.
        ``trim_shanks=False`` keeps the URDF's calf boxes as imported (see ``robots/mjspec.py``).
        """
        from hiercontrol.robots.mjspec import build_mj_spec  # MuJoCo only when asked for

        return build_mj_spec(self, trim_shanks)

    def mj_model(self) -> mujoco.MjModel:
        return self.mj_spec().compile()


def load_robot(name: str = "a1", torque_limits: TorqueLimits = "default") -> Robot:
    """Load a quadruped from example-robot-data.

    ``torque_limits``: ``"paper"`` (A1: 20 Nm hip, 55 Nm thigh/calf), ``"urdf"`` (the file's
    effort limits), or ``"default"`` (the paper's where defined, else the URDF's).
    """
    if name not in ROBOTS:
        raise ValueError(f"unknown robot {name!r}; available: {', '.join(available_robots())}")
    if torque_limits not in ("default", "paper", "urdf"):
        raise ValueError(
            f"torque_limits must be 'default', 'paper' or 'urdf', got {torque_limits!r}"
        )
    info = ROBOTS[name]
    path = erd_share() / "example-robot-data" / "robots" / info.urdf
    xml = path.read_text()
    model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
    names = tuple(joint_name(g, k) for g in LEG_NAMES for k in JOINT_KINDS)
    ids = [model.getJointId(n) for n in names]
    if any(i >= model.njoints for i in ids):
        missing = [n for n, i in zip(names, ids, strict=True) if i >= model.njoints]
        raise ValueError(f"robot {name!r}: URDF lacks joints {missing}")
    idx_q = np.array([model.joints[i].idx_q for i in ids])
    idx_v = np.array([model.joints[i].idx_v for i in ids])
    urdf_effort = np.asarray(model.effortLimit)[idx_v]
    if torque_limits == "urdf" or (torque_limits == "default" and info.paper_torque_limits is None):
        tau = urdf_effort.copy()
    elif info.paper_torque_limits is None:
        raise ValueError(f"torque_limits='paper' is defined only for a1, not {name!r}")
    else:
        tau = np.tile(np.asarray(info.paper_torque_limits), 4)
    return Robot(
        name=name,
        urdf_path=path,
        urdf_xml=xml,
        pin_model=model,
        torque_limits=tau,
        q_lower=np.asarray(model.lowerPositionLimit)[idx_q].copy(),
        q_upper=np.asarray(model.upperPositionLimit)[idx_q].copy(),
        qd_limit=np.asarray(model.velocityLimit)[idx_v].copy(),
        armature=info.armature,
    )
