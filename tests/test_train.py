"""Training: smoke run, determinism, resume (also after SIGKILL), config validation."""

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from pydantic import ValidationError

from hiercontrol import checkpoint
from hiercontrol.training.config import TrainConfig
from hiercontrol.training.train import train

ROOT = Path(__file__).resolve().parents[1]


def tiny(**over) -> TrainConfig:
    data = {
        "name": "tiny",
        "env": {"num_envs": 8, "nthread": 2},
        "runner": {"iterations": 2, "num_steps_per_env": 4, "save_interval": 1},
        "ppo": {"num_mini_batches": 2, "num_learning_epochs": 1},
    }
    for k, v in over.items():
        data.setdefault(k, {}).update(v) if isinstance(v, dict) else data.__setitem__(k, v)
    return TrainConfig.model_validate(data)


def read_rows(run: Path) -> list[dict]:
    with (run / "metrics.csv").open() as f:
        return list(csv.DictReader(f))


def launch(tmp_path: Path, cfg: TrainConfig):
    """``hiercontrol train`` in a subprocess: (run dir, command, environment, process)."""
    cfg.to_yaml(tmp_path / "cfg.yaml")
    run = tmp_path / "run"
    cmd = [sys.executable, "-m", "hiercontrol.cli", "train", "--config", str(tmp_path / "cfg.yaml"),
           "--run-dir", str(run), "--no-progress"]  # fmt: skip
    env = {**os.environ, "GIT_PYTHON_REFRESH": "quiet"}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    return run, cmd, env, proc


def test_two_iteration_smoke_run(tmp_path):
    row = train(tiny(), tmp_path, progress=False)
    assert row["iteration"] == 1
    rows = read_rows(tmp_path)
    assert [int(r["iteration"]) for r in rows] == [0, 1]
    assert (tmp_path / "config.yaml").exists() and list(tmp_path.glob("events.out.tfevents.*"))
    assert "# rsl-rl-lib: " in (tmp_path / "config.yaml").read_text()
    ckpt = checkpoint.load(tmp_path / "checkpoint.pt")
    assert ckpt["iter"] == 1 and ckpt["config"]["env"]["num_envs"] == 8
    assert TrainConfig.from_yaml(tmp_path / "config.yaml") == tiny()


def test_same_seed_same_first_iterations(tmp_path):
    a = train(tiny(), tmp_path / "a", progress=False)
    b = train(tiny(), tmp_path / "b", progress=False)
    ka = checkpoint.load(tmp_path / "a" / "checkpoint.pt")["actor_state_dict"]
    kb = checkpoint.load(tmp_path / "b" / "checkpoint.pt")["actor_state_dict"]
    assert a["mean_reward"] == b["mean_reward"]
    assert all(torch.equal(ka[k], kb[k]) for k in ka)


def test_resume_continues_iterations_and_curriculum(tmp_path):
    train(tiny(), tmp_path, progress=False)
    before = checkpoint.load(tmp_path / "checkpoint.pt")
    train(tiny(runner={"iterations": 1}), tmp_path, resume=tmp_path / "checkpoint.pt",
          progress=False)  # fmt: skip
    after = checkpoint.load(tmp_path / "checkpoint.pt")
    assert after["iter"] == before["iter"] + 1
    assert [int(r["iteration"]) for r in read_rows(tmp_path)] == [0, 1, 2]
    assert "optimizer_state_dict" in after and after["curriculum"]["n_env"] == 8


def test_an_archive_drops_the_optimiser_and_resumes_with_adam_fresh(tmp_path, capsys):
    train(tiny(), tmp_path / "a", progress=False)
    full = checkpoint.load(tmp_path / "a" / "checkpoint.pt")
    arch = checkpoint.archive(tmp_path / "a" / "checkpoint.pt", tmp_path / "policy" / "ckpt.pt")
    kept = checkpoint.load(arch)
    assert checkpoint.is_archive(kept) and not checkpoint.is_archive(full)
    assert set(full) - set(kept) == {"optimizer_state_dict"}
    assert all(torch.equal(full["actor_state_dict"][k], kept["actor_state_dict"][k])
               for k in full["actor_state_dict"])  # fmt: skip
    assert checkpoint.deployment_meta(kept) == checkpoint.deployment_meta(full)
    assert checkpoint.deployment_meta(kept)["law"] == "variable-impedance"
    capsys.readouterr()
    train(tiny(runner={"iterations": 1}), tmp_path / "b", resume=arch, progress=False)
    assert "Adam starts fresh" in capsys.readouterr().out
    resumed = checkpoint.load(tmp_path / "b" / "checkpoint.pt")
    assert resumed["iter"] == full["iter"] + 1 and "optimizer_state_dict" in resumed
    # the fresh Adam took one step per mini-batch and epoch: its step count is that of one update
    steps = {int(v["step"]) for v in resumed["optimizer_state_dict"]["state"].values()}
    assert steps == {2}


def test_checkpoint_that_does_not_fit_says_why(tmp_path):
    train(tiny(), tmp_path, progress=False)
    with pytest.raises(ValueError, match="env.law='variable-impedance'"):
        train(tiny(env={"law": "fixed-pd"}), tmp_path / "b", resume=tmp_path / "checkpoint.pt",
              progress=False)  # fmt: skip


def test_sigkill_loses_at_most_one_save_interval(tmp_path):
    cfg = tiny(runner={"iterations": 200, "save_interval": 1})
    run, cmd, env, proc = launch(tmp_path, cfg)
    ckpt_path = run / "checkpoint.pt"
    deadline = time.time() + 120
    while time.time() < deadline:
        if ckpt_path.exists() and checkpoint.load(ckpt_path)["iter"] >= 2:
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(read_rows(run))  # iterations that finished before the kill
    saved = checkpoint.load(ckpt_path)["iter"]  # the file is whole: atomic writes
    assert done - 1 - saved <= cfg.runner.save_interval
    resume = [*cmd, "--resume", str(ckpt_path), "--iterations", "1"]
    rc = subprocess.run(resume, cwd=ROOT, env=env, capture_output=True).returncode
    assert rc == 0
    assert checkpoint.load(ckpt_path)["iter"] == saved + 1


def test_bad_config_names_the_key(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("env:\n  num_envs: 8\n  lattency_ms: 20\n")
    with pytest.raises(ValidationError, match="lattency_ms"):
        TrainConfig.from_yaml(p)
    with pytest.raises(ValidationError, match="gamma"):
        TrainConfig.model_validate({"ppo": {"gamma": 1.5}})


@pytest.mark.parametrize("name", ["a1_vi_lat20", "a1_vi_lat0", "a1_pd_lat20", "a1_pd_lat0"])
def test_presets_load(name):
    cfg = TrainConfig.from_yaml(ROOT / "configs" / f"{name}.yaml")
    assert cfg.name == name and cfg.env.num_envs in (512, 1024)


def mean_action_return(cfg: TrainConfig, ckpt: Path, num_envs: int = 8) -> float:
    """Mean return of one episode of the checkpoint's mean action, from fixed starts (seed
    1234): no exploration noise, and no episode cut short by the end of an iteration."""
    import numpy as np

    from hiercontrol.deploy.compose import load_mlp_policy
    from hiercontrol.training.env import HierEnv

    env = HierEnv(cfg.env.model_copy(update={"num_envs": num_envs}), seed=1234)
    policy = load_mlp_policy(ckpt, env.num_actions, hidden_dims=cfg.runner.hidden_dims)
    alive, total = np.ones(num_envs, bool), np.zeros(num_envs)
    for _ in range(env.max_episode_length):
        action = policy.act(env.get_observations()["policy"].numpy().astype(np.float64))
        _, rew, done, _ = env.step(torch.as_tensor(action, dtype=torch.float32))
        total += alive * rew.numpy()  # a fallen env's next episode does not count
        alive &= ~done.numpy()
    return float(total.mean())


def test_forty_tiny_iterations_raise_the_return(tmp_path):
    """Learning, fast: 40 iterations of 32 envs x 8 steps on flat ground, 1 s episodes.

    Over seeds 0-9 the last policy's return was 1.37-1.66 x the first's (seed 0: 1.50); with
    a learning rate of 1e-8 (nothing learnt) 1.00-1.01. Episode figures from the training
    log would not do: an iteration's finished episodes are those short enough to have ended.
    """
    cfg = tiny(
        env={"num_envs": 32, "episode_length_s": 1.0, "terrain": {"kinds": ["flat"]},
             "randomization": {"enabled": False}},
        runner={"iterations": 40, "num_steps_per_env": 8, "save_interval": 39,
                "keep_checkpoints": True, "hidden_dims": [64, 64], "torch_threads": 1},
        ppo={"num_mini_batches": 2, "num_learning_epochs": 5},
    )  # fmt: skip
    train(cfg, tmp_path, progress=False)
    first = mean_action_return(cfg, tmp_path / "model_0.pt")
    last = mean_action_return(cfg, tmp_path / "model_39.pt")
    assert last > 1.2 * first, (first, last)


@pytest.mark.slow
def test_mean_episode_return_rises(tmp_path):
    """Learning: episodes get longer and their return rises. (The mean reward per step falls at
    first: the robot spends more steps in imperfect states instead of falling at once.)"""
    cfg = tiny(env={"num_envs": 64}, runner={"iterations": 60, "num_steps_per_env": 24,
                                             "save_interval": 60})  # fmt: skip
    train(cfg, tmp_path, progress=False)
    import numpy as np

    rows = read_rows(tmp_path)
    # an iteration in which no episode ended has no episode figures (NaN): skip those
    ret = np.array([float(r["episode_return"]) for r in rows])
    length = np.array([float(r["episode_length_s"]) for r in rows])
    assert np.isfinite(ret[:5]).all() and np.isfinite(ret[-10:]).sum() >= 3
    assert np.nanmean(ret[-10:]) > 1.3 * np.mean(ret[:5])
    assert np.nanmean(length[-10:]) > 1.3 * np.mean(length[:5])


def test_curriculum_command_plots_fig5(tmp_path, capsys):
    import json

    from hiercontrol.cli import main

    train(tiny(runner={"iterations": 1}), tmp_path, progress=False)
    capsys.readouterr()  # the runner prints its models
    png = tmp_path / "fig5.png"
    assert main(["curriculum", str(tmp_path / "checkpoint.pt"), "--plot", str(png), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_env"] == 8 and png.stat().st_size > 5000


def test_bench_env_prints_its_figures(capsys):
    import json

    from hiercontrol.cli import main

    assert main(["bench", "env", "--num-envs", "4", "--windows", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("env_steps_per_s", "physics_steps_per_s", "raw_physics_steps_per_s",
                "naive_physics_steps_per_s", "ratio", "rss_mib"):  # fmt: skip
        assert out[key] > 0
    assert out["physics_steps_per_s"] == pytest.approx(20 * out["env_steps_per_s"], rel=1e-3)
    assert out["collision"] == "heightfield"  # the training config's default


def test_bench_env_takes_the_box_collision(capsys):
    import json

    from hiercontrol.cli import main

    args = ["bench", "env", "--num-envs", "4", "--windows", "2", "--terrain", "mixed"]
    assert main([*args, "--collision", "boxes", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["collision"] == "boxes" and out["terrain"] == "mixed" and out["ratio"] > 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_saves_a_checkpoint(tmp_path, sig):
    cfg = tiny(runner={"iterations": 200, "save_interval": 1000})
    run, cmd, env, proc = launch(tmp_path, cfg)
    deadline = time.time() + 120
    while (
        time.time() < deadline and len(read_rows(run) if (run / "metrics.csv").exists() else []) < 2
    ):
        time.sleep(0.2)
    proc.send_signal(sig)
    assert proc.wait(timeout=60) == 130
    saved = checkpoint.load(run / "checkpoint.pt")["iter"]
    assert saved >= 1  # newer than the periodic save of iteration 0: the signal wrote it
    assert saved == len(read_rows(run)) - 1  # the last finished iteration, nothing lost


def test_initial_actor_outputs_the_configured_gains(tmp_path):
    import numpy as np

    from hiercontrol.joint_laws import VariableImpedance
    from hiercontrol.training.env import HierEnv
    from hiercontrol.training.runner import HierRunner

    cfg = tiny()
    env = HierEnv(cfg.env, seed=0)
    runner = HierRunner(env, cfg, tmp_path)
    actor = runner.alg.get_policy()
    with torch.no_grad():
        mean = actor(env.get_observations()).numpy()
    params = VariableImpedance(env.robot.torque_limits).decode(mean)
    g = cfg.actor.gains
    assert np.allclose(params.kp[:, 0], g["stance_kp"], rtol=0.05)
    assert np.allclose(params.kd[:, 1], g["swing_kd"], rtol=0.05)
    assert np.abs(params.tau_ff).max() < 0.5  # near zero feed-forward
    std = torch.exp(actor.distribution.log_std_param).detach().numpy()
    groups = env.law.action_groups()
    assert np.allclose(std[groups["gains"]], 0.4) and np.allclose(std[groups["feedforward"]], 0.1)


def test_unknown_std_group_is_refused(tmp_path):
    from hiercontrol.training.env import HierEnv
    from hiercontrol.training.runner import HierRunner

    cfg = tiny(actor={"std_groups": {"gainz": 0.3}})
    with pytest.raises(ValueError, match="gainz"):
        HierRunner(HierEnv(cfg.env, seed=0), cfg, tmp_path)


def test_first_episode_is_scored_against_its_own_budget():
    import numpy as np

    from hiercontrol.training.env import HierEnv

    env = HierEnv(tiny().env, seed=0)
    env.spread_episode_starts()
    start = env.episode_length_buf.numpy()
    assert (env.ep_budget == env.max_episode_length - start).all() and start.std() > 0
    env._reset(np.array([0]))
    assert env.ep_budget[0] == env.max_episode_length


def test_training_reward_is_scaled_and_critic_sees_the_pending_action():
    import numpy as np

    from hiercontrol.training.env import HierEnv

    cfgs = [tiny(env={"reward_scale": s, "critic_pending_action": p}).env
            for s, p in ((1.0, False), (0.02, True))]  # fmt: skip
    plain, ours = (HierEnv(c, seed=0) for c in cfgs)
    a = 0.3 * torch.ones(8, 72)
    o1, r1, *_ = plain.step(a)
    o2, r2, *_ = ours.step(a)
    assert torch.allclose(r2, 0.02 * r1)
    assert o2["critic"].shape[1] == o1["critic"].shape[1] + 72
    assert np.allclose(o2["critic"][:, -72:].numpy(), 0.3)


def test_a_checkpoint_from_before_rsl_rl_6_is_refused_in_one_line(tmp_path):
    """A checkpoint of rsl-rl 5.5.1 (the pinned old default, iteration 246, critic without the
    pending action): resuming it under today's default config names the mismatch and the key
    that fits it, and with that key it resumes."""
    old = ROOT / "tests" / "data" / "a1_vi_lat20_it246.pt"
    with pytest.raises(ValueError, match="critic_pending_action=false") as e:
        train(tiny(), tmp_path, resume=old, progress=False)
    assert "\n" not in str(e.value)
    row = train(tiny(env={"critic_pending_action": False, "num_envs": 1024},
                     runner={"iterations": 1}), tmp_path / "b", resume=old,
                progress=False)  # fmt: skip
    assert row["iteration"] == checkpoint.load(old)["iter"] + 1


def test_versions_travel_with_results(capsys):
    import json

    from hiercontrol.cli import main

    with pytest.raises(SystemExit):
        main(["--version"])
    text = capsys.readouterr().out
    assert "rsl-rl-lib 6." in text and "mujoco 4." in text and "commit " in text
    assert main(["reference", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["versions"]) >= {"mujoco", "pin", "example-robot-data", "rsl-rl-lib",
                                    "torch", "numpy", "commit"}  # fmt: skip
