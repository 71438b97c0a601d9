"""Training and deployment run the same joint law: window torques == 1 kHz controller torques.

Training steps the joint law one 20 ms policy window at a time (``WindowRunner.run``, delay line
``old_first`` + ``fresh``); deployment calls ``MultiRateController.step`` once per 1 ms tick
(``Rates``, ``_pending``, ``_fresh``). Both are fed the same start state and the same action
sequence (a replay policy); the controller sees, through the ground-truth estimator, the very
states the training window produced, and must return the same torque at every substep.

The deployment side is built the way deployment builds it (``hiercontrol.deploy``): its own
robot, law and reference from the training config's names and ``TrotConfig``, so a config that
training and deployment read differently (gravity feed-forward, gait) shows up here too. Both
sides take their timing from the one ``Rates`` object ``EnvConfig.rates`` builds.
"""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from hiercontrol.controller import MultiRateController
from hiercontrol.deploy import make_law, make_reference
from hiercontrol.estimators import GroundTruthEstimator
from hiercontrol.interfaces import Policy
from hiercontrol.policies import OBS_DIM
from hiercontrol.rates import Rates
from hiercontrol.references import TrotConfig
from hiercontrol.robots import load_robot
from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import HierEnv
from hiercontrol.training.window import WindowRunner
from hiercontrol.types import Measurement

STEPS = 5  # policy steps compared (100 physics substeps)
ACTION_DIM = {"variable-impedance": 72, "fixed-pd": 12}


class ReplayPolicy(Policy):
    """Returns pre-drawn actions, one row per call, whatever the observation."""

    obs_dim = OBS_DIM

    def __init__(self, actions: np.ndarray):
        self.actions, self.action_dim, self.calls = actions, actions.shape[1], 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        a = self.actions[self.calls][None].copy()
        self.calls += 1
        return a


class Recorder:
    """Wraps ``BatchedSim.run``: the state before every physics substep and its sensordata."""

    def __init__(self, sim):
        self.sim, self.run_ = sim, sim.run
        self.before: list[np.ndarray] = []  # (N, nstate) per substep
        self.sens: list[np.ndarray] = []  # (N, nsensordata) per substep, state before it
        sim.run = self

    def __call__(self, control, env_ids=None):
        assert env_ids is None
        start = self.sim.state.copy()
        states, sens = self.run_(control, env_ids)
        befores = np.concatenate([start[:, None], states[:, :-1]], axis=1)
        self.before += list(befores.transpose(1, 0, 2))
        self.sens += list(sens.transpose(1, 0, 2))
        return states, sens


def measurement(env: HierEnv, state: np.ndarray, sens: np.ndarray) -> Measurement:
    """The simulator's truth in a state, as ``Simulation.measure`` reports it to the ground-truth
    estimator (training compiles only the sensors it reads, so IMU fields come from the state;
    the estimator rotates body velocity and gravity out of ``qpos``/``qvel``)."""
    sim, m = env.sim, env.sim.nominal
    q, qd = sim.joint_state(state)
    qpos, qvel = state[:, sim.qpos], state[:, sim.qvel]
    f0 = m.sensor(f"touch_{env.robot.foot_names[0]}").adr[0]
    return Measurement(
        imu_quat=qpos[:, 3:7],
        gyro=qvel[:, 3:6],
        accel=np.zeros((1, 3)),
        q=q,
        qd=qd,
        foot_force=sens[:, f0 : f0 + 4],
        qpos=qpos,
        qvel=qvel,
    )


def training_side(law: str, latency_ms: int, actions: np.ndarray):
    """Run the env ``STEPS`` policy steps; (env, start state, per-substep torques, recorder)."""
    cfg = EnvConfig(
        num_envs=1,
        nthread=1,
        law=law,
        latency_ms=latency_ms,
        randomization={"enabled": False},
        terrain={"kinds": ["flat"]},
    )
    env = HierEnv(cfg, seed=7)
    assert env.window.rates is env.rates  # the window is built from the config's Rates
    assert env.rates == Rates(latency_s=latency_ms / 1000)  # the paper's 1 kHz / 50 Hz
    assert env.window.fresh.all() and env.t[0] == 0.0
    start = env.sim.state.copy()
    rec = Recorder(env.sim)
    tau = []
    run = env.window.run

    def recording_run(action, t, command):
        res = run(action, t, command)
        tau.append(res.tau[0])
        return res

    env.window.run = recording_run
    for a in actions:
        _, _, done, _ = env.step(torch.as_tensor(a[None], dtype=torch.float32))
        assert not done.any(), "the episode ended inside the compared steps"
    return env, start, np.concatenate(tau), rec


def deployment_torques(env: HierEnv, rates: Rates, actions: np.ndarray, rec: Recorder):
    """The 1 kHz controller, built from the training config's names as ``hiercontrol.deploy``
    builds it and run under ``rates``, fed the recorded states tick by tick; its torques (S, 12)
    and the policy."""
    robot = load_robot(env.cfg.robot)
    ref_cfg = TrotConfig(**env.cfg.reference.model_dump())
    policy = ReplayPolicy(actions)
    ctrl = MultiRateController(
        GroundTruthEstimator(),
        make_reference(robot, "trot", float(env.command().v_xy[0, 0]), ref_cfg),
        make_law(env.cfg.law, robot.torque_limits),
        policy,
        rates,
    )
    command = env.command()  # the curriculum's command, constant over these steps
    ctrl.reset(measurement(env, rec.before[0], rec.sens[0]))
    tau = [
        ctrl.step(measurement(env, b, s), command)[0].copy()
        for b, s in zip(rec.before, rec.sens, strict=True)
    ]
    return np.stack(tau), policy


@pytest.mark.parametrize("law", ["variable-impedance", "fixed-pd"])
@pytest.mark.parametrize("latency_ms", [0, 7, 20])
def test_window_and_controller_give_the_same_torques(law, latency_ms):
    rng = np.random.default_rng(100 * latency_ms + len(law))
    # float32 values: the env receives the actions as a float32 tensor
    actions = rng.uniform(-1, 1, (STEPS, ACTION_DIM[law])).astype(np.float32).astype(np.float64)
    env, start, tau_train, rec = training_side(law, latency_ms, actions)
    n_sim = env.rates.policy_decimation
    assert env.window.last_window is not None  # the affine (in-MuJoCo) path ran
    assert tau_train.shape == (STEPS * n_sim, 12) and len(rec.before) == STEPS * n_sim
    assert np.array_equal(rec.before[0], start)

    tau_dep, policy = deployment_torques(env, env.rates, actions, rec)  # the same Rates object
    assert policy.calls == STEPS
    err = np.abs(tau_dep - tau_train)
    k, j = np.unravel_index(err.argmax(), err.shape)
    assert err.max() < 1e-9, (
        f"substep {k} (policy step {k // n_sim}, +{k % n_sim} ms) joint {j}: training "
        f"{tau_train[k, j]:.9f} Nm, controller {tau_dep[k, j]:.9f} Nm"
    )

    # the comparison has teeth: 1 ms more (or less) latency in the controller is caught, first
    # at the substep where one side has switched to the new action and the other has not
    wrong = latency_ms + 1 if latency_ms < n_sim else latency_ms - 1
    off = env.rates.model_copy(update={"latency_s": wrong / 1000})
    tau_off, _ = deployment_torques(env, off, actions, rec)
    bad = np.flatnonzero(np.abs(tau_off - tau_train).max(axis=1) > 1e-6)
    assert bad.size and bad[0] == n_sim + min(latency_ms, wrong)


def test_env_config_builds_the_rates_both_sides_use():
    cfg = EnvConfig(latency_ms=7, policy_hz=100)
    assert cfg.rates == Rates(physics_hz=1000, control_hz=1000, policy_hz=100, latency_s=0.007)
    assert (cfg.rates.policy_decimation, cfg.rates.latency_steps) == (10, 7)
    assert cfg.rates.policy_dt == pytest.approx(0.01)
    assert EnvConfig().rates == Rates()  # the YAML's latency_ms 20 is deployment's 0.02 s
    with pytest.raises(ValueError, match="latency_ms=15 exceeds one policy step"):
        EnvConfig(latency_ms=15, policy_hz=100)
    with pytest.raises(ValueError, match="policy_hz=30 must divide"):
        EnvConfig(policy_hz=30)


@pytest.mark.parametrize(
    "rates, match",
    [
        (Rates(control_hz=500, latency_s=0.0), "control_hz=500 must equal rates.physics_hz=1000"),
        (Rates(physics_hz=500, control_hz=500, latency_s=0.0), "does not match the model's"),
        (Rates(latency_s=0.03), "at most one policy step"),
    ],
)
def test_training_window_refuses_timing_it_cannot_honour(rates, match):
    sim = SimpleNamespace(dt=0.001, num_envs=1)  # the checks come before the sim is used
    with pytest.raises(ValueError, match=match):
        WindowRunner(sim, None, None, rates)
