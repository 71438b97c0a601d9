"""Observation noise: the actor's observation only, the fields named, the half-widths kept."""

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from hiercontrol.policies.observation import OBS_DIM, obs_slices
from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import HierEnv
from hiercontrol.training.obs_noise import ObservationNoise, ObservationNoiseConfig


def test_noise_lands_on_its_fields_within_the_half_width():
    cfg = ObservationNoiseConfig(base_lin_vel=0.1, joint_vel=1.5)
    noise = ObservationNoise(cfg).sample(np.random.default_rng(0), 2000)
    sl = obs_slices()
    assert noise.shape == (2000, OBS_DIM)
    for name, s in (("base_lin_vel", 0.1), ("qd_err", 1.5)):
        x = noise[:, sl[name]]
        assert np.abs(x).max() <= s and np.abs(x).max() > 0.95 * s
        assert abs(x.std() - s / np.sqrt(3)) < 0.05 * s  # uniform on [-s, s]
    untouched = np.ones(OBS_DIM, bool)
    untouched[sl["base_lin_vel"]] = untouched[sl["qd_err"]] = False
    assert not noise[:, untouched].any()


def test_zero_noise_draws_nothing():
    rng = np.random.default_rng(3)
    state = rng.bit_generator.state
    assert not ObservationNoiseConfig().enabled
    assert not ObservationNoise(ObservationNoiseConfig()).sample(rng, 5).any()
    assert rng.bit_generator.state == state


def test_bad_noise_names_the_field_and_range():
    with pytest.raises(ValidationError, match="base_lin_vel") as e:
        EnvConfig(obs_noise={"base_lin_vel": 3.0})
    assert "less than or equal to 1" in str(e.value)
    with pytest.raises(ValidationError, match="joint_acc"):
        ObservationNoiseConfig(joint_acc=1.0)


def _env(noise: dict) -> HierEnv:
    cfg = EnvConfig(num_envs=3, nthread=1, obs_noise=noise, terrain={"kinds": ["flat"]})
    return HierEnv(cfg, seed=4)


def test_the_actor_sees_noise_and_the_critic_the_truth():
    clean, noisy = _env({}), _env({"base_lin_vel": 0.2, "gravity": 0.05})
    a = torch.zeros(3, clean.num_actions)
    for _ in range(2):  # the same physics: noise draws come after every other draw of a step
        oc, *_ = clean.step(a)
        on, *_ = noisy.step(a)
    sl = obs_slices()
    assert torch.equal(oc["critic"], on["critic"])
    diff = (on["policy"] - oc["policy"]).numpy()
    assert np.abs(diff[:, sl["base_lin_vel"]]).max() > 0.01
    assert np.abs(diff[:, sl["base_lin_vel"]]).max() <= 0.2 + 1e-6
    assert np.abs(diff[:, sl["gravity"]]).max() <= 0.05 + 1e-6
    rest = np.ones(OBS_DIM, bool)
    rest[sl["base_lin_vel"]] = rest[sl["gravity"]] = False
    assert np.abs(diff[:, rest]).max() == 0.0
