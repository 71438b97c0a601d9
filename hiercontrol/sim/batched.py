"""N robots in MuJoCo, one MjModel each, stepped in windows of open-loop controls on all cores.

An affine joint law (``tau = bias - kp q - kd qd``) is fully known over a policy window except
for q and qd, so its 20 control rows are computed in numpy for all envs at once and
``mujoco.rollout`` runs the window natively with the law inside MuJoCo (three actuators per
joint, see ``Robot.mj_spec``). Non-affine laws take the generic path: one rollout step at a
time with the torque computed in numpy in between.
"""

from __future__ import annotations

import copy
import os

import mujoco
import numpy as np
from mujoco import rollout

from hiercontrol.robots import Robot
from hiercontrol.xp import Array, const, namespace

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


class BatchedSim:
    """A batch of ``num_envs`` simulations of ``robot`` compiled once from ``spec``.

    Each env owns a deep copy of the compiled model, so terrain and domain randomisation can be
    written per env. The physics state lives in ``self.state`` (N, nstate) (time, qpos, qvel).
    """

    def __init__(
        self,
        robot: Robot,
        num_envs: int,
        spec: mujoco.MjSpec | None = None,
        nthread: int | None = None,
    ):
        if num_envs <= 0:
            raise ValueError(f"num_envs must be > 0, got {num_envs}")
        self.robot = robot
        self.num_envs = num_envs
        self.nominal = (spec if spec is not None else robot.mj_spec()).compile()
        m = self.nominal
        self.models = [copy.deepcopy(m) for _ in range(num_envs)]
        self.nthread = nthread or min(os.cpu_count() or 1, num_envs)
        self.datas = [mujoco.MjData(m) for _ in range(self.nthread)]
        self._rollout = rollout.Rollout(nthread=self.nthread)
        self.nstate = mujoco.mj_stateSize(m, STATE_SPEC)
        self.state = np.zeros((num_envs, self.nstate))
        self.qpos = slice(1, 1 + m.nq)
        self.qvel = slice(1 + m.nq, 1 + m.nq + m.nv)
        self.joint_qpos = 1 + np.array([m.joint(j).qposadr[0] for j in robot.joint_names])
        self.joint_qvel = 1 + m.nq + np.array([m.joint(j).dofadr[0] for j in robot.joint_names])
        self.dt = float(m.opt.timestep)
        self.last_sensordata = np.zeros((num_envs, m.nsensordata))

    def reset_envs(self, env_ids: np.ndarray, q: np.ndarray, base_pos: np.ndarray) -> None:
        """Put envs ``env_ids`` at rest: joints ``q`` (n, 12), base ``base_pos`` (n, 3), level."""
        data = self.datas[0]
        for k, i in enumerate(env_ids):
            model = self.models[i]
            mujoco.mj_resetData(model, data)
            data.qpos[:3] = base_pos[k]
            data.qpos[self.joint_qpos - 1] = q[k]
            mujoco.mj_forward(model, data)
            mujoco.mj_getState(model, data, self.state[i], STATE_SPEC)
            self.last_sensordata[i] = data.sensordata

    def run(self, control: np.ndarray, env_ids: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """Roll envs forward by ``control`` (n, S, nu) and advance ``self.state``.

        Returns states (n, S, nstate) after each step and sensordata (n, S, nsensordata);
        a step's sensors describe the state *before* it (MuJoCo computes them inside the step).
        """
        ids = np.arange(self.num_envs) if env_ids is None else env_ids
        models = self.models if env_ids is None else [self.models[i] for i in ids]
        control = np.ascontiguousarray(control, dtype=np.float64)
        if control.shape[0] != len(ids) or control.shape[2] != self.nominal.nu:
            raise ValueError(
                f"control must be ({len(ids)}, S, {self.nominal.nu}), got {control.shape}"
            )
        n, steps = control.shape[:2]
        # shapes are checked here, so rollout's per-model Python checks (mj_stateSize for every
        # model, every call) are skipped; fresh outputs: callers keep them past the next window
        states = np.empty((n, steps, self.nstate))
        sens = np.empty((n, steps, self.nominal.nsensordata))
        self._rollout.rollout(
            models, self.datas, np.ascontiguousarray(self.state[ids]), control,
            control_spec=mujoco.mjtState.mjSTATE_CTRL.value, skip_checks=True, nstep=steps,
            state=states, sensordata=sens,
        )  # fmt: skip
        self.state[ids] = states[:, -1]
        self.last_sensordata[ids] = sens[:, -1]
        return states, sens

    def affine_controls(self, kp: Array, kd: Array, bias: Array) -> Array:
        """Controls (N, S, 36) for the motor/kp/kd actuators from (N, S, 12) law coefficients
        (numpy, or torch on the Warp device path)."""
        return namespace(kp).concat([bias, kp, kd], axis=-1)

    def torque_controls(self, tau: np.ndarray) -> np.ndarray:
        """Controls (..., 36) applying torques ``tau`` (..., 12) through the motors alone."""
        out = np.zeros(tau.shape[:-1] + (36,))
        out[..., :12] = tau
        return out

    def joint_state(self, states: Array) -> tuple[Array, Array]:
        """Joint positions and velocities (..., 12) of states (..., nstate); numpy or torch."""
        qpos, qvel = const(self.joint_qpos, states), const(self.joint_qvel, states)
        return states[..., qpos], states[..., qvel]
