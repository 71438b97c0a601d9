"""Estimator error replay: recorded traces played onto the actor's observation, in order."""

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from hiercontrol.policies.observation import OBS_DIM, obs_slices
from hiercontrol.training.config import EnvConfig
from hiercontrol.training.env import HierEnv
from hiercontrol.training.error_replay import (
    FIELDS,
    MIN_LENGTH,
    ErrorReplay,
    ErrorReplayConfig,
    load_traces,
)


def _file(tmp_path, *lengths, offset=0.0):
    traces = {}
    for k, n in enumerate(lengths):  # row t of trace k holds 1000 k + t in every column
        traces[f"trace_{k}"] = np.repeat((1000.0 * k + np.arange(n))[:, None], 9, 1) + offset
    path = tmp_path / "errors.npz"
    np.savez(path, **traces)
    return str(path)


def test_each_env_plays_its_trace_in_order_and_wraps(tmp_path):
    replay = ErrorReplay(ErrorReplayConfig(path=_file(tmp_path, 30, 40), scale=0.5), 64)
    replay.reset(np.arange(64), np.random.default_rng(0))
    k, t0 = replay.trace.copy(), replay.tick.copy()
    assert set(k) == {0, 1} and (t0 < np.where(k == 0, 30, 40)).all()
    cols = replay.columns
    sl = obs_slices()
    want = np.concatenate([np.arange(OBS_DIM)[sl[name]] for name in FIELDS])
    np.testing.assert_array_equal(cols, want)
    for step in range(45):  # past the end of both: wraps to the trace's first row
        out = replay.sample()
        t = (t0 + step) % np.where(k == 0, 30, 40)
        np.testing.assert_allclose(out[:, cols], 0.5 * (1000.0 * k + t)[:, None] * np.ones(9))
        rest = np.ones(OBS_DIM, bool)
        rest[cols] = False
        assert not out[:, rest].any()


def test_reset_moves_only_the_envs_named(tmp_path):
    replay = ErrorReplay(ErrorReplayConfig(path=_file(tmp_path, 50, 50, 50)), 8)
    rng = np.random.default_rng(1)
    replay.reset(np.arange(8), rng)
    before = replay.trace.copy(), replay.tick.copy()
    replay.reset(np.array([2, 5]), rng)
    keep = np.setdiff1d(np.arange(8), [2, 5])
    np.testing.assert_array_equal(replay.trace[keep], before[0][keep])
    np.testing.assert_array_equal(replay.tick[keep], before[1][keep])


def test_off_draws_nothing_and_adds_nothing():
    replay, rng = ErrorReplay(ErrorReplayConfig(), 4), np.random.default_rng(3)
    state = rng.bit_generator.state
    replay.reset(np.arange(4), rng)
    assert rng.bit_generator.state == state and not replay.sample().any()
    assert not ErrorReplayConfig(path="x.npz", scale=0.0).enabled


def test_bad_files_and_values_say_what_is_wrong(tmp_path):
    np.savez(tmp_path / "bad.npz", trace_0=np.zeros((40, 6)))
    with pytest.raises(ValueError, match=r"bad.npz: trace_0 must have shape \(T, 9\)"):
        load_traces(tmp_path / "bad.npz")
    short = _file(tmp_path, MIN_LENGTH - 1)
    with pytest.raises(ValueError, match="no finite trace of at least"):
        load_traces(short)
    # a short trace among long ones is left out, not replayed
    assert [len(t) for t in load_traces(_file(tmp_path, 5, 30))] == [30]
    with pytest.raises(ValidationError, match="scale"):
        EnvConfig(error_replay={"path": "x.npz", "scale": 5.0})


def _env(replay: dict) -> HierEnv:
    cfg = EnvConfig(num_envs=3, nthread=1, error_replay=replay, terrain={"kinds": ["flat"]})
    return HierEnv(cfg, seed=4)


def test_the_actor_sees_the_recorded_error_and_the_critic_the_truth(tmp_path):
    path = _file(tmp_path, 30, offset=10.0)
    traces = np.load(path)["trace_0"] / 1000.0  # errors of 1-4 cm/s: a physical size
    np.savez(path, trace_0=traces)
    clean, replayed = _env({}), _env({"path": path})
    t = replayed.error_replay.tick.copy()  # the first observation (at reset) took a row
    a = torch.zeros(3, clean.num_actions)
    for step in range(1, 3):
        oc, *_ = clean.step(a)
        on, *_ = replayed.step(a)
        assert torch.equal(oc["critic"], on["critic"])
        diff = (on["policy"] - oc["policy"]).double().numpy()
        cols = replayed.error_replay.columns
        np.testing.assert_allclose(diff[:, cols], traces[(t + step - 1) % 30], atol=1e-6)
        rest = np.ones(OBS_DIM, bool)
        rest[cols] = False
        assert np.abs(diff[:, rest]).max() == 0.0
