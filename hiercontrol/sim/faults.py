"""Disturbances of the simulated robot: pushes on the base, actuator and sensor faults.

Each is a :class:`~hiercontrol.evaluation.episode.Disturbance`: ``apply`` runs before every
physics step (it sets the base's external force or changes the torques and the model),
``sense`` turns the measurement into what faulty sensors report. Text forms (the CLI's):

* push ``N@T[:DEG[:DUR]]``: ``N`` newtons on the base for ``DUR`` s (default 0.1) from ``T`` s,
  horizontal, ``DEG`` degrees from +x towards +y (0 forward, 90 left, 180 backward);
* fault ``KIND[=VALUE][:JOINT]@T[+DUR]`` from ``T`` s for ``DUR`` s (default: to the end), on
  ``JOINT`` (``FR_calf`` or ``FR_calf_joint``): ``torque_limit=F`` (the joint's torque limit
  times ``F`` in [0, 1]), ``locked`` (the joint held where it is, by its limits), ``free`` (zero
  torque), ``encoder_stuck`` (position held, velocity 0), ``encoder_dropout`` (position and
  velocity read 0), ``imu_dropout`` (no joint: every IMU reading held at its last value; for the
  ground-truth estimator the base orientation, velocities and gravity it reads are held too).
"""

from __future__ import annotations

import re
from dataclasses import fields
from typing import Any, Literal, get_args

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from hiercontrol.types import Measurement

FaultKind = Literal[
    "torque_limit", "locked", "free", "encoder_stuck", "encoder_dropout", "imu_dropout"
]
FAULT_KINDS: tuple[str, ...] = get_args(FaultKind)
#: Measurement fields an IMU dropout holds: the IMU's own, and the privileged truth the
#: ground-truth estimator reads in their place (orientation, velocities, gravity).
_IMU_FIELDS = ("imu_quat", "gyro", "accel", "true_lin_vel", "true_gravity")
_LOCK_HALF_WIDTH = 1e-3  # rad: a locked joint keeps within this of where it locked


class Push(BaseModel):
    """A horizontal force on the base body (at its centre of mass, MuJoCo's xfrc_applied)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    force: float = Field(ge=0, le=2000, description="N")
    time: float = Field(ge=0, le=600, description="onset, s")
    direction_deg: float = Field(0.0, ge=-360, le=360, description="0 = +x, 90 = +y")
    duration: float = Field(0.1, gt=0, le=10, description="s")

    def vector(self) -> np.ndarray:
        a = np.deg2rad(self.direction_deg)
        return self.force * np.array([np.cos(a), np.sin(a), 0.0])


class Fault(BaseModel):
    """One actuator or sensor fault, active over [time, time + duration)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: FaultKind
    joint: str | None = Field(None, description="FR_calf or FR_calf_joint; none for imu_dropout")
    time: float = Field(0.0, ge=0, le=600, description="onset, s")
    duration: float | None = Field(None, gt=0, le=600, description="s; None: to the end")
    scale: float = Field(0.5, ge=0, le=1, description="torque_limit: fraction of the limit")

    @model_validator(mode="after")
    def _joint(self) -> Fault:
        if self.kind == "imu_dropout" and self.joint is not None:
            raise ValueError("joint: imu_dropout takes no joint")
        if self.kind != "imu_dropout" and self.joint is None:
            raise ValueError(f"joint: {self.kind} needs a joint, e.g. {self.kind}:FR_calf@1.0")
        return self

    def active(self, t: float) -> bool:
        return t >= self.time - 1e-9 and (self.duration is None or t < self.time + self.duration)


def parse_push(text: str) -> Push:
    """``N@T[:DEG[:DUR]]`` (see the module docstring) as a :class:`Push`."""
    m = re.fullmatch(r"\s*([^@:]+)@([^:]+)(?::([^:]+))?(?::([^:]+))?\s*", text)
    if not m:
        raise ValueError(f"push {text!r}: expected N@T[:DEG[:DUR]], e.g. 50@2.0:90:0.1")
    try:
        vals = [None if g is None else float(g) for g in m.groups()]
    except ValueError as e:
        raise ValueError(f"push {text!r}: expected numbers in N@T[:DEG[:DUR]]") from e
    kw = dict(force=vals[0], time=vals[1])
    if vals[2] is not None:
        kw["direction_deg"] = vals[2]
    if vals[3] is not None:
        kw["duration"] = vals[3]
    return Push(**kw)


def parse_fault(text: str) -> Fault:
    """``KIND[=VALUE][:JOINT]@T[+DUR]`` (see the module docstring) as a :class:`Fault`."""
    m = re.fullmatch(r"\s*(\w+)(?:=([^:@]+))?(?::(\w+))?@([^+]+)(?:\+(.+))?\s*", text)
    if not m:
        raise ValueError(
            f"fault {text!r}: expected KIND[=VALUE][:JOINT]@T[+DUR], e.g. locked:FR_calf@1.0"
        )
    kind, value, joint, t, dur = m.groups()
    if kind not in FAULT_KINDS:
        raise ValueError(f"fault {text!r}: kind must be one of {', '.join(FAULT_KINDS)}")
    if value is not None and kind != "torque_limit":
        raise ValueError(f"fault {text!r}: only torque_limit takes =VALUE")
    try:
        kw = dict(kind=kind, joint=joint, time=float(t))
        if dur is not None:
            kw["duration"] = float(dur)
        if value is not None:
            kw["scale"] = float(value)
    except ValueError as e:
        raise ValueError(f"fault {text!r}: T, DUR and VALUE must be numbers") from e
    try:
        return Fault(**kw)
    except ValidationError as e:
        err = e.errors()[0]
        loc = str(err["loc"][0]) if err["loc"] else "fault"  # a model check names no field
        names = {"scale": "VALUE (torque_limit=F: F is a factor of the joint's limit, 0 to 1)",
                 "time": "T (s, 0 to 600)", "duration": "DUR (s, > 0, at most 600)"}  # fmt: skip
        field = names.get(loc, loc)
        raise ValueError(f"--fault {text!r}: {field}: {err['msg']}") from None


class Pushes:
    """Applies :class:`Push` es to the base through ``xfrc_applied`` (a Disturbance)."""

    def __init__(self, pushes: list[Push] | tuple[Push, ...]):
        self.pushes = tuple(pushes)

    def reset(self, sim) -> None:
        self.base = sim.model.body("base").id
        sim.data.xfrc_applied[self.base] = 0.0

    def apply(self, sim, tau: np.ndarray) -> np.ndarray:
        t = sim.time
        f = np.zeros(3)
        for p in self.pushes:
            if p.time - 1e-9 <= t < p.time + p.duration - 1e-9:
                f += p.vector()
        sim.data.xfrc_applied[self.base, :3] = f
        return tau

    def sense(self, sim, meas: Measurement) -> Measurement:
        return meas

    def summary(self) -> dict:
        return {"pushes": [p.model_dump() for p in self.pushes]}


def joint_index(robot, name: str) -> int:
    """Canonical index of ``FR_calf`` / ``FR_calf_joint``; an error lists the valid names."""
    full = name if name.endswith("_joint") else f"{name}_joint"
    if full not in robot.joint_names:
        short = ", ".join(j.removesuffix("_joint") for j in robot.joint_names)
        raise ValueError(f"joint {name!r}: expected one of {short}")
    return robot.joint_names.index(full)


class Faults:
    """Applies :class:`Fault` s (a Disturbance): torque faults in :meth:`apply`, sensor faults in
    :meth:`sense`. A locked joint gets limits ±1 mrad around where it was at the onset, with
    the stiffest stable limit constraint (solref time constant 2 physics steps: it stops within
    a few ms and then yields a few mrad under load, as a jammed gearbox would hold it) and zero
    motor torque; the model's limits come back when the fault ends and at :meth:`reset`."""

    def __init__(self, faults: list[Fault] | tuple[Fault, ...]):
        self.faults = tuple(faults)

    def reset(self, sim) -> None:
        robot, m = sim.robot, sim.model
        self.idx = [None if f.joint is None else joint_index(robot, f.joint) for f in self.faults]
        self.jid = [None if i is None else m.joint(robot.joint_names[i]).id for i in self.idx]
        if not hasattr(self, "_range0"):
            self._range0 = m.jnt_range.copy(), m.jnt_limited.copy(), m.jnt_solref.copy()
        m.jnt_range[:], m.jnt_limited[:], m.jnt_solref[:] = self._range0
        self.limits = robot.torque_limits
        self.held: list[dict | None] = [None] * len(self.faults)  # values at the onset
        self.locked = [False] * len(self.faults)

    def apply(self, sim, tau: np.ndarray) -> np.ndarray:
        t, m = sim.time, sim.model
        tau = np.array(tau, dtype=float).reshape(1, 12)
        for k, f in enumerate(self.faults):
            j, on = self.idx[k], f.active(t)
            if f.kind == "locked":
                jid = self.jid[k]
                if on and not self.locked[k]:
                    q = float(sim.data.qpos[sim.qpos_adr[j]])
                    m.jnt_range[jid] = (q - _LOCK_HALF_WIDTH, q + _LOCK_HALF_WIDTH)
                    m.jnt_limited[jid] = 1
                    m.jnt_solref[jid] = (2 * m.opt.timestep, 1.0)  # as stiff as stays stable
                elif not on and self.locked[k]:
                    for arr, orig in zip((m.jnt_range, m.jnt_limited, m.jnt_solref),
                                         self._range0, strict=True):  # fmt: skip
                        arr[jid] = orig[jid]
                self.locked[k] = on
            if not on:
                continue
            if f.kind in ("locked", "free"):
                tau[:, j] = 0.0
            elif f.kind == "torque_limit":
                lim = f.scale * self.limits[j]
                tau[:, j] = np.clip(tau[:, j], -lim, lim)
        return tau

    def sense(self, sim, meas: Measurement) -> Measurement:
        t = sim.time
        out: dict[str, Any] | None = None
        for k, f in enumerate(self.faults):
            if f.kind not in ("encoder_stuck", "encoder_dropout", "imu_dropout"):
                continue
            if not f.active(t):
                self.held[k] = None
                continue
            if out is None:
                out = {
                    g.name: None if getattr(meas, g.name) is None else getattr(meas, g.name).copy()
                    for g in fields(Measurement)
                }
            j, held = self.idx[k], self.held[k]
            if f.kind == "encoder_dropout":
                out["q"][:, j] = 0.0
                out["qd"][:, j] = 0.0
            elif f.kind == "encoder_stuck":
                if held is None:
                    held = self.held[k] = {"q": out["q"][:, j].copy()}
                out["q"][:, j] = held["q"]
                out["qd"][:, j] = 0.0
            else:  # imu_dropout
                if held is None:
                    held = {n: out[n].copy() for n in _IMU_FIELDS if out[n] is not None}
                    if out["qpos"] is not None:
                        held["quat"] = out["qpos"][:, 3:7].copy()
                        held["vel"] = out["qvel"][:, :6].copy()
                    self.held[k] = held
                for n, v in held.items():
                    if n == "quat":
                        out["qpos"][:, 3:7] = v
                    elif n == "vel":
                        out["qvel"][:, :6] = v
                    else:
                        out[n][:] = v
        return meas if out is None else Measurement.trusted(**out)

    def summary(self) -> dict:
        return {"faults": [f.model_dump() for f in self.faults]}
