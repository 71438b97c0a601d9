"""The MuJoCo Warp backend (Warp's CPU device) against the C backend on the training spec.

Four worlds, each the same start state and control rows on both backends:
0 flat ground (the floor plane raised to 0, terrain switched off), 1 the same randomised
(friction, gravity, mass, joint damping), 2 an uneven heightfield under the spawn strip (flat
there), 3 uneven ground (4 cm) away from it, randomised. 0.5 s simulated: a 3 cm drop, then the
thighs and calves swing at 3 Hz under kp 40, kd 1.

Stepping needs Warp's kernels compiled (about a minute on 2 cores for a cold cache in
~/.cache/warp or $WARP_CACHE_PATH, ~1 s warm). The parity tests (physics on both backends, the
device path, the training env's device step against the C env) run in the default suite, as the
scale-out study asks; the two-iteration training run on Warp is ``slow``.
"""

import mujoco
import numpy as np
import pytest

pytest.importorskip("mujoco_warp")
torch = pytest.importorskip("torch")

from hiercontrol.sim.batched import BatchedSim  # noqa: E402
from hiercontrol.sim.warp_backend import (  # noqa: E402
    PARK_DEPTH,
    STAND_HEIGHT,
    STAND_Q,
    WarpSim,
    as_device_sim,
    training_spec,
)
from hiercontrol.terrains.periodic import TerrainConfig  # noqa: E402
from hiercontrol.training.randomization import RandomizationConfig, Randomizer  # noqa: E402
from hiercontrol.training.terrain_bank import TerrainBank  # noqa: E402

N, S, WINDOWS = 4, 20, 25  # 25 windows of 20 ms: 0.5 s
X0 = np.array([0.0, 0.0, 0.0, 2.0])  # world 3 starts off the flat spawn strip
HEIGHT = np.array([0.0, 0.0, 0.04, 0.04])
RANDOMISED = (1, 3)
FLAT, HFIELD = [0, 1], [2, 3]
# max |warp - C| over the 0.5 s (measured: flat 2.6e-7 m, 1.9e-7, 1.2e-6 rad, 4.6e-5 rad/s,
# 1.1e-3 N; heightfield 5.7e-3 m, 6.4e-3, 3.7e-2 rad)
FLAT_TOL = {"base_pos": 1e-5, "base_quat": 1e-5, "q": 5e-5, "qd": 5e-3, "touch": 0.05}
HFIELD_TOL = {"base_pos": 0.015, "base_quat": 0.02, "q": 0.1, "qd_rms": 0.5}
IMPULSE_RTOL = 0.05  # foot touch impulse against the vertical impulse of C's motion


def _build(a1, cls, cfg, spec):
    sim = cls(a1, N, spec, strict=True) if cls is WarpSim else cls(a1, N, spec)
    bank = TerrainBank(sim, cfg, N, fit=True)
    bank.regenerate(np.arange(N), HEIGHT, np.random.default_rng(0))
    m = sim.nominal
    bodies = [b for b in range(1, m.nbody) if m.body_rootid[b] == m.body("base").id]
    ground = [m.geom("floor").id, m.geom("terrain").id]
    rz = Randomizer(
        m, bodies, ground, RandomizationConfig(joint_damping=(0.0, 1.0)), joints=a1.joint_names
    )
    values = rz.sample(N, np.random.default_rng(1))
    for i in RANDOMISED:
        rz.apply(sim.models[i], values, i)
    q = np.broadcast_to(np.tile(STAND_Q, 4), (N, 12)).copy()
    base = np.zeros((N, 3))
    base[:, 0] = X0
    base[:, 2] = STAND_HEIGHT + bank.height(np.arange(N), base[:, 0], base[:, 1])
    sim.reset_envs(np.arange(N), q, base)
    return sim, q


@pytest.fixture(scope="module")
def sims(a1):
    cfg = TerrainConfig(kinds=("flat", "flat", "uneven", "uneven"))
    spec = training_spec(a1, cfg)
    c, q = _build(a1, BatchedSim, cfg, spec)
    w, _ = _build(a1, WarpSim, cfg, spec)
    # the host side of a reset is BatchedSim's: the same start states and sensors
    assert np.array_equal(w.state, c.state)
    assert np.array_equal(w.last_sensordata, c.last_sensordata)
    return c, w, q


def _controls(sim, q, window):
    t = (window * S + np.arange(S)) * 1e-3
    swing = 0.25 * np.sin(2 * np.pi * 3 * t)[None, :, None] * np.array([0.0, 1.0, 1.0] * 4)
    kp, kd = np.full((N, S, 12), 40.0), np.full((N, S, 12), 1.0)
    return sim.affine_controls(kp, kd, kp * (q[:, None, :] + swing))


def test_per_world_model_fields(sims):
    """Each world carries its host model: terrain copy, parked geoms, randomised parameters."""
    c, w, _ = sims
    m = w.nominal
    terrain, floor = m.geom("terrain").id, m.geom("floor").id
    dataid = w._views["geom_dataid"].cpu().numpy()
    assert list(dataid[:, terrain]) == list(range(N))  # one heightfield copy per world
    hf = w._hf_data.cpu().numpy().reshape(N, -1)
    hsize = w._hf_size.cpu().numpy()
    gpos = w._views["geom_pos"].cpu().numpy()
    xpos = w._geom_xpos.cpu().numpy()
    for i in range(N):
        host = w.models[i]
        assert np.allclose(hf[i], host.hfield_data, atol=1e-7)
        assert np.allclose(hsize[i], host.hfield_size[0])
        assert np.allclose(w._views["body_mass"][i].cpu().numpy(), host.body_mass, rtol=1e-6)
        assert np.allclose(w._views["geom_friction"][i].cpu().numpy(), host.geom_friction)
        assert np.allclose(w._views["gravity"][i].cpu().numpy(), host.opt.gravity, rtol=1e-6)
        assert np.allclose(
            w._views["dof_damping"][i].cpu().numpy(), host.dof_damping, rtol=1e-6, atol=1e-7
        )
        off = host.geom_contype[terrain] == 0
        assert off == (i in FLAT)  # the bank switches the terrain off on flat maps ...
        expect = host.geom_pos[terrain, 2] - (PARK_DEPTH if off else 0.0)  # ... Warp parks it
        assert gpos[i, terrain, 2] == pytest.approx(expect)
        assert xpos[i, terrain, 2] == pytest.approx(expect)  # static geoms' global pose too
        assert xpos[i, floor, 2] == pytest.approx(host.geom_pos[floor, 2])
    assert not np.allclose(hf[2], hf[3])  # the uneven maps are the worlds' own
    mass = w._views["body_mass"].sum(dim=1)
    assert mass[1] != pytest.approx(float(mass[0]))  # randomised world 1 is not world 0


def test_strict_rejects_a_write_that_would_be_lost(sims):
    _, w, _ = sims
    m = w.models[0]
    saved = m.geom_solref.copy()
    m.geom_solref[:, 0] = 0.05  # batched in mujoco-warp, but not carried by the backend
    try:
        with pytest.raises(NotImplementedError, match="geom_solref"):
            w.check_host_model(0)
    finally:
        m.geom_solref[:] = saved
    w.check_host_model(0)


@pytest.fixture(scope="module")
def rollouts(sims):
    c, w, q = sims
    out = {}
    for name, sim in (("c", c), ("w", w)):
        st, se = zip(*(sim.run(_controls(sim, q, k)) for k in range(WINDOWS)), strict=True)
        out[name] = (np.concatenate(st, axis=1), np.concatenate(se, axis=1))
    return out


def _diffs(rollouts, worlds):
    (sc, ec), (sw, ew) = rollouts["c"], rollouts["w"]
    d = np.abs(sc[worlds] - sw[worlds])
    nq = 19
    return {
        "base_pos": d[..., 1:4].max(),
        "base_quat": d[..., 4:8].max(),
        "q": d[..., 8 : 1 + nq].max(),
        "qd": d[..., 1 + nq + 6 :].max(),
        "qd_rms": np.sqrt((d[..., 1 + nq + 6 :] ** 2).mean()),
        "touch": np.abs(ec[worlds] - ew[worlds]).max(),
    }


def test_parity_flat_ground(rollouts):
    sc = rollouts["c"][0]
    assert np.abs(sc[FLAT, -1, 1:4] - sc[FLAT, 0, 1:4]).max() > 0.01  # it moved
    assert (rollouts["c"][1][FLAT][..., -4:] > 10).any()  # the feet carried load
    d = _diffs(rollouts, FLAT)
    for k, tol in FLAT_TOL.items():
        assert d[k] <= tol, (k, d[k], tol)


def test_parity_heightfield(rollouts, sims):
    d = _diffs(rollouts, HFIELD)
    for k, tol in HFIELD_TOL.items():
        assert d[k] <= tol, (k, d[k], tol)
    # contact forces: Warp's foot touch impulse against the vertical impulse C's motion needed
    # (C's own touch sum over-counts on a heightfield: its many prism contacts, some with
    # sloped normals, each add their normal force)
    c, w, _ = sims
    sc = rollouts["c"][0]
    ew = rollouts["w"][1]
    base = w.nominal.body("base").id
    for i in HFIELD:
        host = c.models[i]
        mass = host.body_subtreemass[base]
        vz = sc[i, :, 1 + 19 + 2]
        v0 = 0.0  # the reset state is at rest
        impulse = mass * (-host.opt.gravity[2] * WINDOWS * S * 1e-3 + vz[-1] - v0)
        touch = ew[i, :, -4:].sum() * 1e-3
        assert touch == pytest.approx(impulse, rel=IMPULSE_RTOL), (i, touch, impulse)
    # no fall on either backend (non-foot touch sensors read zero)
    for name in ("c", "w"):
        assert not (rollouts[name][1][..., :-4] > 0).any()


def test_device_path_matches_host_path(sims):
    """``run_torch`` returns device tensors (Warp memory, no copy) equal to ``run``'s."""
    _, w, q = sims
    start, warm = w.state.copy(), w._warm.clone()  # the solver's warm start is state too
    ctrl = _controls(w, q, 0)
    st_host, se_host = w.run(ctrl)
    w.push_state(torch.as_tensor(start))
    w._warm.copy_(warm)
    st, se = w.run_torch(torch.as_tensor(ctrl, dtype=torch.float32))
    assert isinstance(st, torch.Tensor) and st.dtype == torch.float32
    assert st.device == w.torch_device and st.shape == (N, S, w.nstate)
    assert np.array_equal(st.numpy().astype(np.float64), st_host)
    assert np.array_equal(se.numpy().astype(np.float64), se_host)
    assert torch.equal(w.device_state(), st[:, -1])
    assert st.data_ptr() == w._windows[S][1].ptr  # a view of Warp's array, not a copy
    w.state[:] = start


def test_device_path_refuses_a_host_sim(sims, a1):
    """The device path's window needs the Warp twin: a C ``BatchedSim`` is refused by type
    when the window is built, not at its first ``device_state``."""
    from hiercontrol.joint_laws import make_law
    from hiercontrol.rates import Rates
    from hiercontrol.training.window import WindowRunner

    c, w, _ = sims
    assert as_device_sim(w) is w
    law, rates = make_law("variable-impedance", a1.torque_limits), Rates(latency_s=0.02)
    with pytest.raises(TypeError, match="the device path needs a WarpSim, got BatchedSim"):
        WindowRunner(c, law, None, rates, device_path=True)
    assert WindowRunner(w, law, None, rates, device_path=True).device_sim is w


def test_layout_matches(sims):
    c, w, _ = sims
    assert w.nstate == c.nstate and w.nsensordata == c.nominal.nsensordata
    assert mujoco.mj_stateSize(w.nominal, mujoco.mjtState.mjSTATE_FULLPHYSICS) == w.nstate
    assert np.array_equal(w.joint_qpos, c.joint_qpos) and w.dt == c.dt


# -- the training env on the device path -----------------------------------------------------


def _env_steps(cfg, steps: int, seed: int = 0):
    from hiercontrol.training.env import HierEnv

    env = HierEnv(cfg, seed=seed)
    gen = torch.Generator().manual_seed(seed)
    out = []
    for _ in range(steps):
        a = 0.3 * (2 * torch.rand(cfg.num_envs, env.num_actions, generator=gen) - 1)
        out.append(env.step(a))
    return env, out


def test_env_device_path_tracks_the_c_env():
    """``HierEnv`` on the Warp backend keeps its step on the device (torch float32 throughout)
    and follows the C env from the same seed: 6 steps (0.12 s) on the curriculum's flat start,
    observations within 1e-3 (measured 1.6e-5), rewards within 1e-3."""
    from hiercontrol.training.config import EnvConfig

    w_env, w = _env_steps(EnvConfig(num_envs=4, backend="warp", device="cpu"), 6)
    _, c = _env_steps(EnvConfig(num_envs=4), 6)
    assert isinstance(w_env.t, torch.Tensor) and w_env.t.dtype == torch.float32
    assert isinstance(w_env.window.fresh, torch.Tensor)
    for (wo, wr, wd, we), (co, cr, cd, ce) in zip(w, c, strict=True):
        assert wo["policy"].device == w_env.sim.torch_device
        assert (wo["policy"] - co["policy"]).abs().max() < 1e-3
        assert (wo["critic"] - co["critic"]).abs().max() < 1e-3
        assert (wr - cr).abs().max() < 1e-3 and torch.equal(wd, cd)
        assert we["log"].keys() == ce["log"].keys()  # the logs: one host copy, the same means
        for k, v in ce["log"].items():
            assert abs(we["log"][k] - v) < 1e-3 * max(1.0, abs(v)), k


def test_env_device_path_wraps_the_worlds_bases():
    """A base that leaves the terrain's period is moved back by whole periods in the worlds
    themselves (``device_state`` is a copy), as the C env moves it in its host state."""
    from hiercontrol.training.config import EnvConfig
    from hiercontrol.training.env import HierEnv

    env = HierEnv(EnvConfig(num_envs=2, backend="warp", device="cpu"), seed=0)
    length = env.cfg.terrain.length
    x = env.device_sim.device_state()[:, 1]
    env.device_sim.set_base_xy(x + length, env.device_sim.device_state()[:, 2])
    env.step(torch.zeros(2, env.num_actions))
    x_after = env.device_sim.device_state()[:, 1]
    assert torch.all((x_after >= 0) & (x_after < length)), x_after


@pytest.mark.slow
def test_env_device_path_resets_and_trains(tmp_path):
    """Two PPO iterations end to end on the Warp backend; a reset mid-run (every env forced to
    time out) uploads the new episode's rows: the clocks restart and the obs stay finite."""
    from hiercontrol.training.config import EnvConfig, TrainConfig
    from hiercontrol.training.train import train

    env, _ = _env_steps(EnvConfig(num_envs=4, backend="warp", device="cpu"), 1)
    env.episode_length_buf[:] = env.max_episode_length - 1
    obs, _, done, extras = env.step(torch.zeros(4, env.num_actions))
    assert done.all() and extras["time_outs"].all()
    assert torch.equal(env.t, torch.zeros(4)) and torch.isfinite(obs["critic"]).all()
    assert env.window.fresh.all()
    cfg = TrainConfig.model_validate({
        "name": "warp", "env": {"num_envs": 4, "backend": "warp", "device": "cpu"},
        "runner": {"iterations": 2, "num_steps_per_env": 4, "save_interval": 1},
        "ppo": {"num_mini_batches": 2, "num_learning_epochs": 1},
    })  # fmt: skip
    row = train(cfg, tmp_path, progress=False)
    assert row["iteration"] == 1 and (tmp_path / "checkpoint.pt").exists()
