"""Closed-form, batched leg kinematics for Unitree-style legs.

Each leg is hip abduction about x, thigh pitch about y and calf pitch about y, with the thigh joint
offset sideways from the hip. The geometry is read from the robot's Pinocchio model (joint
placements and the foot frame), so any robot with that structure works (A1, Go1, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hiercontrol.robots.model import Robot
from hiercontrol.types import LEG_NAMES


@dataclass(frozen=True)
class LegGeometry:
    """Geometry of one leg, all in metres; angles in radians."""

    hip: np.ndarray  # (3,) hip joint origin in the trunk frame
    thigh_xz: np.ndarray  # (2,) x, z of the thigh joint origin in the hip frame
    lateral: float  # signed sideways offset of the leg plane from the hip (y), + for left legs
    l1: float  # thigh length (thigh joint to calf joint, in the sagittal plane)
    l2: float  # calf length (calf joint to foot centre)
    beta1: float  # angle of the thigh link from straight down, at zero joint angles
    beta2: float  # same for the calf link


def _down_angle(x: np.ndarray | float, z: np.ndarray | float) -> np.ndarray:
    """Angle of the sagittal vector (x, z) from -z; a rotation about y by a adds a."""
    return np.arctan2(-np.asarray(x), -np.asarray(z))


def _identity(rot: np.ndarray) -> bool:
    return bool(np.allclose(rot, np.eye(3), atol=1e-9))


def leg_geometry(robot: Robot, leg: str) -> LegGeometry:
    """Extract one leg's geometry from ``robot.pin_model``; raise if the structure differs."""
    m = robot.pin_model
    ids = [m.getJointId(f"{leg}_{k}_joint") for k in ("hip", "thigh", "calf")]
    kinds = [m.joints[i].shortname() for i in ids]
    if kinds != ["JointModelRX", "JointModelRY", "JointModelRY"]:
        raise ValueError(f"{robot.name} leg {leg}: expected RX, RY, RY joints, got {kinds}")
    if m.parents[ids[1]] != ids[0] or m.parents[ids[2]] != ids[1]:
        raise ValueError(f"{robot.name} leg {leg}: hip, thigh and calf are not a serial chain")
    foot = m.frames[m.getFrameId(robot.foot_names[LEG_NAMES.index(leg)])]
    if foot.parentJoint != ids[2]:
        raise ValueError(f"{robot.name} leg {leg}: the foot frame is not attached to the calf")
    placements = [m.jointPlacements[i] for i in ids] + [foot.placement]
    if not all(_identity(p.rotation) for p in placements):
        raise ValueError(f"{robot.name} leg {leg}: rotated joint placements are not supported")
    hip, thigh, calf, toe = (np.array(p.translation) for p in placements)
    return LegGeometry(
        hip=hip,
        thigh_xz=thigh[[0, 2]],
        # y offsets are invariant under the two pitch joints, so they all add to the hip offset
        lateral=float(thigh[1] + calf[1] + toe[1]),
        l1=float(np.hypot(calf[0], calf[2])),
        l2=float(np.hypot(toe[0], toe[2])),
        beta1=float(_down_angle(calf[0], calf[2])),
        beta2=float(_down_angle(toe[0], toe[2])),
    )


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


class LegKinematics:
    """Batched closed-form forward and inverse kinematics of the four legs.

    Arrays use the canonical order: joints (N, 12) FR, FL, RR, RL x hip, thigh, calf; foot
    positions (N, 4, 3) of the foot centres in the trunk frame.
    """

    def __init__(self, robot: Robot):
        self.robot = robot
        self.legs = tuple(leg_geometry(robot, leg) for leg in LEG_NAMES)
        g = self.legs
        self.hip = np.stack([leg.hip for leg in g])  # (4, 3)
        self._o = np.stack([leg.thigh_xz for leg in g])  # (4, 2)
        self._d = np.array([leg.lateral for leg in g])
        self._l1 = np.array([leg.l1 for leg in g])
        self._l2 = np.array([leg.l2 for leg in g])
        self._b1 = np.array([leg.beta1 for leg in g])
        self._b2 = np.array([leg.beta2 for leg in g])

    @property
    def lateral(self) -> np.ndarray:
        """(4,) signed sideways offset of each leg plane from its hip joint."""
        return self._d.copy()

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Foot positions (..., 4, 3) in the trunk frame from joint angles (..., 12)."""
        q = np.asarray(q, dtype=float)
        q = q.reshape(q.shape[:-1] + (4, 3))
        q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
        t1 = q2 + self._b1
        t12 = t1 + q3 + self._b2 - self._b1
        sx = -self._l1 * np.sin(t1) - self._l2 * np.sin(t12)
        sz = -self._l1 * np.cos(t1) - self._l2 * np.cos(t12)
        x = self._o[:, 0] + sx
        y = self._d
        z = self._o[:, 1] + sz
        c, s = np.cos(q1), np.sin(q1)
        out = np.empty(q.shape)
        out[..., 0] = x + self.hip[:, 0]
        out[..., 1] = y * c - z * s + self.hip[:, 1]
        out[..., 2] = y * s + z * c + self.hip[:, 2]
        return out

    def ik(self, p: np.ndarray, clamp: bool = False) -> np.ndarray:
        """Joint angles (..., 12) reaching foot positions ``p`` (..., 4, 3), knee-backward branch.

        An unreachable target raises ``ValueError`` naming the leg, unless ``clamp`` is set: then
        the leg is fully stretched (or folded) towards the target and the result does not reach it.
        """
        p = np.asarray(p, dtype=float)
        if p.shape[-2:] != (4, 3):
            raise ValueError(f"foot positions must have shape (..., 4, 3), got {p.shape}")
        r = p - self.hip
        sx = r[..., 0] - self._o[:, 0]
        w2 = r[..., 1] ** 2 + r[..., 2] ** 2 - self._d**2
        w = -np.sqrt(np.maximum(w2, 0.0))  # the leg points down from the thigh joint
        sz = w - self._o[:, 1]
        q1 = _wrap(np.arctan2(r[..., 2], r[..., 1]) - np.arctan2(w, self._d))
        cos_knee = (sx**2 + sz**2 - self._l1**2 - self._l2**2) / (2 * self._l1 * self._l2)
        if not clamp:
            self._check_reach(p, w2, cos_knee)
        t2 = -np.arccos(np.clip(cos_knee, -1.0, 1.0))
        vx = -self._l2 * np.sin(t2)
        vz = -self._l1 - self._l2 * np.cos(t2)
        t1 = _down_angle(sx, sz) - _down_angle(vx, vz)
        q = np.stack([q1, _wrap(t1 - self._b1), t2 - self._b2 + self._b1], axis=-1)  # (..., 4, 3)
        return q.reshape(q.shape[:-2] + (12,))

    def _check_reach(self, p: np.ndarray, w2: np.ndarray, cos_knee: np.ndarray) -> None:
        tol = 1e-12
        bad = (w2 < -tol) | (cos_knee > 1 + tol) | (cos_knee < -1 - tol)
        if not np.any(bad):
            return
        idx = np.argwhere(bad)[0]
        leg = LEG_NAMES[idx[-1]]
        where = f" at batch index {tuple(int(i) for i in idx[:-1])}" if idx.size > 1 else ""
        target = np.round(p[tuple(idx)], 4).tolist()
        if w2[tuple(idx)] < -tol:
            why = "closer to the hip's x axis than the leg's sideways offset"
        elif cos_knee[tuple(idx)] > 1:
            why = "farther than the stretched leg reaches"
        else:
            why = "closer than the folded leg reaches"
        raise ValueError(f"IK target for leg {leg}{where} unreachable: {target} is {why}")

    def velocity_ik(self, p: np.ndarray, dp: np.ndarray) -> np.ndarray:
        """Joint velocities (..., 12) moving the feet at ``dp`` (..., 4, 3) from positions ``p``."""
        eps = 1e-6  # central difference of the closed-form IK: error ~eps^2, far below 1e-9
        return (self.ik(p + eps * dp) - self.ik(p - eps * dp)) / (2 * eps)

    def foot_velocity(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Foot velocities (..., 4, 3) in the trunk frame for joint velocities (..., 12)."""
        eps = 1e-6
        return (self.fk(q + eps * qd) - self.fk(q - eps * qd)) / (2 * eps)
