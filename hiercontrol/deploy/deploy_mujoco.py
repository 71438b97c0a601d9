#!/usr/bin/env python3
"""Run an exported hiercontrol policy on its MuJoCo model with numpy, mujoco and onnxruntime only.

    python deploy_mujoco.py [--cmd-vel 0.5] [--duration 2] [--seed 0] [--out traj.npz] [--realtime]
                            [--no-supervisor] [--fault encoder_dropout:FR_calf@2.0]

Reads ``deploy.yaml`` (JSON), ``policy.onnx``, ``reference.npz`` and ``robot.mjb`` from the
folder it lives in (or ``--bundle DIR``). Every control tick (1 kHz): the state from the
simulator's sensors, the reference of this tick, and the law's torque form (``torque_form`` of
``deploy.yaml``, one of :data:`TORQUE_FORMS`; eq. 2 for the PD family:
``tau = kp (q_ref - q) + kd (qd_ref - qd) + tau_ff + tau_ref``) clamped to the torque limits, on
the parameter set of the leg's phase (stance / swing). Every policy tick (50 Hz): the 67-D
observation and the ONNX graph, which holds hiercontrol's decode of the law and returns its
parameters (``law_outputs``); they act ``latency_ms`` later (the very first ones at once). This
mirrors hiercontrol's ``MultiRateController`` with the ground-truth estimator; on a real robot,
replace ``read_state`` and ``apply_torque``.
``--realtime`` paces the 1 kHz loop by the wall clock and runs the policy in its own thread, as
on a robot computer, and reports the tick jitter (lateness against each tick's deadline, p50,
p99 and max), each tick's work and the overruns (ticks whose work passed the period), the
supervisor's cost per tick and how late the policy's actions came.

The safety supervisor (``supervisor`` of ``deploy.yaml``; null: none) watches every physics
tick and takes the robot over on a fault: hiercontrol's own detectors and safe mode, the files
of ``hiercontrol/supervisor/`` that the bundle carries in ``hiercontrol_supervisor/`` (numpy
only), on the config of ``deploy.yaml`` (checked against the schema beside them). A trip is
logged (reason, tick) with each safe-mode phase, and the summary's ``supervisor`` says when and
why it fired; a body contact once it has is the lying down it commands, not a fall.
``--fault encoder_dropout:JOINT@T[+DUR]`` drills it in simulation: from T s the joint's encoder
reads 0 (position and velocity), as ``hiercontrol run --fault`` does.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import logging
import queue
import re
import sys
import threading
import time
from collections import deque
from pathlib import Path
from types import SimpleNamespace

import mujoco
import numpy as np
import onnxruntime as ort

LEG_OF_JOINT = np.repeat(np.arange(4), 3)


def pd(q, qd, ref, p: dict, form: dict) -> np.ndarray:
    """Eq. 2: tau = kp (q_ref - q) + kd (qd_ref - qd) + tau_ff + tau_ref (offsets in tau_ff)."""
    q_ref, qd_ref, _, tau_ref = ref
    tau = p["kp"] * (q_ref - q)
    tau += p["kd"] * (qd_ref - qd)
    tau += p["tau_ff"]
    tau += tau_ref
    return tau


def cubic_spring(q, qd, ref, p: dict, form: dict) -> np.ndarray:
    """The cubic spring: tau = kp e (1 + (e / e0)^2) + kd (qd_ref - qd) + tau_ff + tau_ref,
    e = q_ref + q_offset - q."""
    q_ref, qd_ref, _, tau_ref = ref
    e = q_ref + p["q_offset"] - q
    tau = p["kp"] * e * (1.0 + (e / form["e0"]) ** 2) + p["kd"] * (qd_ref - qd) + p["tau_ff"]
    tau += tau_ref
    return tau


#: the torque laws this script runs, by ``torque_form["form"]``; the parameters come decoded from
#: the ONNX graph, so a law whose torque is one of these deploys with no code here
TORQUE_FORMS = {"pd": pd, "cubic-spring": cubic_spring}


def torque(q, qd, ref, params: dict, form: dict, limits: np.ndarray) -> np.ndarray:
    """The torque form on the parameter set (index 0 stance, 1 swing) of each leg's phase."""
    swing = ~ref[2][LEG_OF_JOINT]
    p = {k: np.where(swing, v[1], v[0]) for k, v in params.items()}
    tau = TORQUE_FORMS[form["form"]](q, qd, ref, p, form)
    return np.minimum(np.maximum(tau, -limits), limits)


class Bundle:
    """The bundle's files: config, reference tables, ONNX session; the law and observation."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.cfg = json.loads((folder / "deploy.yaml").read_text())
        self.tables = dict(np.load(folder / self.cfg["reference"]["file"]))
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = 1
        self.sess = ort.InferenceSession(
            str(folder / "policy.onnx"), opts, providers=["CPUExecutionProvider"]
        )
        self.limits = np.asarray(self.cfg["torque_limits"], float)
        self.form, self.outputs = self.cfg["torque_form"], self.cfg["law_outputs"]
        if self.form["form"] not in TORQUE_FORMS:
            raise SystemExit(f"torque form {self.form['form']!r} is not one this script runs")
        slices, i = {}, 0
        for name, size in self.cfg["obs_layout"]:
            slices[name] = slice(i, i + size)
            i += size
        self.obs_slices, self.obs_dim = slices, i

    # -- reference ---------------------------------------------------------------------------
    def reference(self, kind: str, cmd_vel: float):
        """A function tick -> (q_ref, qd_ref, stance, tau_ref) for a constant command."""
        t = self.tables
        if kind == "stand" or (kind == "auto" and cmd_vel == 0.0):
            q, qd, st, tau = t["stand_q"], np.zeros(12), np.ones(4, bool), t["stand_tau_ff"]
            return lambda tick: (q, qd, st, tau)
        vx = t["trot_vx"]
        if not vx[0] <= cmd_vel <= vx[-1]:
            raise SystemExit(f"--cmd-vel {cmd_vel} is outside the reference [{vx[0]}, {vx[-1]}]")
        a = int(np.clip(np.searchsorted(vx, cmd_vel, side="right") - 1, 0, vx.size - 2))
        w = (cmd_vel - vx[a]) / (vx[a + 1] - vx[a])
        if w == 1.0:
            a, w = a + 1, 0.0
        rows = {}
        for f in ("q", "qd", "tau_ff"):
            tab = t[f"trot_{f}"]
            rows[f] = tab[a] if w == 0.0 else (1.0 - w) * tab[a] + w * tab[a + 1]
        stance, ticks = t["trot_stance"][a], rows["q"].shape[0]

        def at(tick: int):
            k = tick % ticks
            return rows["q"][k], rows["qd"][k], stance[k], rows["tau_ff"][k]

        return at

    # -- law ---------------------------------------------------------------------------------
    def torque(self, q, qd, ref, params: dict) -> np.ndarray:
        return torque(q, qd, ref, params, self.form, self.limits)

    # -- policy ------------------------------------------------------------------------------
    def observation(self, state: dict, ref, cmd_vel: float) -> np.ndarray:
        g, sl = self.cfg["gait"], self.obs_slices
        w, x, y, z = state["quat"]
        dyaw = 0.0 - np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        q_ref, qd_ref, stance, _ = ref
        obs = np.empty(self.obs_dim)
        obs[sl["base_lin_vel"]] = state["lin_vel"]
        obs[sl["base_ang_vel"]] = state["ang_vel"]
        obs[sl["gravity"]] = state["gravity"]
        obs[sl["cmd_v_xy"]] = (cmd_vel, 0.0)
        obs[sl["cmd_yaw_rate"]] = 0.0
        obs[sl["sin_cos_dyaw"]] = (np.sin(dyaw), np.cos(dyaw))
        obs[sl["period"]] = g["period"]
        obs[sl["stance_ratio"]] = g["stance_ratio"]
        obs[sl["h_torso_ref"]] = g["h_torso_ref"]
        obs[sl["q_ref"]] = q_ref
        obs[sl["qd_ref"]] = qd_ref
        obs[sl["q_err"]] = q_ref - state["q"]
        obs[sl["qd_err"]] = qd_ref - state["qd"]
        obs[sl["stance_pairs"]] = stance[:2]
        return obs

    def act(self, obs: np.ndarray) -> dict:
        """Observation (67,) -> the law's decoded parameters by name, each (2, 12)."""
        return self.act_full(obs)[1]

    def act_full(self, obs: np.ndarray) -> tuple[np.ndarray, dict]:
        """Observation (67,) -> the policy's action (A,) and the law's parameters."""
        action, *out = self.sess.run(
            ["action", *self.outputs], {"obs": obs[None].astype(np.float32)}
        )
        return action[0], {k: v[0] for k, v in zip(self.outputs, out, strict=True)}


class MujocoRobot:
    """The simulated robot: ``read_state`` and ``apply_torque`` are what a real robot swaps."""

    def __init__(self, bundle: Bundle):
        mj = bundle.cfg["mujoco"]
        self.model = mujoco.MjModel.from_binary_path(str(bundle.folder / mj["model"]))
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = bundle.cfg["joint_names"]
        self.qpos_adr = np.array([m.joint(j).qposadr[0] for j in names])
        self.jids = np.array([m.joint(j).id for j in names])

        def span(name: str, count: int = 1) -> slice:
            adr = m.sensor(name).adr[0]
            return slice(adr, adr + m.sensor(name).dim[0] * count)

        self.s_q = span(mj["joint_pos_sensors"][0], 12)
        self.s_qd = span(mj["joint_vel_sensors"][0], 12)
        # the motors' torque readings (a bundle from before they existed has none)
        tau_s = mj.get("joint_torque_sensors")
        self.s_tau = span(tau_s[0], 12) if tau_s else None
        self.s_v, self.s_g = span(mj["base_lin_vel_sensor"]), span(mj["gravity_sensor"])
        imu = mj.get("imu_sensors", {"quat": "imu_quat", "gyro": "gyro", "accel": "accel"})
        self.s_imu = {k: span(name) for k, name in imu.items()}
        # a fall: a robot part other than a foot or a calf touches the world (the library's rule)
        root = m.body_rootid[m.body("base").id]
        robot_body = np.array([m.body_rootid[b] == root and b != 0 for b in range(m.nbody)])
        allowed = np.array([m.body(b).name.endswith(("_foot", "_calf")) for b in range(m.nbody)])
        self.bad_geom = (robot_body & ~allowed)[m.geom_bodyid]
        self.robot_geom = robot_body[m.geom_bodyid]
        self.trunk_geom = (m.body_weldid == m.body_weldid[m.body("base").id])[m.geom_bodyid]
        self.faults: list[SensorFault] = []

    def _touches(self, part: np.ndarray) -> bool:
        """A geom of ``part`` (a per-geom mask) touches the world (not the robot itself)."""
        n = self.data.ncon
        if n == 0:
            return False
        g = self.data.contact.geom[:n]
        hit = (part[g[:, 0]] & ~self.robot_geom[g[:, 1]]) | (
            part[g[:, 1]] & ~self.robot_geom[g[:, 0]]
        )
        return bool(hit.any())

    def fell(self) -> bool:
        return self._touches(self.bad_geom)

    def trunk_touches(self) -> bool:
        """The trunk (the bodies welded to the base) touches the world."""
        return self._touches(self.trunk_geom)

    def reset(self, q: np.ndarray, base_pos) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:3] = base_pos
        self.data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        self.data.qpos[self.qpos_adr] = q
        mujoco.mj_forward(self.model, self.data)

    def read_state(self) -> dict:
        """The sensors (and the simulator's base state, which a robot's estimator gives)."""
        d, s = self.data, self.data.sensordata.copy()
        state = {
            "pos": d.qpos[:3].copy(),
            "quat": d.qpos[3:7].copy(),
            "lin_vel": s[self.s_v],
            "ang_vel": d.qvel[3:6].copy(),
            "gravity": s[self.s_g],
            "q": s[self.s_q],
            "qd": s[self.s_qd],
            "tau": None if self.s_tau is None else s[self.s_tau],
            **{f"imu_{k}": s[sl] for k, sl in self.s_imu.items()},
        }
        for f in self.faults:
            f.sense(d.time, state)
        return state

    def apply_torque(self, tau: np.ndarray) -> None:
        for f in self.faults:
            tau = f.act(self, tau)
        self.data.ctrl[:12] = tau
        mujoco.mj_step2(self.model, self.data)
        mujoco.mj_step1(self.model, self.data)


class SensorFault:
    """``--fault encoder_dropout:JOINT@T[+DUR]``: the joint's encoder reads 0 (position and
    velocity) over [T, T + DUR); ``locked:JOINT@T[+DUR]``: the joint held where it was at T,
    its motor delivering nothing (a jammed gearbox), as ``hiercontrol run --fault`` (drills of
    the supervisor in simulation; a robot has no such flag)."""

    KINDS = ("encoder_dropout", "locked")

    def __init__(self, text: str, joint_names: list[str]):
        m = re.fullmatch(r"\s*(\w+):(\w+)@([^+]+)(?:\+(.+))?\s*", text)
        if not m or m.group(1) not in self.KINDS:
            kinds = ", ".join(self.KINDS)
            raise SystemExit(f"--fault {text!r}: expected KIND:JOINT@T[+DUR], KIND one of "
                             f"{kinds}, e.g. encoder_dropout:FR_calf@2.0")  # fmt: skip
        kind, joint, t, dur = m.groups()
        short = [j.removesuffix("_joint") for j in joint_names]
        if joint.removesuffix("_joint") not in short:
            raise SystemExit(f"--fault {text!r}: joint must be one of {', '.join(short)}")
        try:
            self.start, self.duration = float(t), None if dur is None else float(dur)
        except ValueError:
            raise SystemExit(f"--fault {text!r}: T and DUR must be numbers") from None
        self.kind, self.joint = kind, short.index(joint.removesuffix("_joint"))
        self.text = text

    def active(self, t: float) -> bool:
        return t >= self.start - 1e-9 and (self.duration is None or t < self.start + self.duration)

    def sense(self, t: float, state: dict) -> None:
        if self.kind == "encoder_dropout" and self.active(t):
            state["q"][self.joint] = 0.0
            state["qd"][self.joint] = 0.0

    def act(self, robot: MujocoRobot, tau: np.ndarray) -> np.ndarray:
        """The torques the motors deliver: none on a locked joint, held by its limits (a range
        of 1 mrad about where it stopped, the stiffest stable limit: the library's rule)."""
        if self.kind != "locked":
            return tau
        m, jid = robot.model, robot.jids[self.joint]
        on = self.active(robot.data.time)
        if on and not getattr(self, "_held", False):
            self._range0 = (m.jnt_range[jid].copy(), int(m.jnt_limited[jid]),
                            m.jnt_solref[jid].copy())  # fmt: skip
            q = float(robot.data.qpos[robot.qpos_adr[self.joint]])
            m.jnt_range[jid] = (q - 1e-3, q + 1e-3)
            m.jnt_limited[jid] = 1
            m.jnt_solref[jid] = (2 * m.opt.timestep, 1.0)
            self._held = True
        elif not on and getattr(self, "_held", False):
            m.jnt_range[jid], m.jnt_limited[jid], m.jnt_solref[jid] = self._range0
            self._held = False
        if on:
            tau = tau.copy()
            tau[self.joint] = 0.0
        return tau


#: the folder of the supervisor's code in a bundle (``hiercontrol/supervisor/``'s portable files)
SUPERVISOR_PACKAGE = "hiercontrol_supervisor"


def load_supervisor_code(folder: Path):
    """The bundle's copy of hiercontrol's supervisor modules, imported from ``folder``."""
    init = folder / "__init__.py"
    if not init.is_file():
        raise SystemExit(f"{folder}: the bundle's supervisor code is missing (re-export it)")
    for name in [n for n in sys.modules if n.split(".")[0] == SUPERVISOR_PACKAGE]:
        del sys.modules[name]  # another bundle's copy
    spec = importlib.util.spec_from_file_location(
        SUPERVISOR_PACKAGE, init, submodule_search_locations=[str(folder)]
    )
    assert spec is not None and spec.loader is not None
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[SUPERVISOR_PACKAGE] = pkg
    spec.loader.exec_module(pkg)
    return SimpleNamespace(**{m: importlib.import_module(f"{SUPERVISOR_PACKAGE}.{m}")
                              for m in ("core", "schema", "safe_mode")})  # fmt: skip


class SupervisedMujoco:
    """What the supervisor reads of the robot (its ``SupervisedRobot``): joint names, ranges
    and torque limits from ``deploy.yaml``, the feet's kinematics from the MuJoCo model."""

    def __init__(self, bundle: Bundle, model):
        cfg, self.model = bundle.cfg, model
        self.joint_names = tuple(cfg["joint_names"])
        self.q_lower = np.asarray(cfg["joint_range"]["lower"], float)
        self.q_upper = np.asarray(cfg["joint_range"]["upper"], float)
        self.torque_limits = bundle.limits
        self.foot_radius = float(cfg["foot_radius"])
        self.qpos_adr = np.array([model.joint(j).qposadr[0] for j in self.joint_names])
        self.feet = [model.body(f).id for f in cfg["mujoco"]["foot_bodies"]]

    def foot_kinematics(self):
        """Canonical joint angles (12,) -> the foot centres (4, 3) in the base frame."""
        data = mujoco.MjData(self.model)
        data.qpos[3] = 1.0  # the base at the origin, upright

        def feet(q: np.ndarray) -> np.ndarray:
            data.qpos[self.qpos_adr] = q
            mujoco.mj_kinematics(self.model, data)
            return data.xpos[self.feet]

        return feet


def _params(params: dict) -> SimpleNamespace:
    """The law's parameters as the supervisor reads them (``LawParams``' fields, (1, 2, 12))."""
    zero = np.zeros((1, 2, 12))
    return SimpleNamespace(**{k: params[k][None] if k in params else zero
                              for k in ("kp", "kd", "tau_ff", "q_offset")})  # fmt: skip


class Safety:
    """The supervisor of ``deploy.yaml`` on this loop: hiercontrol's ``SupervisorCore`` (the
    bundle's copy) fed the signals ``MultiRateController`` hands it, for one robot."""

    def __init__(self, bundle: Bundle, robot: MujocoRobot):
        spec = bundle.cfg["supervisor"]
        folder = bundle.folder / spec.get("code", SUPERVISOR_PACKAGE)
        code = load_supervisor_code(folder)
        if spec.get("schema_version") != code.schema.SCHEMA_VERSION:
            raise SystemExit(f"deploy.yaml supervisor.schema_version "
                             f"{spec.get('schema_version')!r}: this bundle's supervisor reads "
                             f"version {code.schema.SCHEMA_VERSION}")  # fmt: skip
        schema = json.loads((folder / "config.schema.json").read_text())
        try:
            config = code.schema.check(spec.get("config", {}), schema)
            self.core = code.core.SupervisorCore(SupervisedMujoco(bundle, robot.model), config)
        except ValueError as e:  # the config's check, or the safe mode's on this robot
            why = str(e) if str(e).startswith("supervisor.") else f"supervisor.config.{e}"
            raise SystemExit(f"deploy.yaml: {why}") from None
        self.lying_down = code.safe_mode.lying_down
        r = bundle.cfg["rates"]
        # hiercontrol's Rates: physics_dt = 1 / physics_hz, the same float
        dt, dec = 1.0 / r["physics_hz"], r["physics_hz"] // r["policy_hz"]
        self.rates = SimpleNamespace(physics_dt=dt, policy_decimation=dec)
        self.phases: dict[str, int] = {}
        self.seen: tuple = (None, None)
        self.action: tuple = (None, None)

    @staticmethod
    def _meas(state: dict) -> SimpleNamespace:
        tau = state.get("tau")
        return SimpleNamespace(q=state["q"][None], qd=state["qd"][None],
                               tau=None if tau is None else tau[None],
                               imu_quat=state["imu_quat"][None], gyro=state["imu_gyro"][None],
                               accel=state["imu_accel"][None], num_envs=1)  # fmt: skip

    def reset(self, meas: dict) -> None:
        self.core.reset(self._meas(meas), self.rates)
        self.phases = {}

    @property
    def tripped(self) -> bool:
        return bool(self.core.tripped[0])

    def step(self, i: int, meas: dict, state: dict, ref, params: dict, action, tau, age: int):
        """The torques (12,) to apply at physics tick ``i``: ``tau`` until it trips."""
        # one object per parameter set and per action, as the controller's: the non-finite
        # check looks at them again only when they change
        if params is not self.seen[0]:
            self.seen = (params, _params(params))
        if action is not self.action[0]:
            self.action = (action, None if action is None else action[None])
        dt = self.rates.physics_dt
        est = SimpleNamespace(
            base_pos=state["pos"][None], base_quat=state["quat"][None],
            base_lin_vel=state["lin_vel"][None], base_ang_vel=state["ang_vel"][None],
            gravity=state["gravity"][None], q=state["q"][None], qd=state["qd"][None],
        )  # fmt: skip
        tick = SimpleNamespace(
            tick=i, time=i * dt, meas=self._meas(meas), state=est,
            ref=SimpleNamespace(q=ref[0][None], qd=ref[1][None], stance=np.asarray(ref[2])[None],
                                tau_ff=ref[3][None]),
            params=self.seen[1], action=self.action[1], tau=tau[None], policy_age=age,
            estimator=None,
        )  # fmt: skip
        out = self.core.step(tick)
        if self.tripped:
            phase = self.core.phase(0, i)
            if phase not in self.phases:
                self.phases[phase] = i
                print(f"supervisor: safe mode {phase} from tick {i} (t={i * dt:.3f} s)",
                      file=sys.stderr)  # fmt: skip
        return out[0]

    def fell(self, robot: MujocoRobot) -> bool:
        """A contact of the body with the world, unless it is the safe mode lying down."""
        if not robot.fell():
            return False
        if not self.tripped:
            return True
        d = robot.data
        x, y = d.qpos[4:6]
        cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # the body z axis's world z component
        return not self.lying_down(cos_tilt, -float(d.qvel[2]), robot.trunk_touches())

    def record(self) -> dict:
        return {**self.core.record(0), "phases": dict(self.phases)}

    def command_scale(self) -> float:
        """The share of the command the policy runs on next (below 1 in a policy stop)."""
        s = self.core.command_scale()
        return 1.0 if s is None else float(s[0])


class Commander:
    """The forward command and its reference, scaled down by the supervisor's policy stop (the
    reference rebuilt for each new command: the trot tables at that speed, as the library's
    trot reference queried with a lower command)."""

    def __init__(self, bundle: Bundle, kind: str, cmd_vel: float, safety: Safety | None):
        self.bundle, self.safety, self.cmd_vel = bundle, safety, cmd_vel
        self.kind = "trot" if kind == "auto" and cmd_vel != 0.0 else kind
        self.scale, self.cmd = 1.0, cmd_vel
        self.ref_at = bundle.reference(kind, cmd_vel)

    def update(self) -> None:
        """Before a control tick: follow the supervisor's scale."""
        if self.safety is None:
            return
        s = self.safety.command_scale()
        if s != self.scale:
            vx = self.bundle.tables["trot_vx"]  # a grid without 0 stops at its slowest speed
            self.scale = s
            self.cmd = self.cmd_vel * s
            if self.kind == "trot":
                self.cmd = float(np.clip(self.cmd, vx[0], vx[-1]))
            self.ref_at = self.bundle.reference(self.kind, self.cmd)


def make_safety(bundle: Bundle, robot: MujocoRobot, supervise: bool) -> Safety | None:
    """The bundle's supervisor, None where ``deploy.yaml`` has none or ``supervise`` is off."""
    return Safety(bundle, robot) if supervise and bundle.cfg.get("supervisor") else None


class Trajectory:
    """Base pose and joint angles at every policy tick (and at a fall), from the start's x."""

    def __init__(self, robot: MujocoRobot):
        self.x0 = float(robot.data.qpos[0])
        self.t: list[float] = []
        self.base: list[np.ndarray] = []
        self.q: list[np.ndarray] = []
        self.tau: list[np.ndarray] = []  # the torques applied, every physics tick

    def record(self, robot: MujocoRobot) -> None:
        d = robot.data
        self.t.append(d.time)
        self.base.append(d.qpos[:7].copy())
        self.q.append(d.qpos[robot.qpos_adr].copy())

    def arrays(self, fell: bool) -> dict:
        return {"t": np.array(self.t), "base": np.array(self.base), "q": np.array(self.q),
                "tau": np.array(self.tau).reshape(-1, 12), "x0": self.x0, "fell": fell}  # fmt: skip


def run(
    bundle: Bundle,
    cmd_vel: float,
    duration: float,
    seed: int = 0,
    reference: str = "auto",
    faults: tuple[str, ...] = (),
    supervise: bool = True,
):
    """Run ``duration`` s; returns the base position and joint angles at every policy tick, the
    torques at every physics tick and, with a supervisor, its ``supervisor`` record."""
    r = bundle.cfg["rates"]
    cdec = r["physics_hz"] // r["control_hz"]
    pdec = r["physics_hz"] // r["policy_hz"]
    lag = r["latency_steps"]
    rng = np.random.default_rng(seed)
    noise = bundle.cfg["init_joint_noise"]
    robot = MujocoRobot(bundle)
    robot.faults = [SensorFault(f, bundle.cfg["joint_names"]) for f in faults]
    safety = make_safety(bundle, robot, supervise)
    command = Commander(bundle, reference, cmd_vel, safety)
    q0 = command.ref_at(0)[0] + rng.uniform(-noise, noise, 12)
    robot.reset(q0, (0.0, 0.0, bundle.cfg["gait"]["h_torso_ref"]))
    pending: deque = deque()
    params: dict = {}  # set at tick 0: the first action acts at once
    tau, fresh, action, delivered = np.zeros(12), True, None, 0
    traj, fell = Trajectory(robot), False
    meas = robot.read_state()
    if safety is not None:
        safety.reset(meas)
    for i in range(round(duration * r["physics_hz"])):
        if i > 0:
            meas = robot.read_state()
        if i % cdec == 0:
            state = meas
            command.update()
            ref = command.ref_at(i // cdec)
            if i % pdec == 0:
                obs = bundle.observation(state, ref, command.cmd)
                action, new = bundle.act_full(obs)
                pending.append((i + (0 if fresh else lag), new))
                fresh, delivered = False, i
            while pending and pending[0][0] <= i:
                params = pending.popleft()[1]
            tau = bundle.torque(state["q"], state["qd"], ref, params)
        out = tau if safety is None else safety.step(i, meas, state, ref, params, action, tau,
                                                     i - delivered)  # fmt: skip
        robot.apply_torque(out)
        traj.tau.append(out)
        fell = robot.fell() if safety is None else safety.fell(robot)
        if (i + 1) % pdec == 0 or fell:
            traj.record(robot)
        if fell:
            break
    res = traj.arrays(fell)
    if safety is not None:
        res["supervisor"] = safety.record()
    return res


def summary(res: dict) -> dict:
    """What a run did: time, distance, mean forward velocity, lowest torso height, fall."""
    t = float(res["t"][-1]) if len(res["t"]) else 0.0
    dist = float(res["base"][-1, 0] - res["x0"]) if len(res["t"]) else 0.0
    out = {"sim_time": t, "distance": dist, "mean_forward_velocity": dist / t if t else 0.0,
           "min_torso_height": float(res["base"][:, 2].min()) if len(res["t"]) else None,
           "fell": bool(res["fell"])}  # fmt: skip
    out["supervisor"] = res.get("supervisor")  # None: no supervisor
    return out


def run_realtime(
    bundle: Bundle,
    cmd_vel: float,
    duration: float,
    seed: int = 0,
    reference: str = "auto",
    faults: tuple[str, ...] = (),
    supervise: bool = True,
) -> dict:
    """``run`` paced by the wall clock, the policy in its own thread; returns jitter figures.

    The control loop never waits for the policy: each policy tick hands the observation to the
    policy thread, whose decoded action is due ``latency_ms`` later (the first one is computed
    before the clock starts, so it acts at once); an action that is not there when due is
    counted as late and the law keeps the previous parameters until it arrives. The
    supervisor's policy age runs from the tick an action came back.
    """
    r = bundle.cfg["rates"]
    cdec = r["physics_hz"] // r["control_hz"]
    pdec = r["physics_hz"] // r["policy_hz"]
    lag, dt = r["latency_steps"], 1.0 / r["physics_hz"]
    rng = np.random.default_rng(seed)
    noise = bundle.cfg["init_joint_noise"]
    robot = MujocoRobot(bundle)
    robot.faults = [SensorFault(f, bundle.cfg["joint_names"]) for f in faults]
    safety = make_safety(bundle, robot, supervise)
    command = Commander(bundle, reference, cmd_vel, safety)
    ref_at = command.ref_at
    robot.reset(ref_at(0)[0] + rng.uniform(-noise, noise, 12),
                (0.0, 0.0, bundle.cfg["gait"]["h_torso_ref"]))  # fmt: skip
    jobs: queue.Queue = queue.Queue()
    # (due tick, (action, params), compute seconds), appended by the policy thread
    done: deque = deque()

    def policy_loop() -> None:
        while (job := jobs.get()) is not None:
            due, obs = job
            t0 = time.perf_counter()
            out = bundle.act_full(obs)
            done.append((due, out, time.perf_counter() - t0))

    worker = threading.Thread(target=policy_loop, daemon=True)
    worker.start()
    state, ref = robot.read_state(), ref_at(0)
    action, params = bundle.act_full(bundle.observation(state, ref, cmd_vel))
    if safety is not None:
        safety.reset(state)
    steps = round(duration * r["physics_hz"])
    late, compute, waiting = 0, [], {}
    lateness, work, sup_ns = np.zeros(steps), np.zeros(steps), np.zeros(steps)
    tau, delivered, meas = np.zeros(12), 0, state
    traj, fell = Trajectory(robot), False
    start = time.perf_counter()
    for i in range(steps):
        deadline = start + i * dt
        while (now := time.perf_counter()) < deadline:
            if deadline - now > 2e-4:
                time.sleep(deadline - now - 1.5e-4)
        lateness[i] = now - deadline
        if i > 0:
            meas = robot.read_state()
        if i % cdec == 0:
            state = meas
            command.update()
            ref = command.ref_at(i // cdec)
            if i % pdec == 0 and i > 0:
                jobs.put((i + lag, bundle.observation(state, ref, command.cmd)))
                waiting[i + lag] = True
            while done:
                due, (action, params), secs = done.popleft()
                waiting.pop(due, None)
                compute.append(secs)
                late += due < i  # it came after its tick
                delivered = i
            late += sum(1 for due in waiting if due == i)  # due now, not there yet
            tau = bundle.torque(state["q"], state["qd"], ref, params)
        if safety is None:
            out = tau
        else:
            t0 = time.perf_counter_ns()
            out = safety.step(i, meas, state, ref, params, action, tau, i - delivered)
            sup_ns[i] = time.perf_counter_ns() - t0
        robot.apply_torque(out)
        traj.tau.append(out)
        fell = robot.fell() if safety is None else safety.fell(robot)
        if (i + 1) % pdec == 0 or fell:
            traj.record(robot)
        work[i] = time.perf_counter() - now
        if fell:
            break
    n = i + 1
    lateness, work, sup_us = lateness[:n], work[:n], sup_ns[:n] / 1000.0
    wall = time.perf_counter() - start
    jobs.put(None)
    worker.join(timeout=1.0)
    us = 1e6
    rec = traj.arrays(fell)
    if safety is not None:
        rec["supervisor"] = safety.record()
    return {
        **summary(rec),
        "trajectory": rec,
        "wall_time": wall,
        "tick_lateness_median_us": float(np.median(lateness) * us),
        "tick_lateness_p99_us": float(np.percentile(lateness, 99) * us),
        "tick_lateness_max_us": float(lateness.max() * us),
        "tick_work_median_us": float(np.median(work) * us),
        "tick_work_p99_us": float(np.percentile(work, 99) * us),
        # a tick whose work (sensors, law, supervisor, physics) passed the period
        "overruns": int((work > dt).sum()),
        **(
            {
                "supervisor_median_us": float(np.median(sup_us)),
                "supervisor_p99_us": float(np.percentile(sup_us, 99)),
                "supervisor_max_us": float(sup_us.max()),
            }
            if safety is not None
            else {}
        ),
        "policy_compute_median_us": float(np.median(compute) * us) if compute else None,
        "policy_compute_p99_us": float(np.percentile(compute, 99) * us) if compute else None,
        "late_actions": int(late),
        "actions": len(compute) + 1,
    }


def main(argv=None) -> int:
    """Command line: run the bundle, print a JSON summary, optionally save the trajectory."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--bundle", default=str(Path(__file__).resolve().parent))
    p.add_argument("--cmd-vel", type=float, default=0.5, help="forward command, m/s")
    p.add_argument("--reference", default="auto", choices=("auto", "trot", "stand"))
    p.add_argument("--duration", type=float, default=10.0, help="s")
    p.add_argument("--seed", type=int, default=0, help="initial joint perturbation")
    p.add_argument("--out", help="write the trajectory (.npz)")
    p.add_argument(
        "--realtime", action="store_true", help="wall-clock paced, policy in its own thread"
    )
    p.add_argument("--no-supervisor", action="store_true",
                   help="without the bundle's safety supervisor (deploy.yaml's)")  # fmt: skip
    p.add_argument("--fault", action="append", default=[], metavar="encoder_dropout:JOINT@T[+DUR]",
                   help="drill the supervisor in simulation: the joint's encoder reads 0 from T "
                   "s (for DUR s), as hiercontrol run --fault; repeatable")  # fmt: skip
    args = p.parse_args(argv)
    log = logging.getLogger(SUPERVISOR_PACKAGE)  # the supervisor's trips, one line each
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        log.addHandler(handler)
        log.propagate = False
    bundle = Bundle(Path(args.bundle))
    faults, supervise = tuple(args.fault), not args.no_supervisor
    if args.realtime:
        out = run_realtime(bundle, args.cmd_vel, args.duration, args.seed, args.reference,
                           faults, supervise)  # fmt: skip
        res = out.pop("trajectory")
    else:
        res = run(bundle, args.cmd_vel, args.duration, args.seed, args.reference, faults, supervise)
        out = summary(res)
    if args.out:
        np.savez(args.out, **{k: v for k, v in res.items() if k != "supervisor"})
        out["out"] = args.out
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
