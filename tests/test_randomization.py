"""Domain randomization of Table 2: ranges, writing into a model, disabled, determinism."""

import copy

import mujoco
import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.terrains.periodic import TerrainConfig, add_terrain
from hiercontrol.training.randomization import PRIVILEGED_NAMES, RandomizationConfig, Randomizer


@pytest.fixture(scope="module")
def world(a1):
    spec = a1.mj_spec()
    add_terrain(spec, TerrainConfig())
    model = spec.compile()
    bodies = [b for b in range(1, model.nbody) if model.body_rootid[b] == model.body("base").id]
    ground = [model.geom("floor").id, model.geom("terrain").id]
    return model, bodies, ground


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def test_samples_in_range_and_spread(world, rng):
    model, bodies, ground = world
    cfg = RandomizationConfig()
    v = Randomizer(model, bodies, ground, cfg).sample(4000, rng)
    for key, (lo, hi) in [
        ("friction", cfg.friction),
        ("roll", cfg.gravity_roll),
        ("pitch", cfg.gravity_pitch),
        ("mass_scale", cfg.mass_scale),
    ]:
        assert v[key].shape == (4000,)
        assert v[key].min() >= lo and v[key].max() <= hi
        assert v[key].std() > 0.25 * (hi - lo)  # uniform: 0.289 (hi - lo)
        assert v[key].min() < lo + 0.01 * (hi - lo) and v[key].max() > hi - 0.01 * (hi - lo)
    assert v["gravity"].shape == (4000, 3)


def test_gravity_is_the_nominal_rotated_about_x_then_y(world, rng):
    model, bodies, ground = world
    v = Randomizer(model, bodies, ground).sample(50, rng)
    g0 = model.opt.gravity
    expected = np.stack(
        [rot_y(p) @ rot_x(r) @ g0 for r, p in zip(v["roll"], v["pitch"], strict=True)]
    )
    np.testing.assert_allclose(v["gravity"], expected, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(v["gravity"], axis=1), 9.81)
    g = v["gravity"] / 9.81
    np.testing.assert_allclose(np.arcsin(g[:, 1]), v["roll"], atol=1e-12)
    np.testing.assert_allclose(np.arctan2(-g[:, 0], -g[:, 2]), v["pitch"], atol=1e-12)


def test_apply_writes_the_values(world, rng):
    nominal, bodies, ground = world
    r = Randomizer(nominal, bodies, ground)
    v = r.sample(3, rng)
    model = copy.deepcopy(nominal)
    others = [g for g in range(nominal.ngeom) if g not in ground]
    for i in range(3):
        r.apply(model, v, i)
        s = v["mass_scale"][i]
        np.testing.assert_allclose(model.body_mass[bodies], nominal.body_mass[bodies] * s)
        np.testing.assert_allclose(model.body_inertia[bodies], nominal.body_inertia[bodies] * s)
        total0 = nominal.body_mass[bodies].sum()
        assert model.body_mass[bodies].sum() == pytest.approx(total0 * s)
        base = nominal.body("base").id
        assert model.body_subtreemass[base] == pytest.approx(nominal.body_subtreemass[base] * s)
        np.testing.assert_allclose(model.geom_friction[ground, 0], v["friction"][i])
        np.testing.assert_array_equal(model.geom_friction[others], nominal.geom_friction[others])
        np.testing.assert_allclose(model.opt.gravity, v["gravity"][i])
        assert np.linalg.norm(model.opt.gravity) == pytest.approx(9.81)
    data = mujoco.MjData(model)
    data.qpos[2] = 0.4
    for _ in range(20):
        mujoco.mj_step(model, data)
    assert np.isfinite(data.qpos).all()
    # the tilt acts: a free fall drifts along the gravity's horizontal components
    np.testing.assert_allclose(np.sign(data.qvel[:2]), np.sign(v["gravity"][2, :2]))


def test_disabled_gives_the_nominal_model(world, rng):
    nominal, bodies, ground = world
    r = Randomizer(nominal, bodies, ground, RandomizationConfig(enabled=False))
    v = r.sample(4, rng)
    np.testing.assert_allclose(v["friction"], nominal.geom_friction[ground[0], 0])
    np.testing.assert_allclose(v["gravity"], np.tile(nominal.opt.gravity, (4, 1)))
    np.testing.assert_array_equal(v["mass_scale"], 1.0)
    model = copy.deepcopy(nominal)
    Randomizer(nominal, bodies, ground).apply(
        model, Randomizer(nominal, bodies, ground).sample(1, rng), 0
    )
    r.apply(model, v, 2)
    np.testing.assert_allclose(model.body_mass, nominal.body_mass)
    np.testing.assert_allclose(model.body_inertia, nominal.body_inertia)
    np.testing.assert_allclose(model.opt.gravity, nominal.opt.gravity)
    np.testing.assert_allclose(model.geom_friction, nominal.geom_friction)


def test_same_seed_same_values(world):
    r = Randomizer(*world)
    a = r.sample(8, np.random.default_rng(5))
    b = r.sample(8, np.random.default_rng(5))
    c = r.sample(8, np.random.default_rng(6))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        assert not np.array_equal(a[k], c[k])


def test_privileged_columns(world, rng):
    r = Randomizer(*world)
    v = r.sample(6, rng)
    p = r.privileged(v)
    assert p.shape == (6, len(PRIVILEGED_NAMES))
    np.testing.assert_array_equal(p[:, 0], v["friction"])
    np.testing.assert_array_equal(p[:, 1], v["mass_scale"])
    np.testing.assert_array_equal(p[:, 2:], np.stack([v["roll"], v["pitch"]], axis=1))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"friction": (0.7, 0.3)}, "friction"),
        ({"friction": (-0.1, 0.5)}, "friction"),
        ({"mass_scale": (0.0, 1.4)}, "mass_scale"),
        ({"gravity_pitch": (0.2, -0.2)}, "gravity_pitch"),
        ({"gravity_roll": (0.1,)}, "gravity_roll"),
        ({"bogus": True}, "bogus"),
    ],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ValidationError, match=field):
        RandomizationConfig(**kwargs)


def test_needs_bodies_and_ground(world):
    model, bodies, _ = world
    with pytest.raises(ValueError, match="ground geom"):
        Randomizer(model, bodies, [])


def test_ground_friction_acts_in_contacts(a1):
    """The ground's (randomised) friction must be the contact's, not the robot geoms' 1.0."""
    import mujoco

    from hiercontrol.terrains.periodic import TerrainConfig, add_terrain

    spec = a1.mj_spec()
    add_terrain(spec, TerrainConfig())
    m = spec.compile()
    for g in ("floor", "terrain"):
        m.geom_friction[m.geom(g).id, 0] = 0.3
    d = mujoco.MjData(m)
    d.qpos[2] = 0.31
    d.qpos[7:] = np.tile([0.0, 0.8, -1.6], 4)
    for _ in range(50):
        mujoco.mj_step(m, d)
    assert d.ncon > 0
    assert np.allclose([d.contact[i].friction[0] for i in range(d.ncon)], 0.3)


def test_actuator_randomisation_is_off_by_default_and_writes_the_leg_joints():
    import numpy as np

    from hiercontrol.training.config import EnvConfig
    from hiercontrol.training.env import HierEnv

    plain = HierEnv(EnvConfig(num_envs=2, nthread=1), seed=3)
    m0 = plain.sim.nominal
    assert "motor_strength" not in plain.dr
    np.testing.assert_array_equal(plain.sim.models[0].actuator_gear, m0.actuator_gear)
    cfg = EnvConfig(num_envs=2, nthread=1, randomization={
        "joint_damping": (1.0, 2.0), "frictionloss": (0.1, 0.2), "armature": (0.02, 0.03),
        "motor_strength": (0.5, 0.5), "solref_timeconst": (0.03, 0.05)})  # fmt: skip
    env = HierEnv(cfg, seed=3)
    r, m = env.randomizer, env.sim.models[1]
    assert ((m.dof_damping[r.dofs] >= 1.0) & (m.dof_damping[r.dofs] <= 2.0)).all()
    assert ((m.dof_frictionloss[r.dofs] >= 0.1) & (m.dof_frictionloss[r.dofs] <= 0.2)).all()
    assert ((m.dof_armature[r.dofs] >= 0.02) & (m.dof_armature[r.dofs] <= 0.03)).all()
    np.testing.assert_allclose(m.actuator_gear[r.acts, 0], 0.5 * m0.actuator_gear[r.acts, 0])
    np.testing.assert_allclose(m.jnt_actfrcrange[r.jids], 0.5 * m0.jnt_actfrcrange[r.jids])
    assert m.dof_damping[:6].max() == 0.0  # the free base is left alone
    assert np.all(m.geom_solref[:, 0] == env.dr["solref_timeconst"][1])
    assert 0.03 <= env.dr["solref_timeconst"][1] <= 0.05
    np.testing.assert_array_equal(plain.sim.models[0].geom_solref, m0.geom_solref)
    env.step(__import__("torch").zeros(2, 72))


def test_actuator_ranges_are_validated():
    import pytest
    from pydantic import ValidationError

    from hiercontrol.training.randomization import RandomizationConfig

    with pytest.raises(ValidationError, match="motor_strength must be > 0"):
        RandomizationConfig(motor_strength=(0.0, 1.0))
    with pytest.raises(ValidationError, match=r"solref_timeconst must lie in \[0.004, 0.1\]"):
        RandomizationConfig(solref_timeconst=(0.001, 0.05))
    with pytest.raises(ValidationError, match="joint_damping must be >= 0"):
        RandomizationConfig(joint_damping=(-1.0, 1.0))
