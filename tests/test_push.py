"""Pushes: Poisson times, the base's velocity changed within the ranges, nothing when off."""

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import HierEnv
from hiercontrol.training.push import PushConfig, push


def test_push_changes_only_the_base_velocity_within_range():
    cfg = PushConfig(interval_s=0.1, lin_vel=0.5, ang_vel=1.0)
    state = np.zeros((4000, 20))
    ids = push(cfg, state, qvel0=8, dt=0.02, rng=np.random.default_rng(0))
    assert abs(ids.size / 4000 - 0.2) < 0.03  # probability dt / interval_s
    hit = np.zeros(4000, bool)
    hit[ids] = True
    assert not state[~hit].any()
    assert np.abs(state[:, 8:10]).max() <= 0.5 and np.abs(state[ids, 8:10]).max() > 0.45
    assert not state[:, 10].any()  # vertical velocity untouched
    assert np.abs(state[:, 11:14]).max() <= 1.0 and np.abs(state[ids, 11:14]).max() > 0.9
    assert not state[:, :8].any() and not state[:, 14:].any()


def test_no_push_draws_nothing():
    rng = np.random.default_rng(1)
    before = rng.bit_generator.state
    state = np.ones((3, 20))
    assert push(PushConfig(), state, 8, 0.02, rng).size == 0
    assert rng.bit_generator.state == before and (state == 1).all()


def test_bad_push_config_names_the_field():
    with pytest.raises(ValidationError, match="interval_s"):
        EnvConfig(push={"interval_s": -1})
    with pytest.raises(ValidationError, match="lin_vel"):
        PushConfig(lin_vel=9)
    with pytest.raises(ValidationError, match="Warp has no push"):
        EnvConfig(backend="warp", push={"interval_s": 5})


def test_env_pushes_the_base_and_counts_it():
    def env(push_cfg):
        cfg = EnvConfig(num_envs=4, nthread=1, push=push_cfg, terrain={"kinds": ["flat"]})
        return HierEnv(cfg, seed=2)

    calm, pushed = env({}), env({"interval_s": 0.02, "lin_vel": 1.0, "ang_vel": 0.0})
    a = torch.zeros(4, calm.num_actions)
    oc, *_ = calm.step(a)
    op, *_ = pushed.step(a)
    assert pushed.pushes == 4  # every env, every step at interval = dt
    assert "Env/pushes" in pushed.drain_logs()[-1]
    # the base's horizontal velocity differs (the critic sees the truth: its first columns)
    dv = (op["critic"][:, :2] - oc["critic"][:, :2]).abs()
    assert (dv.max(dim=1).values > 0.05).all()
