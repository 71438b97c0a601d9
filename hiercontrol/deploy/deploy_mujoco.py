#!/usr/bin/env python3
"""Run an exported hiercontrol policy on its MuJoCo model with numpy, mujoco and onnxruntime only.

    python deploy_mujoco.py [--cmd-vel 0.5] [--duration 2] [--seed 0] [--out traj.npz] [--realtime]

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
on a robot computer, and reports the tick jitter (lateness against each tick's deadline,
overruns of a whole period) and how late the policy's actions came.
"""

from __future__ import annotations

import argparse
import json
import queue
import threading
import time
from collections import deque
from pathlib import Path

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
        out = self.sess.run(self.outputs, {"obs": obs[None].astype(np.float32)})
        return {k: v[0] for k, v in zip(self.outputs, out, strict=True)}


class MujocoRobot:
    """The simulated robot: ``read_state`` and ``apply_torque`` are what a real robot swaps."""

    def __init__(self, bundle: Bundle):
        mj = bundle.cfg["mujoco"]
        self.model = mujoco.MjModel.from_binary_path(str(bundle.folder / mj["model"]))
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = bundle.cfg["joint_names"]
        self.qpos_adr = np.array([m.joint(j).qposadr[0] for j in names])

        def span(name: str, count: int = 1) -> slice:
            adr = m.sensor(name).adr[0]
            return slice(adr, adr + m.sensor(name).dim[0] * count)

        self.s_q = span(mj["joint_pos_sensors"][0], 12)
        self.s_qd = span(mj["joint_vel_sensors"][0], 12)
        self.s_v, self.s_g = span(mj["base_lin_vel_sensor"]), span(mj["gravity_sensor"])
        # a fall: a robot part other than a foot or a calf touches the world (the library's rule)
        root = m.body_rootid[m.body("base").id]
        robot_body = np.array([m.body_rootid[b] == root and b != 0 for b in range(m.nbody)])
        allowed = np.array([m.body(b).name.endswith(("_foot", "_calf")) for b in range(m.nbody)])
        self.bad_geom = (robot_body & ~allowed)[m.geom_bodyid]
        self.robot_geom = robot_body[m.geom_bodyid]

    def fell(self) -> bool:
        n = self.data.ncon
        if n == 0:
            return False
        g = self.data.contact.geom[:n]
        hit = (self.bad_geom[g[:, 0]] & ~self.robot_geom[g[:, 1]]) | (
            self.bad_geom[g[:, 1]] & ~self.robot_geom[g[:, 0]]
        )
        return bool(hit.any())

    def reset(self, q: np.ndarray, base_pos) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:3] = base_pos
        self.data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        self.data.qpos[self.qpos_adr] = q
        mujoco.mj_forward(self.model, self.data)

    def read_state(self) -> dict:
        d, s = self.data, self.data.sensordata.copy()
        return {
            "quat": d.qpos[3:7].copy(),
            "lin_vel": s[self.s_v],
            "ang_vel": d.qvel[3:6].copy(),
            "gravity": s[self.s_g],
            "q": s[self.s_q],
            "qd": s[self.s_qd],
        }

    def apply_torque(self, tau: np.ndarray) -> None:
        self.data.ctrl[:12] = tau
        mujoco.mj_step2(self.model, self.data)
        mujoco.mj_step1(self.model, self.data)


class Trajectory:
    """Base pose and joint angles at every policy tick (and at a fall), from the start's x."""

    def __init__(self, robot: MujocoRobot):
        self.x0 = float(robot.data.qpos[0])
        self.t: list[float] = []
        self.base: list[np.ndarray] = []
        self.q: list[np.ndarray] = []

    def record(self, robot: MujocoRobot) -> None:
        d = robot.data
        self.t.append(d.time)
        self.base.append(d.qpos[:7].copy())
        self.q.append(d.qpos[robot.qpos_adr].copy())

    def arrays(self, fell: bool) -> dict:
        return {"t": np.array(self.t), "base": np.array(self.base), "q": np.array(self.q),
                "x0": self.x0, "fell": fell}  # fmt: skip


def run(bundle: Bundle, cmd_vel: float, duration: float, seed: int = 0, reference: str = "auto"):
    """Run ``duration`` s; returns the base position and joint angles at every policy tick."""
    r = bundle.cfg["rates"]
    cdec = r["physics_hz"] // r["control_hz"]
    pdec = r["physics_hz"] // r["policy_hz"]
    lag = r["latency_steps"]
    ref_at = bundle.reference(reference, cmd_vel)
    rng = np.random.default_rng(seed)
    noise = bundle.cfg["init_joint_noise"]
    q0 = ref_at(0)[0] + rng.uniform(-noise, noise, 12)
    robot = MujocoRobot(bundle)
    robot.reset(q0, (0.0, 0.0, bundle.cfg["gait"]["h_torso_ref"]))
    pending: deque = deque()
    params: dict = {}  # set at tick 0: the first action acts at once
    tau, fresh = np.zeros(12), True
    traj, fell = Trajectory(robot), False
    for i in range(round(duration * r["physics_hz"])):
        if i % cdec == 0:
            state = robot.read_state()
            ref = ref_at(i // cdec)
            if i % pdec == 0:
                obs = bundle.observation(state, ref, cmd_vel)
                pending.append((i + (0 if fresh else lag), bundle.act(obs)))
                fresh = False
            while pending and pending[0][0] <= i:
                params = pending.popleft()[1]
            tau = bundle.torque(state["q"], state["qd"], ref, params)
        robot.apply_torque(tau)
        fell = robot.fell()
        if (i + 1) % pdec == 0 or fell:
            traj.record(robot)
        if fell:
            break
    return traj.arrays(fell)


def summary(res: dict) -> dict:
    """What a run did: time, distance, mean forward velocity, lowest torso height, fall."""
    t = float(res["t"][-1]) if len(res["t"]) else 0.0
    dist = float(res["base"][-1, 0] - res["x0"]) if len(res["t"]) else 0.0
    return {"sim_time": t, "distance": dist, "mean_forward_velocity": dist / t if t else 0.0,
            "min_torso_height": float(res["base"][:, 2].min()) if len(res["t"]) else None,
            "fell": bool(res["fell"])}  # fmt: skip


def run_realtime(
    bundle: Bundle, cmd_vel: float, duration: float, seed: int = 0, reference: str = "auto"
) -> dict:
    """``run`` paced by the wall clock, the policy in its own thread; returns jitter figures.

    The control loop never waits for the policy: each policy tick hands the observation to the
    policy thread, whose decoded action is due ``latency_ms`` later (the first one is computed
    before the clock starts, so it acts at once); an action that is not there when due is
    counted as late and the law keeps the previous parameters until it arrives.
    """
    r = bundle.cfg["rates"]
    cdec = r["physics_hz"] // r["control_hz"]
    pdec = r["physics_hz"] // r["policy_hz"]
    lag, dt = r["latency_steps"], 1.0 / r["physics_hz"]
    ref_at = bundle.reference(reference, cmd_vel)
    rng = np.random.default_rng(seed)
    noise = bundle.cfg["init_joint_noise"]
    robot = MujocoRobot(bundle)
    robot.reset(ref_at(0)[0] + rng.uniform(-noise, noise, 12),
                (0.0, 0.0, bundle.cfg["gait"]["h_torso_ref"]))  # fmt: skip
    jobs: queue.Queue = queue.Queue()
    done: deque = deque()  # (due tick, params, compute seconds), appended by the policy thread

    def policy_loop() -> None:
        while (job := jobs.get()) is not None:
            due, obs = job
            t0 = time.perf_counter()
            params = bundle.act(obs)
            done.append((due, params, time.perf_counter() - t0))

    worker = threading.Thread(target=policy_loop, daemon=True)
    worker.start()
    state, ref = robot.read_state(), ref_at(0)
    params = bundle.act(bundle.observation(state, ref, cmd_vel))
    steps = round(duration * r["physics_hz"])
    late, compute, lateness, overruns, waiting = 0, [], np.zeros(steps), 0, {}
    tau = np.zeros(12)
    traj, fell = Trajectory(robot), False
    start = time.perf_counter()
    for i in range(steps):
        deadline = start + i * dt
        while (now := time.perf_counter()) < deadline:
            if deadline - now > 2e-4:
                time.sleep(deadline - now - 1.5e-4)
        lateness[i] = now - deadline
        overruns += lateness[i] > dt
        if i % cdec == 0:
            state = robot.read_state()
            ref = ref_at(i // cdec)
            if i % pdec == 0 and i > 0:
                jobs.put((i + lag, bundle.observation(state, ref, cmd_vel)))
                waiting[i + lag] = True
            while done:
                due, new, secs = done.popleft()
                waiting.pop(due, None)
                params = new
                compute.append(secs)
                late += due < i  # it came after its tick
            late += sum(1 for due in waiting if due == i)  # due now, not there yet
            tau = bundle.torque(state["q"], state["qd"], ref, params)
        robot.apply_torque(tau)
        fell = robot.fell()
        if (i + 1) % pdec == 0 or fell:
            traj.record(robot)
        if fell:
            lateness = lateness[: i + 1]
            break
    wall = time.perf_counter() - start
    jobs.put(None)
    worker.join(timeout=1.0)
    us = 1e6
    rec = traj.arrays(fell)
    return {
        **summary(rec),
        "trajectory": rec,
        "wall_time": wall,
        "tick_lateness_median_us": float(np.median(lateness) * us),
        "tick_lateness_p99_us": float(np.percentile(lateness, 99) * us),
        "overruns": int(overruns),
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
    args = p.parse_args(argv)
    bundle = Bundle(Path(args.bundle))
    if args.realtime:
        out = run_realtime(bundle, args.cmd_vel, args.duration, args.seed, args.reference)
        res = out.pop("trajectory")
    else:
        res = run(bundle, args.cmd_vel, args.duration, args.seed, args.reference)
        out = summary(res)
    if args.out:
        np.savez(args.out, **res)
        out["out"] = args.out
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
