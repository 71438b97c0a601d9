"""Left-right symmetry: the joint mirror from the kinematics, the observation and action mirrors
against the mirrored robot, and rsl-rl's augmentation in a training run."""

import numpy as np
import pytest
import torch

from hiercontrol.joint_laws import make_law
from hiercontrol.policies.observation import OBS_DIM, build_observation, observation_mirror
from hiercontrol.references.trot import TrotReference
from hiercontrol.robots.model import load_robot
from hiercontrol.training.config import EnvConfig, TrainConfig
from hiercontrol.training.env import CRITIC_TERMS, HierEnv
from hiercontrol.training.randomization import PRIVILEGED_NAMES, rotate_gravity
from hiercontrol.training.symmetry import augment, mirror_maps
from hiercontrol.training.train import train
from hiercontrol.types import Command, RobotState

REFLECT = np.array([1.0, -1.0, 1.0])
LEG_MIRROR = [1, 0, 3, 2]


@pytest.mark.parametrize("name", ["a1", "go1"])
def test_joint_mirror_reflects_the_feet(name, rng):
    robot = load_robot(name)
    perm, sign = robot.joint_mirror
    assert np.array_equal(perm[perm], np.arange(12)) and np.array_equal(sign[perm], sign)
    assert sign.tolist() == [-1.0, 1.0, 1.0] * 4  # hip abduction flips, thigh and calf keep
    q = rng.uniform(robot.q_lower, robot.q_upper, (5, 12)).clip(-2.5, 2.5)
    feet, feet_m = robot.foot_positions(q), robot.foot_positions(sign * q[:, perm])
    np.testing.assert_allclose(feet_m, feet[:, LEG_MIRROR] * REFLECT, atol=1e-9)


def mirrored(state: RobotState, cmd: Command, perm, sign) -> tuple[RobotState, Command]:
    w, x, y, z = state.base_quat.T
    m = RobotState(
        base_pos=state.base_pos * REFLECT,
        base_quat=np.stack([w, -x, y, -z], axis=1),  # R -> M R M
        base_lin_vel=state.base_lin_vel * REFLECT,
        base_ang_vel=-state.base_ang_vel * REFLECT,  # axial
        gravity=state.gravity * REFLECT,
        q=sign * state.q[:, perm],
        qd=sign * state.qd[:, perm],
        contacts=state.contacts[:, LEG_MIRROR],
    )
    return m, Command(v_xy=cmd.v_xy * REFLECT[:2], yaw_rate=-cmd.yaw_rate, yaw=-cmd.yaw)


def random_state_and_command(make_state, rng, n: int) -> tuple[RobotState, Command]:
    cmd = Command(v_xy=rng.normal(size=(n, 2)), yaw_rate=rng.normal(size=n), yaw=rng.normal(size=n))
    return make_state(rng, n), cmd


@pytest.mark.parametrize("name", ["a1", "go1"])
def test_observation_mirror_is_the_mirrored_robots_observation(name, rng, random_state):
    """Mirror the robot, its command and the reference (half a period later): Table 1 of the
    mirror image is the signed permutation of Table 1."""
    robot = load_robot(name)
    perm, sign = robot.joint_mirror
    ref = TrotReference(robot)
    period = ref.gait[0]
    state, cmd = random_state_and_command(random_state, rng, 16)
    t = rng.uniform(0, 2, 16)
    obs = build_observation(state, ref.query(t, cmd), cmd, *ref.gait)
    state_m, cmd_m = mirrored(state, cmd, perm, sign)
    ref_m = ref.query(t + period / 2, cmd_m)
    np.testing.assert_allclose(sign * ref.query(t, cmd).q[:, perm], ref_m.q, atol=1e-9)
    obs_m = build_observation(state_m, ref_m, cmd_m, *ref.gait)
    operm, osign = observation_mirror(perm, sign)
    assert obs.shape[1] == OBS_DIM == len(operm)
    np.testing.assert_allclose(osign * obs[:, operm], obs_m, atol=1e-7)


@pytest.mark.parametrize("name", ["a1", "go1"])
@pytest.mark.parametrize("law_name", ["variable-impedance", "fixed-pd", "cubic-spring"])
def test_action_mirror_gives_the_mirrored_torques(law_name, name, rng, random_state):
    robot = load_robot(name)
    perm, sign = robot.joint_mirror
    law = make_law(law_name, robot.torque_limits)
    ref_gen = TrotReference(robot)
    state, cmd = random_state_and_command(random_state, rng, 8)
    state.q = state.q * 0.3 + np.tile([0.0, 0.8, -1.5], 4)
    t = rng.uniform(0, 2, 8)
    action = rng.uniform(-1, 1, (8, law.action_dim))
    tau = law.torque(state.q, state.qd, ref_gen.query(t, cmd), law.decode(action))
    state_m, cmd_m = mirrored(state, cmd, perm, sign)
    aperm, asign = law.action_mirror(perm, sign)
    ref_m = ref_gen.query(t + ref_gen.gait[0] / 2, cmd_m)
    tau_m = law.torque(state_m.q, state_m.qd, ref_m, law.decode(asign * action[:, aperm]))
    np.testing.assert_allclose(tau_m, sign * tau[:, perm], atol=1e-6)


def test_the_critic_extras_mirror_as_the_physics_says(rng):
    """The gravity tilt about x reverses in the mirror image; the critic's map negates exactly
    the column that carries it, and keeps friction, mass, pitch and the terrain heights."""
    g0 = np.array([0.0, 0.0, -9.81])
    roll, pitch = rng.uniform(-0.1, 0.1, 8), rng.uniform(-0.2, 0.2, 8)
    np.testing.assert_allclose(rotate_gravity(g0, -roll, pitch),
                               rotate_gravity(g0, roll, pitch) * REFLECT, atol=1e-12)  # fmt: skip
    env = HierEnv(EnvConfig(num_envs=3, nthread=1), seed=0)
    critic = env.get_observations()["critic"]
    col = OBS_DIM + PRIVILEGED_NAMES.index("gravity_roll")
    np.testing.assert_allclose(critic[:, col].numpy(), env.dr["roll"], rtol=1e-6)
    m = mirror_maps(env)["critic"]
    extras = range(OBS_DIM, OBS_DIM + 6)  # privileged, terrain height, curriculum height
    assert [int(m.perm[i]) for i in extras] == list(extras)
    assert [float(m.sign[i]) for i in extras] == [1, 1, -1, 1, 1, 1]


def test_the_critic_is_laid_out_as_critic_terms():
    """Each term of ``CRITIC_TERMS`` sits where the table says, so the mirror's signs, read from
    the same table, land on the right columns."""
    env = HierEnv(EnvConfig(num_envs=3, nthread=1), seed=0)
    env.curriculum.h[:] = [0.01, 0.02, 0.03]  # distinct from every other column
    critic = env._observe()["critic"].numpy()
    state = env._robot_state()
    x, y = state.base_pos[:, 0], state.base_pos[:, 1]
    want = {
        "privileged": env.randomizer.privileged(env.dr),
        "terrain_height": env.terrain.height(env._all_ids, x, y)[:, None],
        "curriculum_height": env.curriculum.h[:, None],
    }
    assert [name for name, _ in CRITIC_TERMS] == list(want)
    col = OBS_DIM
    for name, signs in CRITIC_TERMS:
        np.testing.assert_allclose(critic[:, col : col + len(signs)], want[name], rtol=1e-6)
        col += len(signs)
    pending = env.num_actions if env.cfg.critic_pending_action else 0
    assert col == critic.shape[1] - pending


def test_an_asymmetric_robot_is_refused(a1):
    import dataclasses

    lopsided = dataclasses.replace(
        a1, torque_limits=a1.torque_limits * np.r_[np.ones(3), 0.9 * np.ones(9)]
    )
    with pytest.raises(ValueError, match="torque limits are not left-right symmetric"):
        _ = lopsided.joint_mirror


def test_a_law_without_a_mirror_says_so(a1):
    from hiercontrol.interfaces import JointLaw
    from hiercontrol.joint_laws.variable_impedance import VariableImpedance

    class Custom(VariableImpedance):  # a user's law that has not declared its mirror
        action_mirror = JointLaw.action_mirror

    with pytest.raises(NotImplementedError, match="Custom does not define action_mirror"):
        Custom(a1.torque_limits).action_mirror(*a1.joint_mirror)


@pytest.mark.parametrize("pending", [True, False])
def test_augment_appends_the_mirror_image_of_each_group(pending):
    env = HierEnv(EnvConfig(num_envs=3, nthread=1, critic_pending_action=pending), seed=0)
    obs = env.get_observations()
    actions = torch.rand(3, env.num_actions) * 2 - 1
    env.step(actions)
    obs = env.get_observations()
    maps = mirror_maps(env)
    assert maps["critic"].perm.shape[0] == obs["critic"].shape[1]
    aug, act = augment(env, obs, actions)
    assert aug.batch_size[0] == 6 and act.shape == (6, env.num_actions)
    for key in ("policy", "critic"):
        assert torch.equal(aug[key][:3], obs[key])
        assert not torch.equal(aug[key][3:], obs[key])
        assert torch.equal(maps[key].apply(aug[key][3:]), obs[key])  # an involution
    assert torch.equal(maps["action"].apply(act[3:]), actions)
    if pending:  # the critic's pending action mirrors like the action
        pending_m = maps["action"].apply(obs["critic"][:, -env.num_actions :])
        assert torch.equal(aug["critic"][3:, -env.num_actions :], pending_m)
    assert augment(env, None, actions)[0] is None and augment(env, obs, None)[1] is None


def test_a_law_without_a_mirror_fails_before_the_first_rollout(tmp_path, monkeypatch):
    from hiercontrol.interfaces import JointLaw
    from hiercontrol.joint_laws.variable_impedance import VariableImpedance

    monkeypatch.setattr(VariableImpedance, "action_mirror", JointLaw.action_mirror)
    cfg = TrainConfig.model_validate({"env": {"num_envs": 4, "nthread": 1},
                                      "runner": {"iterations": 1, "num_steps_per_env": 2},
                                      "ppo": {"num_mini_batches": 1,
                                              "symmetry": {"augment": True}}})  # fmt: skip
    with pytest.raises(NotImplementedError, match="VariableImpedance does not define"):
        train(cfg, tmp_path, progress=False)
    assert not (tmp_path / "metrics.csv").exists() or len(
        (tmp_path / "metrics.csv").read_text().splitlines()) <= 1  # fmt: skip


def test_the_normaliser_sees_each_sample_and_its_mirror():
    from hiercontrol.training.symmetry import symmetric_normalization

    env = HierEnv(EnvConfig(num_envs=3, nthread=1), seed=0)
    seen = []

    class Model(torch.nn.Module):
        def update_normalization(self, obs):
            seen.append(obs)

    model = Model()
    symmetric_normalization(model, env)
    obs = env.get_observations()
    model.update_normalization(obs)
    assert seen[0].batch_size[0] == 6 and torch.equal(seen[0]["policy"][:3], obs["policy"])
    assert torch.equal(seen[0]["policy"][3:], mirror_maps(env)["policy"].apply(obs["policy"]))


def test_symmetry_config_reaches_rsl_rl_and_trains(tmp_path):
    base = {"name": "tiny", "env": {"num_envs": 8, "nthread": 2},
            "runner": {"iterations": 2, "num_steps_per_env": 4, "save_interval": 1},
            "ppo": {"num_mini_batches": 2, "num_learning_epochs": 1}}  # fmt: skip
    assert TrainConfig.model_validate(base).rsl_rl()["algorithm"]["symmetry_cfg"] is None
    base["ppo"]["symmetry"] = {"augment": True, "mirror_loss_coeff": 0.1}
    cfg = TrainConfig.model_validate(base)
    sym = cfg.rsl_rl()["algorithm"]["symmetry_cfg"]
    assert sym["use_data_augmentation"] and sym["use_mirror_loss"]
    assert sym["mirror_loss_coeff"] == 0.1
    row = train(cfg, tmp_path, progress=False)
    assert row["iteration"] == 1
    rows = (tmp_path / "metrics.csv").read_text().splitlines()
    col = rows[0].split(",").index("symmetry_loss")
    assert all(float(r.split(",")[col]) > 0 for r in rows[1:])  # the mirror loss was computed
    # the mirror loss alone: rsl-rl mirrors the observations itself (no augmentation)
    base["ppo"]["symmetry"] = {"augment": False, "mirror_loss_coeff": 0.1}
    row = train(TrainConfig.model_validate(base), tmp_path / "loss_only", progress=False)
    assert row["iteration"] == 1
