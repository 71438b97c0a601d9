"""One robot in MuJoCo, stepped at the physics rate with joint torques as input."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from hiercontrol.robots import Robot
from hiercontrol.types import Measurement

#: Runaway limits, far outside anything a walking A1 does (its motors top out near 21 rad/s;
#: a base tumbling down a step stays under 10 m/s and 30 rad/s). Training's window runner uses
#: the same joint-speed limit (``WindowRunner.max_joint_speed``).
MAX_JOINT_SPEED = 100.0  # rad/s
MAX_BASE_SPEED = 20.0  # m/s
MAX_BASE_ANG_SPEED = 100.0  # rad/s

_WARNINGS = (
    (mujoco.mjtWarning.mjWARN_BADQACC, "qacc"),
    (mujoco.mjtWarning.mjWARN_BADQVEL, "qvel"),
    (mujoco.mjtWarning.mjWARN_BADQPOS, "qpos"),
)
_WARNING_IDS = tuple(int(k) for k, _ in _WARNINGS)
# the quick check's squared speed limits, a margin under the exact check's norms
_BASE_SPEED2 = (MAX_BASE_SPEED * (1 - 1e-9)) ** 2
_BASE_ANG_SPEED2 = (MAX_BASE_ANG_SPEED * (1 - 1e-9)) ** 2


class SimulationDiverged(RuntimeError):
    """MuJoCo produced a non-finite or runaway state, raised an instability warning, or reset
    the state by itself. ``reason`` says which."""

    def __init__(self, reason: str, time: float = float("nan")):
        super().__init__(f"simulation diverged at t={time:.3f} s: {reason}")
        self.reason = reason
        self.time = time


class Simulation:
    """A :class:`Robot` on a course; reads sensors into a batch-of-one :class:`Measurement`.

    Torques go to the ``motor_*`` actuators; the ``kp_*``/``kd_*`` actuators stay at 0 here
    (they serve the batched in-MuJoCo path). Falls are contacts of the world with any robot geom
    other than a foot or a calf (the paper's termination).
    """

    def __init__(self, robot: Robot, spec: mujoco.MjSpec | None = None):
        self.robot = robot
        self.spec = spec if spec is not None else robot.mj_spec()
        self.model = self.spec.compile()
        self.data = mujoco.MjData(self.model)
        self._steps = 0  # physics steps since the last reset (see divergence())
        m = self.model

        def span(name: str, count: int = 1) -> slice:
            adr = m.sensor(name).adr[0]
            return slice(adr, adr + m.sensor(name).dim[0] * count)

        # measure() copies sensordata, qpos and qvel into one buffer; the fields are its views
        ns = m.nsensordata
        self._spans = (
            ("imu_quat", span("imu_quat")),
            ("gyro", span("gyro")),
            ("accel", span("accel")),
            ("q", span(f"q_{robot.joint_names[0]}", 12)),
            ("qd", span(f"qd_{robot.joint_names[0]}", 12)),
            ("foot_force", span(f"touch_{robot.foot_names[0]}", 4)),
            ("tau", span(f"tau_{robot.joint_names[0]}", 12)),
            ("true_lin_vel", span("true_lin_vel")),
            ("true_gravity", span("true_gravity")),
            ("qpos", slice(ns, ns + m.nq)),
            ("qvel", slice(ns + m.nq, ns + m.nq + m.nv)),
        )
        # qpos/qvel addresses of the canonical joints (the free joint comes first)
        self.qpos_adr = np.array([m.joint(j).qposadr[0] for j in robot.joint_names])
        self.qvel_adr = np.array([m.joint(j).dofadr[0] for j in robot.joint_names])
        robot_body = np.zeros(m.nbody, bool)
        base = m.body("base").id
        for b in range(m.nbody):
            robot_body[b] = m.body_rootid[b] == m.body_rootid[base] and b != 0
        allowed = np.zeros(m.nbody, bool)
        for leg in ("FR", "FL", "RR", "RL"):
            allowed[m.body(f"{leg}_foot").id] = allowed[m.body(f"{leg}_calf").id] = True
        self._bad_geom = (robot_body & ~allowed)[m.geom_bodyid]
        self._robot_geom = robot_body[m.geom_bodyid]
        self._trunk_geom = (m.body_weldid == m.body_weldid[base])[m.geom_bodyid]
        # per-step checks on Python values: a dozen numpy calls on 20 numbers cost more
        self._qvel_adr_l = self.qvel_adr.tolist()
        self._bad_geom_l, self._robot_geom_l = self._bad_geom.tolist(), self._robot_geom.tolist()

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(
        self, q: np.ndarray, base_pos: np.ndarray, base_quat: np.ndarray | None = None
    ) -> Measurement:
        """Place the robot at rest: joints ``q`` (12,) canonical, base at ``base_pos``."""
        mujoco.mj_resetData(self.model, self.data)
        self._steps = 0  # physics steps since the reset: MuJoCo's own reset shows in the clock
        self.data.qpos[:3] = base_pos
        self.data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0) if base_quat is None else base_quat
        self.data.qpos[self.qpos_adr] = q
        mujoco.mj_forward(self.model, self.data)
        return self.measure()

    def measure(self) -> Measurement:
        """Sensors now (batch of one), with the privileged truth for the ground-truth estimator."""
        d = self.data
        buf = np.concatenate((d.sensordata, d.qpos, d.qvel))[None]
        return Measurement.trusted(**{name: buf[:, sl] for name, sl in self._spans})

    def step(self, tau: np.ndarray) -> None:
        """One physics step with torques ``tau`` (1, 12) or (12,).

        Split as ``mj_step2`` then ``mj_step1`` so that afterwards the position and velocity
        sensors describe the new state: after a plain ``mj_step`` they would still describe the
        state before it, a hidden 1 ms encoder delay. Touch and accelerometer readings come from
        the step just taken.
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape not in ((12,), (1, 12)):
            raise ValueError(f"tau must have shape (1, 12) or (12,), got {tau.shape}")
        self.data.ctrl[:12] = tau.reshape(12)
        mujoco.mj_step2(self.model, self.data)
        mujoco.mj_step1(self.model, self.data)
        self._steps += 1

    def divergence(self) -> str | None:
        """Why the state is not physics any more, or None: a non-finite qpos/qvel, a MuJoCo
        instability warning (bad qpos, qvel or qacc: MuJoCo then resets the state itself), a
        clock that disagrees with the steps taken (that reset), or a runaway joint speed
        (> :data:`MAX_JOINT_SPEED`), base speed (> :data:`MAX_BASE_SPEED`) or base angular
        speed (> :data:`MAX_BASE_ANG_SPEED`). Cheap enough for every physics step."""
        if self._quiet():
            return None
        d, m = self.data, self.model
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return "non-finite state"
        w = d.warning
        for kind, name in _WARNINGS:
            if w[kind].number > 0:
                return f"MuJoCo warning: bad {name} at dof {w[kind].lastinfo} (state reset)"
        if abs(d.time - self._steps * m.opt.timestep) > 0.5 * m.opt.timestep:
            return "MuJoCo reset the state by itself"
        qd = np.abs(d.qvel[self.qvel_adr])
        j = int(qd.argmax())
        if qd[j] > MAX_JOINT_SPEED:
            return f"runaway joint speed {qd[j]:.3g} rad/s at {self.robot.joint_names[j]}"
        v = float(np.linalg.norm(d.qvel[:3]))
        if v > MAX_BASE_SPEED:
            return f"runaway base speed {v:.3g} m/s"
        wb = float(np.linalg.norm(d.qvel[3:6]))
        if wb > MAX_BASE_ANG_SPEED:
            return f"runaway base angular speed {wb:.3g} rad/s"
        return None

    def _quiet(self) -> bool:
        """None of :meth:`divergence`'s findings, surely (a finite sum has finite terms; the
        speeds with a margin): the common case, decided on Python floats."""
        d = self.data
        qv = d.qvel.tolist()
        if not math.isfinite(sum(d.qpos.tolist()) + sum(qv)):
            return False
        number = d.warning.number.tolist()
        if any(number[k] for k in _WARNING_IDS):
            return False
        dt = self.model.opt.timestep
        if abs(d.time - self._steps * dt) > 0.5 * dt:
            return False
        if max(abs(qv[a]) for a in self._qvel_adr_l) > MAX_JOINT_SPEED:
            return False
        vx, vy, vz, wx, wy, wz = qv[:6]
        return (vx * vx + vy * vy + vz * vz <= _BASE_SPEED2
                and wx * wx + wy * wy + wz * wz <= _BASE_ANG_SPEED2)  # fmt: skip

    def check_diverged(self) -> None:
        """Raise :class:`SimulationDiverged` (with the reason) when :meth:`divergence` finds
        one."""
        reason = self.divergence()
        if reason is not None:
            raise SimulationDiverged(reason, float(self.data.time))

    def body_contacts(self) -> list[str]:
        """Names of the robot's bodies other than feet and calves that touch the world."""
        m, d = self.model, self.data
        out: list[str] = []
        for g1, g2 in d.contact.geom[: d.ncon]:
            for a, b in ((g1, g2), (g2, g1)):
                name = m.body(m.geom_bodyid[a]).name
                if self._bad_geom[a] and not self._robot_geom[b] and name not in out:
                    out.append(name)
        return out

    def trunk_touches(self) -> bool:
        """The trunk (the bodies welded to the base) touches the world."""
        if self.data.ncon == 0:
            return False
        g = self.data.contact.geom[: self.data.ncon]
        g1, g2 = g[:, 0], g[:, 1]
        hit = (self._trunk_geom[g1] & ~self._robot_geom[g2]) | (
            self._trunk_geom[g2] & ~self._robot_geom[g1]
        )
        return bool(hit.any())

    def fell(self) -> bool:
        """Any robot part other than a foot or calf touches the world."""
        ncon = self.data.ncon
        if ncon == 0:
            return False
        bad, robot = self._bad_geom_l, self._robot_geom_l
        return any((bad[a] and not robot[b]) or (bad[b] and not robot[a])
                   for a, b in self.data.contact.geom[:ncon].tolist())  # fmt: skip
