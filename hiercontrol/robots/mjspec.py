"""The MuJoCo side of a robot: the spec built from its URDF (free base, floor, foot sites, touch
sites, IMU, three actuators per joint) and the batched env's pruned variant.

``Robot.mj_spec()`` calls :func:`build_mj_spec`; the robot registry (``robots/model.py``) itself
needs no MuJoCo. This module knows a robot only by :class:`RobotDescription`, what the spec is
built from, so it imports nothing of the registry.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Protocol

import mujoco
import numpy as np


class RobotDescription(Protocol):
    """What the MuJoCo spec is built from (``robots.model.Robot`` is one)."""

    @property
    def urdf_xml(self) -> str: ...
    @property
    def torque_limits(self) -> np.ndarray: ...  # (12,) Nm, canonical joint order
    @property
    def armature(self) -> float: ...
    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def foot_names(self) -> tuple[str, ...]: ...
    @property
    def foot_radius(self) -> float: ...


def _strip_meshes(urdf_xml: str) -> str:
    """Drop visuals and mesh collisions (MuJoCo can't read .dae) and keep fixed links unfused."""
    root = ET.fromstring(urdf_xml)
    for link in root.findall("link"):
        inertial = link.find("inertial")
        mass = None if inertial is None else inertial.find("mass")
        if inertial is not None and (mass is None or "value" not in mass.attrib):
            raise ValueError(f"URDF link {link.get('name')!r}: <inertial> without <mass value=...>")
        # Placeholder inertias (go1's base: 1e-6 kg, not positive definite) break the compiler.
        if inertial is not None and mass is not None and float(mass.attrib["value"]) < 1e-4:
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


def _add_body_touch_sites(
    spec: mujoco.MjSpec, robot: RobotDescription, pad: float = 0.005
) -> list[str]:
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


def _trim_shanks(spec: mujoco.MjSpec, robot: RobotDescription) -> None:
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


def build_mj_spec(robot: RobotDescription, trim_shanks: bool = True) -> mujoco.MjSpec:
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
    for jname in robot.joint_names:  # the motor's delivered torque: a drive reports its current
        spec.add_sensor(
            name=f"tau_{jname}",
            type=S.mjSENS_JOINTACTFRC,
            objtype=OBJ.mjOBJ_JOINT,
            objname=jname,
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
