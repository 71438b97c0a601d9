"""The paper's training environment as an rsl-rl ``VecEnv``: N robots, one policy step = 20 ms.

Timing comes from ``EnvConfig.rates`` (:class:`~hiercontrol.rates.Rates`, the model deployment
runs). Per step: decode the action (eq. 3 or fixed-PD offsets), delay it by the latency, build
the 20 control rows of the window from the offline reference (affine laws run inside MuJoCo
through ``mujoco.rollout``), roll out, then rewards (Table 3), terminations (a body other than
foot or calf touched the ground), time-outs, curriculum (eq. 5, 6) and resets (terrain,
randomisation).

On the MuJoCo Warp backend (``env.backend: warp``) the step runs on the device: actions, the
window, rewards, observations and the per-env clocks are torch tensors (float32) on the Warp
device, through the same functions as the C backend's numpy (``hiercontrol/xp.py``). What stays
on the host: the curriculum and the resets (terrain maps, randomisation, start poses are drawn
per episode; the reset rows are uploaded), the command (uploaded when it changes) and the logs.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from hiercontrol.joint_laws import make_law
from hiercontrol.policies.observation import build_observation
from hiercontrol.references import TrotReference
from hiercontrol.robots import load_robot
from hiercontrol.robots.conventions import quat_to_matrix, quat_to_rpy
from hiercontrol.robots.mjspec import prune_for_training
from hiercontrol.sim.batched import BatchedSim
from hiercontrol.terrains.periodic import add_terrain
from hiercontrol.training.config import EnvConfig
from hiercontrol.training.curriculum import Curriculum
from hiercontrol.training.error_replay import ErrorReplay
from hiercontrol.training.obs_noise import ObservationNoise
from hiercontrol.training.push import push
from hiercontrol.training.randomization import PRIVILEGED_MIRROR_SIGN, Randomizer
from hiercontrol.training.rewards import RewardInputs, compute_reward, soft_limits
from hiercontrol.training.terrain_bank import TerrainBank
from hiercontrol.training.window import WindowRunner
from hiercontrol.types import Command, Reference, RobotState
from hiercontrol.xp import Array, device, namespace

if TYPE_CHECKING:
    from hiercontrol.sim.warp_backend import WarpSim


def _host(x) -> np.ndarray:
    """numpy of a per-env array (a device tensor is copied to the host)."""
    return x.cpu().numpy() if isinstance(x, torch.Tensor) else x


#: physics steps per policy step of the default config (1 kHz / 50 Hz); an env's own is
#: ``env.rates.policy_decimation``, from ``EnvConfig.rates`` like everything timed in training
N_SIM = EnvConfig().rates.policy_decimation

#: the critic's terms after Table 1's observation, in order, with each column's sign in the
#: robot's mirror image (the gravity tilt about x reverses; heights do not). ``_observe`` builds
#: the critic in this order and ``symmetry.mirror_maps`` reads the signs from here.
CRITIC_TERMS: tuple[tuple[str, tuple[float, ...]], ...] = (
    ("privileged", PRIVILEGED_MIRROR_SIGN),  # Table 2's draws, randomization.PRIVILEGED
    ("terrain_height", (1.0,)),  # under the base
    ("curriculum_height", (1.0,)),  # the terrain's difficulty height
)


class HierEnv(VecEnv):
    """rsl-rl 5.x environment: observation groups ``policy`` (Table 1) and ``critic`` (+ truth)."""

    def __init__(self, cfg: EnvConfig, seed: int = 0, device: str = "cpu"):
        self.cfg, self.device = cfg, device
        self.rng = np.random.default_rng(seed)
        self.robot = load_robot(cfg.robot)
        spec = self.robot.mj_spec(trim_shanks=cfg.prune_model)
        if cfg.prune_model:
            prune_for_training(spec)
        add_terrain(spec, cfg.terrain)
        self.num_envs = n = cfg.num_envs
        self.sim: BatchedSim  # or its Warp twin, also held as device_sim (the device path)
        self.device_sim: WarpSim | None = None
        if cfg.backend == "warp":
            from hiercontrol.sim.warp_backend import WarpSim

            self.sim = self.device_sim = WarpSim(self.robot, n, spec, cfg.nthread, cfg.device)
            self.device = str(self.device_sim.torch_device)
        else:
            self.sim = BatchedSim(self.robot, n, spec, cfg.nthread)
        self.law = make_law(cfg.law, self.robot.torque_limits)
        self.num_actions = self.law.action_dim
        self.reference = TrotReference(self.robot, cfg.reference)
        self.rates = cfg.rates  # the one timing model, shared with MultiRateController
        self.window = WindowRunner(
            self.sim, self.law, self.reference, self.rates, cfg.max_joint_speed, self.on_device
        )
        self.terrain = TerrainBank(self.sim, cfg.terrain, n, fit=cfg.prune_model)
        m = self.sim.nominal
        robot_bodies = [b for b in range(1, m.nbody) if m.body_rootid[b] == m.body("base").id]
        self.randomizer = Randomizer(
            m,
            robot_bodies,
            self.terrain.ground_geoms,
            cfg.randomization,
            joints=self.robot.joint_names,
        )
        self.dr = self.randomizer.sample(n, self.rng)
        self.curriculum = Curriculum(n, cfg.curriculum, self.rng)
        self.obs_noise = ObservationNoise(cfg.obs_noise)
        self.error_replay = ErrorReplay(cfg.error_replay, n)
        self.soft = soft_limits(self.robot.q_lower, self.robot.q_upper, self.robot.qd_limit)
        self.touch = self.robot.body_touch_sensors(m)
        f0 = m.sensor(f"touch_{self.robot.foot_names[0]}").adr[0]
        self.foot_touch = slice(f0, f0 + 4)
        self.max_episode_length = int(round(cfg.episode_length_s / self.step_dt))
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=self.device)
        self.ep_budget = np.full(n, self.max_episode_length)  # steps this episode may last
        self.last_action = self._zeros(n, self.num_actions)  # pending in the delay line
        self._logs: list[dict] = []
        self.t = self._zeros(n)  # seconds since the env's reset (reference phase)
        self.distance = self._zeros(n)  # forward distance this episode (wrap-aware)
        self.ep_return = self._zeros(n)  # sum of rewards this episode
        self.diverged_total = 0
        self.pushes = 0
        self._base_qvel = 1 + m.nq + int(m.jnt_dofadr[m.body("base").jntadr[0]])  # in state
        self._all_ids = self._ids(np.arange(n))
        self._mirror: dict[str, Array] = {}  # device path: per-env host values the step reads
        self._reset(np.arange(n))
        self._obs = self._observe()

    # -- rsl-rl contract ---------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return self._obs

    @property
    def step_dt(self) -> float:
        """Simulated seconds per env step (one policy period, ``rates.policy_dt``)."""
        return self.rates.policy_dt

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        a: Array
        if self.on_device:
            a = actions.detach().to(self.device, torch.float32).clamp(-1.0, 1.0)
        else:
            a = np.clip(actions.detach().cpu().numpy().astype(np.float64), -1.0, 1.0)
        xp = namespace(a)
        if self.cfg.push.enabled:  # felt in this window, seen at the next observation
            self.pushes += push(self.cfg.push, self.sim.state, self._base_qvel, self.step_dt,
                                self.rng).size  # fmt: skip
        res = self.window.run(a, self.t, self.command())
        self.last_action = a
        self.t += self.step_dt
        self.episode_length_buf += 1
        x_before = res.x_before
        diverged = res.diverged
        now = self._sim_state()
        shift = self.terrain.wrap(now)
        if self.device_sim is not None:  # `now` is a copy: the worlds take the wrapped bases
            self.device_sim.set_base_xy(now[:, 1], now[:, 2])
        self.distance += xp.where(diverged, 0.0, now[:, 1] + shift - x_before)
        if self.on_device:
            self._mirror["sensors"] = res.sensordata[:, -1].clone()

        state = self._robot_state(now)
        ref_now = self.reference.query(self.t, self.command())
        inputs = self._reward_inputs(state, ref_now, res, now)
        rew, terms = compute_reward(self.cfg.reward, inputs)
        fell = xp.any(res.sensordata[:, :, self.touch] > 0, axis=(1, 2))
        terminated = fell | diverged
        time_out: Array = self.episode_length_buf >= self.max_episode_length
        time_out = time_out if self.on_device else time_out.numpy()
        done = terminated | time_out
        rew = xp.where(diverged, 0.0, rew)
        self.ep_return += rew

        h = self._host_step(terms, rew, inputs, diverged, done, fell)
        log = h["log"]
        done_ids = np.flatnonzero(h["done"])
        if len(done_ids):
            # the true length: the step counter may start at a random value (spread time-outs)
            t_done = h["t"][done_ids]
            ep_len = t_done / self.step_dt
            v_mean = h["distance"][done_ids] / np.maximum(t_done, 1e-9)
            log["Episode/forward_velocity"] = float(v_mean.mean())
            log["Episode/return"] = float(h["ep_return"][done_ids].mean())
            log["Episode/length_s"] = float(ep_len.mean() * self.step_dt)
            log["Episode/fell_share"] = float(h["fell"][done_ids].mean())
            # scored against the episode's own budget: the first one starts part-way (spread)
            self.curriculum.update(done_ids, ep_len, self.ep_budget[done_ids], v_mean, self.rng)
            self._reset(done_ids)
        self.diverged_total += h["diverged"]
        log["Env/reward"] = h["reward"]
        log["Env/diverged_total"] = float(self.diverged_total)
        if self.cfg.push.enabled:
            log["Env/pushes"] = float(self.pushes)
        log["Env/box_fallbacks"] = float(self.terrain.box_fallbacks)
        log["Env/forward_velocity"] = h["forward_velocity"]
        for k, v in self.curriculum.stats().items():
            log[f"Curriculum/{k}"] = float(v)
        # the reset envs changed: observe afresh
        self._obs = self._observe() if len(done_ids) else self._observe(state, ref_now)
        self._logs.append(log)
        extras = {"time_outs": torch.as_tensor(time_out & ~terminated), "log": log}
        return (
            self._obs,
            torch.as_tensor(rew * self.cfg.reward_scale, dtype=torch.float32),
            torch.as_tensor(done),
            extras,
        )

    def _host_step(self, terms: dict, rew, inputs: RewardInputs, diverged, done, fell) -> dict:
        """What the host needs of a step: the done and fell masks, the per-env clocks and the
        log means over the envs that did not diverge (a diverged env's values are garbage).
        On the device path in one device-to-host copy."""
        ok = ~diverged
        if not self.on_device:
            any_ok = ok.any()
            out = {f"Reward/{k}": float(v[ok].mean()) if any_ok else 0.0 for k, v in terms.items()}
            return {
                "log": out, "done": done, "fell": fell, "t": self.t, "distance": self.distance,
                "ep_return": self.ep_return, "diverged": int(diverged.sum()),
                "reward": float(rew.mean()),
                "forward_velocity": float(inputs.v_xy[ok, 0].mean()) if any_ok else 0.0,
            }  # fmt: skip
        okf = ok.to(rew.dtype)
        n_ok = okf.sum().clamp(min=1.0)
        means = [(v * okf).sum() / n_ok for v in terms.values()]
        means += [(inputs.v_xy[:, 0] * okf).sum() / n_ok, rew.mean(), diverged.sum().to(rew.dtype)]
        per_env = [done, fell, self.t, self.distance, self.ep_return]
        flat = torch.cat([torch.stack(means), *(x.to(rew.dtype) for x in per_env)])
        host = flat.cpu().numpy().astype(np.float64)
        k, n = len(means), self.num_envs
        rows = host[k:].reshape(len(per_env), n)
        log = {f"Reward/{name}": float(x) for name, x in zip(terms, host[: k - 3], strict=True)}
        return {
            "log": log,
            "forward_velocity": float(host[k - 3]), "reward": float(host[k - 2]),
            "diverged": int(host[k - 1]), "done": rows[0] > 0.5, "fell": rows[1] > 0.5,
            "t": rows[2], "distance": rows[3], "ep_return": rows[4],
        }  # fmt: skip

    # -- host or device arrays ---------------------------------------------------------------
    def _zeros(self, *shape: int):
        """Per-env values: numpy float64 (C backend) or torch float32 on the device (Warp)."""
        if self.on_device:
            return torch.zeros(shape, dtype=torch.float32, device=self.device)
        return np.zeros(shape)

    def _ids(self, ids: np.ndarray):
        """Env ids for indexing the per-env values (a device tensor on the device path)."""
        return torch.as_tensor(ids, device=self.device) if self.on_device else ids

    def _upload(self, ids: np.ndarray) -> None:
        """Device path: what the step reads of the host's per-env values, after a reset."""
        if not self.on_device:
            return
        as_t = lambda x: torch.as_tensor(np.asarray(x), dtype=torch.float32, device=self.device)  # noqa: E731
        g = self.dr["gravity"] / np.linalg.norm(self.dr["gravity"], axis=1, keepdims=True)
        self._mirror["gravity"] = as_t(g)
        self._mirror["privileged"] = as_t(self.randomizer.privileged(self.dr))
        self._mirror["h"] = as_t(self.curriculum.h)
        self._mirror["soft"] = tuple(as_t(x) for x in self.soft)
        sens = self._mirror.get("sensors")
        if sens is None:
            sens = as_t(self.sim.last_sensordata)
        else:
            sens[self._ids(ids)] = as_t(self.sim.last_sensordata[ids])
        self._mirror["sensors"] = sens
        cmd = self.command()
        self._mirror["command"] = Command.trusted(
            v_xy=as_t(cmd.v_xy), yaw_rate=as_t(cmd.yaw_rate), yaw=as_t(cmd.yaw)
        )

    def reset_all(self) -> None:
        """Start a new episode in every env (after loading a curriculum state)."""
        self._reset(np.arange(self.num_envs))
        self._obs = self._observe()

    def spread_episode_starts(self) -> None:
        """Start each env's episode clock at a random step so time-outs don't come in waves;
        that first episode is scored by the curriculum against its shortened budget."""
        start = self.rng.integers(0, self.max_episode_length, self.num_envs)
        self.episode_length_buf[:] = torch.as_tensor(start, device=self.device)
        self.ep_budget[:] = self.max_episode_length - start

    def drain_logs(self) -> list[dict]:
        """The per-step ``extras["log"]`` dicts since the last call."""
        logs, self._logs = self._logs, []
        return logs

    # -- pieces ------------------------------------------------------------------------------
    def command(self) -> Command:
        """Forward command from the curriculum, zero yaw rate, heading 0."""
        n = self.num_envs
        v_xy = np.zeros((n, 2))
        v_xy[:, 0] = self.curriculum.v_cmd
        return Command(v_xy=v_xy, yaw_rate=np.zeros(n), yaw=np.zeros(n))

    def _reset(self, ids: np.ndarray) -> None:
        """New episode for envs ``ids``: terrain at the curriculum height, randomisation, pose."""
        self.terrain.regenerate(ids, self.curriculum.h[ids], self.rng)
        new = self.randomizer.sample(len(ids), self.rng)
        for name, v in new.items():
            self.dr[name][ids] = v
        for k, i in enumerate(ids):
            self.randomizer.apply(self.sim.models[i], new, k)
        dev_ids = self._ids(ids)
        self.t[dev_ids] = 0.0
        self.distance[dev_ids] = 0.0
        self.ep_return[dev_ids] = 0.0
        self.episode_length_buf[torch.as_tensor(ids, device=self.device)] = 0
        self.ep_budget[ids] = self.max_episode_length
        self.last_action[dev_ids] = 0.0  # a fresh episode has no pending action (window.reset)
        ref0 = self.reference.query(np.zeros(len(ids)), self.command().index(ids))
        noise = self.cfg.init_joint_noise
        q = ref0.q + self.rng.uniform(-noise, noise, ref0.q.shape)
        base = np.zeros((len(ids), 3))
        base[:, 2] = self.cfg.reference.h_torso_ref + self.terrain.height(
            ids, base[:, 0], base[:, 1]
        )
        self.sim.reset_envs(ids, q, base)
        self.window.reset(dev_ids)
        self.error_replay.reset(ids, self.rng)
        self._upload(ids)

    @property
    def on_device(self) -> bool:
        """Whether the step runs on the Warp device (torch tensors throughout)."""
        return self.device_sim is not None

    def _sim_state(self) -> Array:
        """The worlds' state (N, nstate): the device copy on the device path, else the host's."""
        return self.device_sim.device_state() if self.device_sim is not None else self.sim.state

    def _robot_state(self, s=None) -> RobotState:
        if s is None:
            s = self._sim_state()
        qpos, qvel = s[:, self.sim.qpos], s[:, self.sim.qvel]
        quat = qpos[:, 3:7]
        rot = quat_to_matrix(quat)
        if self.on_device:
            g, sensors = self._mirror["gravity"], self._mirror["sensors"]
        else:
            g = self.dr["gravity"] / np.linalg.norm(self.dr["gravity"], axis=1, keepdims=True)
            sensors = self.sim.last_sensordata
        q, qd = self.sim.joint_state(s)
        return RobotState(
            base_pos=qpos[:, :3],
            base_quat=quat,
            base_lin_vel=(qvel[:, None, :3] @ rot)[:, 0],
            base_ang_vel=qvel[:, 3:6],
            gravity=(g[:, None, :] @ rot)[:, 0],  # the randomised gravity, as an IMU feels it
            q=q,
            qd=qd,
            contacts=sensors[:, self.foot_touch] > 1.0,
        )

    def _reward_inputs(self, state: RobotState, ref, res, now) -> RewardInputs:
        xp = namespace(state.base_quat)
        rpy = quat_to_rpy(state.base_quat)
        yaw = rpy[:, 2]
        c, s = xp.cos(yaw), xp.sin(yaw)
        v_world = now[:, self.sim.qvel][:, :3]
        v_heading = xp.stack(
            [c * v_world[:, 0] + s * v_world[:, 1], -s * v_world[:, 0] + c * v_world[:, 1]], axis=1
        )
        rot = quat_to_matrix(state.base_quat)
        yaw_rate = (rot @ state.base_ang_vel[:, :, None])[:, 2, 0]
        cmd = self._mirror["command"] if self.on_device else self.command()
        height = state.base_pos[:, 2] - self.terrain.height(
            self._all_ids, state.base_pos[:, 0], state.base_pos[:, 1]
        )
        soft = self._mirror["soft"] if self.on_device else self.soft
        h_ref = xp.full(self.num_envs, self.cfg.reference.h_torso_ref, dtype=yaw.dtype,
                        device=device(yaw))  # fmt: skip
        return RewardInputs(
            v_xy=v_heading,
            yaw_rate=yaw_rate,
            roll=rpy[:, 0],
            pitch=rpy[:, 1],
            yaw=yaw,
            height=height,
            cmd_v_xy=cmd.v_xy,
            cmd_yaw_rate=cmd.yaw_rate,
            cmd_yaw=cmd.yaw,
            h_ref=h_ref,
            q_ref=ref.q,
            q=state.q,
            tau_sub=res.tau,
            q_sub=res.q,
            qd_sub=res.qd,
            q_soft_lo=soft[0],
            q_soft_hi=soft[1],
            qd_soft=soft[2],
        )

    def _observe(self, state: RobotState | None = None, ref: Reference | None = None) -> TensorDict:
        if state is None or ref is None:
            state, ref = self._robot_state(), self.reference.query(self.t, self.command())
        dev = self.on_device
        cmd = self._mirror["command"] if dev else self.command()
        obs = build_observation(state, ref, cmd, *self.reference.gait)
        x, y = state.base_pos[:, 0], state.base_pos[:, 1]
        terrain_h = self.terrain.height(self._all_ids, x, y)
        xp = namespace(obs)
        m = self._mirror
        terms = {
            "privileged": m["privileged"] if dev else self.randomizer.privileged(self.dr),
            "terrain_height": terrain_h[:, None],
            "curriculum_height": m["h"][:, None] if dev else self.curriculum.h[:, None],
        }
        priv = xp.concat([terms[name] for name, _ in CRITIC_TERMS], axis=1)
        parts = [obs, priv, self.last_action] if self.cfg.critic_pending_action else [obs, priv]
        critic = xp.concat(parts, axis=1)
        actor = obs
        noisy, replay = self.cfg.obs_noise.enabled, self.cfg.error_replay.enabled
        if noisy or replay:  # the actor's only: the critic keeps the truth
            noise = self.obs_noise.sample(self.rng, self.num_envs) if noisy else 0.0
            if replay:
                noise = noise + self.error_replay.sample()
            actor = obs + (torch.as_tensor(noise, dtype=obs.dtype, device=obs.device) if dev
                           else noise)  # fmt: skip
        return TensorDict(
            {
                "policy": torch.as_tensor(actor, dtype=torch.float32),
                "critic": torch.as_tensor(critic, dtype=torch.float32),
            },
            batch_size=[self.num_envs],
            device=self.device,
        )
