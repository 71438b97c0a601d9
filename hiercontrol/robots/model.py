"""Robot descriptions from example-robot-data: one Pinocchio model and one MuJoCo spec per robot."""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Literal

import mujoco
import numpy as np
import pinocchio as pin

from hiercontrol.types import JOINT_KINDS, LEG_NAMES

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
        link = root.find(f"link[@name='{self.foot_names[0]}']")
        sphere = link.find("collision/geometry/sphere")
        return float(sphere.get("radius"))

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

    def mj_spec(self, trim_shanks: bool = True) -> mujoco.MjSpec:
        """A fresh MuJoCo spec: free base, 1 ms step, floor, foot sites, IMU, 36 actuators.

        Actuators per joint (canonical order) let affine laws run inside MuJoCo:
        ``motor_<j>`` (force = ctrl), ``kp_<j>`` (force = -ctrl * q), ``kd_<j>``
        (force = -ctrl * qd). The joint's actuatorfrcrange clamps their sum to ``torque_limits``.
        ``trim_shanks=False`` keeps the URDF's calf boxes as imported (see ``_trim_shanks``).
        """
        return build_mj_spec(self, trim_shanks)

    def mj_model(self) -> mujoco.MjModel:
        return self.mj_spec().compile()


def _strip_meshes(urdf_xml: str) -> str:
    """Drop visuals and mesh collisions (MuJoCo can't read .dae) and keep fixed links unfused."""
    root = ET.fromstring(urdf_xml)
    for link in root.findall("link"):
        inertial = link.find("inertial")
        # Placeholder inertias (go1's base: 1e-6 kg, not positive definite) break the compiler.
        if inertial is not None and float(inertial.find("mass").get("value")) < 1e-4:
            link.remove(inertial)
        for v in link.findall("visual"):
            link.remove(v)
        for c in link.findall("collision"):
            if c.find("geometry/mesh") is not None:
                link.remove(c)
    for t in root.findall("transmission"):
        root.remove(t)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", {"discardvisual": "false", "fusestatic": "false"})
    return ET.tostring(root, encoding="unicode")


_SITE_OF_GEOM = {
    mujoco.mjtGeom.mjGEOM_BOX: mujoco.mjtGeom.mjGEOM_BOX,
    mujoco.mjtGeom.mjGEOM_CYLINDER: mujoco.mjtGeom.mjGEOM_CYLINDER,
    mujoco.mjtGeom.mjGEOM_SPHERE: mujoco.mjtGeom.mjGEOM_SPHERE,
    mujoco.mjtGeom.mjGEOM_CAPSULE: mujoco.mjtGeom.mjGEOM_CAPSULE,
}


def _add_body_touch_sites(spec: mujoco.MjSpec, robot: Robot, pad: float = 0.005) -> list[str]:
    """A touch site around every colliding geom of a body that must not touch the ground.

    Everything but feet and calves (the paper's "foot or shank"). Touch sensors on these sites
    let a batched rollout, which returns only states and sensors, detect a fall at every step.
    """
    allowed = {f"{leg}_{part}" for leg in ("FR", "FL", "RR", "RL") for part in ("foot", "calf")}
    names = []
    for b in spec.bodies:
        if b.name in allowed or b.name == "world":
            continue
        for g in b.geoms:
            if g.contype == 0 or g.type not in _SITE_OF_GEOM:
                continue
            size = np.array(g.size, dtype=float)
            n = {mujoco.mjtGeom.mjGEOM_SPHERE: 1, mujoco.mjtGeom.mjGEOM_BOX: 3}.get(g.type, 2)
            size[:n] += pad
            name = f"{g.name}_touch"
            b.add_site(name=name, type=_SITE_OF_GEOM[g.type], size=size, pos=g.pos, quat=g.quat)
            names.append(name)
    return names


def _trim_shanks(spec: mujoco.MjSpec, robot: Robot) -> None:
    """End each calf's collision box where the foot sphere begins.

    The URDF's calf box runs to the foot's centre, so its lower end lies inside the foot sphere:
    it adds next to no contact (the sphere touches first) but its narrowphase against each
    heightfield triangle under the foot costs as much as the foot's own. Cut at the sphere's
    top, the box and the sphere still meet: the shank is as long as before.
    """
    r = robot.foot_radius
    for foot_name in robot.foot_names:
        foot = spec.body(foot_name)
        calf = foot.parent
        centre = np.asarray(foot.pos, dtype=float)  # the foot sphere's centre in the calf frame
        for g in calf.geoms:
            if g.type != mujoco.mjtGeom.mjGEOM_BOX:
                continue
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, np.asarray(g.quat, dtype=float))
            axis = rot.reshape(3, 3)[:, 0]  # the box's long (x) axis in the calf frame
            half = float(g.size[0])
            ends = [np.asarray(g.pos) + half * axis, np.asarray(g.pos) - half * axis]
            near = min(ends, key=lambda e: np.linalg.norm(e - centre))
            far = ends[1] if near is ends[0] else ends[0]
            if np.linalg.norm(near - centre) >= r:
                continue
            new_near = centre + r * (far - centre) / np.linalg.norm(far - centre)
            g.size = [np.linalg.norm(far - new_near) / 2, g.size[1], g.size[2]]
            g.pos = (far + new_near) / 2


def build_mj_spec(robot: Robot, trim_shanks: bool = True) -> mujoco.MjSpec:
    """The MuJoCo spec described in :meth:`Robot.mj_spec`."""
    spec = mujoco.MjSpec.from_string(_strip_meshes(robot.urdf_xml))
    spec.option.timestep = 0.001
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER

    base = spec.body("base")
    base.add_freejoint(name="root")
    # Robot geoms collide with the world only (contype 1, conaffinity 0): no self-collision.
    for g in spec.geoms:
        g.contype, g.conaffinity = 1, 0
    for body_name in ("base", "imu_link"):
        for g in spec.body(body_name).geoms:
            g.contype = 0
    for b in spec.bodies:
        for i, g in enumerate(b.geoms):
            g.name = b.name if b.name in robot.foot_names else f"{b.name}_col{i}"
    if trim_shanks:
        _trim_shanks(spec, robot)
    for fname in robot.foot_names:
        foot = spec.body(fname)
        foot.add_site(name=f"{fname}_site", size=[robot.foot_radius * 1.2, 0, 0])
    body_touch = _add_body_touch_sites(spec, robot)
    spec.body("imu_link").add_site(name="imu", size=[0.005, 0, 0])
    # Ground-truth sensors read at the base origin, so the simulator hands body-frame values over.
    spec.body("base").add_site(name="base_origin", size=[0.005, 0, 0])
    # upside down (z axis pointing at the floor): its z axis seen from the base is gravity's
    spec.worldbody.add_site(name="world_down", size=[0.005, 0, 0], quat=[0, 1, 0, 0])

    floor = spec.worldbody.add_geom(
        name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], contype=1, conaffinity=1
    )
    floor.friction = [0.6, 0.005, 0.0001]
    # MuJoCo takes the larger friction of two geoms of equal priority; the robot's geoms keep
    # the default 1.0, so without priority the ground's friction (and its randomisation) would
    # never act.
    floor.priority = 1
    spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1])

    for i, jname in enumerate(robot.joint_names):
        j = spec.joint(jname)
        j.armature = robot.armature
        j.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.actfrcrange = [-robot.torque_limits[i], robot.torque_limits[i]]
    trn = mujoco.mjtTrn.mjTRN_JOINT
    for jname in robot.joint_names:
        spec.add_actuator(name=f"motor_{jname}", target=jname, trntype=trn)
    for kind, prm in (("kp", [0, -1, 0]), ("kd", [0, 0, -1])):
        for jname in robot.joint_names:
            act = spec.add_actuator(name=f"{kind}_{jname}", target=jname, trntype=trn)
            act.gaintype = mujoco.mjtGain.mjGAIN_AFFINE
            act.gainprm[:3] = prm

    S, OBJ = mujoco.mjtSensor, mujoco.mjtObj
    spec.add_sensor(name="imu_quat", type=S.mjSENS_FRAMEQUAT, objtype=OBJ.mjOBJ_SITE, objname="imu")
    spec.add_sensor(name="gyro", type=S.mjSENS_GYRO, objtype=OBJ.mjOBJ_SITE, objname="imu")
    spec.add_sensor(
        name="accel", type=S.mjSENS_ACCELEROMETER, objtype=OBJ.mjOBJ_SITE, objname="imu"
    )
    spec.add_sensor(
        name="true_lin_vel",
        type=S.mjSENS_VELOCIMETER,
        objtype=OBJ.mjOBJ_SITE,
        objname="base_origin",
    )
    spec.add_sensor(
        name="true_gravity",
        type=S.mjSENS_FRAMEZAXIS,
        objtype=OBJ.mjOBJ_SITE,
        objname="world_down",
        reftype=OBJ.mjOBJ_SITE,
        refname="base_origin",
    )
    for jname in robot.joint_names:
        spec.add_sensor(
            name=f"q_{jname}", type=S.mjSENS_JOINTPOS, objtype=OBJ.mjOBJ_JOINT, objname=jname
        )
    for jname in robot.joint_names:
        spec.add_sensor(
            name=f"qd_{jname}", type=S.mjSENS_JOINTVEL, objtype=OBJ.mjOBJ_JOINT, objname=jname
        )
    for site in body_touch:  # after the foot touches: the batched env reads them as one block
        spec.add_sensor(
            name=f"touch_{site}", type=S.mjSENS_TOUCH, objtype=OBJ.mjOBJ_SITE, objname=site
        )
    for fname in robot.foot_names:
        spec.add_sensor(
            name=f"touch_{fname}",
            type=S.mjSENS_TOUCH,
            objtype=OBJ.mjOBJ_SITE,
            objname=f"{fname}_site",
        )
    return spec


def prune_for_training(spec: mujoco.MjSpec) -> mujoco.MjSpec:
    """The batched env's model: the same physics with only the sensors it reads (touch).

    Training observes the state itself, so the IMU, velocimeter and joint sensors are dead
    weight (the accelerometer alone forces ``mj_rnePostConstraint`` every step); islands are
    off because a single robot is one island anyway. Replays stay bit-identical (tested).
    """
    for sensor in list(spec.sensors):
        if not sensor.name.startswith("touch_"):
            spec.delete(sensor)
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_ISLAND
    return spec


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
