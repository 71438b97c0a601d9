"""The batched math written once for numpy and torch (hiercontrol/xp.py): the same inputs as
numpy arrays and as float64 torch tensors give the same numbers, to the last bit or (exp,
matmul: other kernels) to 1e-14 (the Warp device path runs the torch side, training on the C
backend the numpy side)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
import torch

from hiercontrol.joint_laws import make_law
from hiercontrol.policies.observation import build_observation
from hiercontrol.references import TrotReference
from hiercontrol.robots import load_robot
from hiercontrol.robots.conventions import quat_to_matrix, quat_to_rpy
from hiercontrol.terrains.periodic import TerrainConfig, height_map, terrain_height, wrap_xy
from hiercontrol.training.rewards import RewardConfig, RewardInputs, compute_reward, soft_limits
from hiercontrol.types import Command, RobotState
from hiercontrol.xp import const

N = 7


@pytest.fixture(scope="module")
def robot():
    return load_robot("a1")


@pytest.fixture(scope="module")
def reference(robot):
    return TrotReference(robot)


def _t(a):
    return torch.as_tensor(a)


def _np(a):
    return a.numpy() if isinstance(a, torch.Tensor) else a


def _quats(rng, n=N):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _command(rng, n=N):
    v = np.stack([rng.uniform(0.0, 3.0, n), np.zeros(n)], axis=1)
    return Command(v_xy=v, yaw_rate=np.zeros(n), yaw=rng.uniform(-1, 1, n))


def test_const_keeps_numpy_and_moves_tables():
    table, like = np.arange(6.0), torch.zeros(2, dtype=torch.float32)
    assert const(table, np.zeros(2)) is table
    moved = const(table, like)
    assert moved.dtype == torch.float32 and torch.equal(moved, torch.arange(6.0))
    assert const(table, like) is moved  # cached
    ints = np.arange(3)
    assert const(ints, like).dtype == torch.int64  # index tables keep their kind


def test_quaternion_helpers(rng):
    q = _quats(rng)
    np.testing.assert_array_equal(quat_to_rpy(q), quat_to_rpy(_t(q)).numpy())
    np.testing.assert_allclose(quat_to_matrix(q), quat_to_matrix(_t(q)).numpy(), atol=1e-15)


def test_reference_query(reference, rng):
    cmd, t = _command(rng), rng.uniform(0, 20, N)
    a, b = reference.query(t, cmd), reference.query(_t(t), cmd)
    for f in ("q", "qd", "phase", "tau_ff", "stance"):
        np.testing.assert_array_equal(getattr(a, f), _np(getattr(b, f)), err_msg=f)
    # a new command re-uploads the cell rows: still the numpy answer
    cmd2 = _command(rng)
    np.testing.assert_array_equal(
        reference.query(t, cmd2).q, reference.query(_t(t), cmd2).q.numpy()
    )


@pytest.mark.parametrize("law_name", ["variable-impedance", "fixed-pd"])
def test_law_decode_affine_clamp(robot, reference, rng, law_name):
    law = make_law(law_name, robot.torque_limits)
    action = rng.uniform(-1.2, 1.2, (N, law.action_dim))
    ref = reference.query(rng.uniform(0, 5, N), _command(rng))
    ref_t = type(ref).trusted(**{f.name: _t(getattr(ref, f.name)) for f in fields(ref)})
    pa, pt = law.decode(action), law.decode(_t(action))
    for f in fields(pa):  # exp may differ by an ulp between numpy's and torch's kernels
        np.testing.assert_allclose(getattr(pa, f.name), getattr(pt, f.name).numpy(), rtol=1e-15)
    aa, at = law.affine(ref, pa), law.affine(ref_t, pt)
    for name in ("kp", "kd", "bias"):
        np.testing.assert_allclose(getattr(aa, name), getattr(at, name).numpy(), atol=1e-12)
    tau = rng.uniform(-80, 80, (N, 12))
    np.testing.assert_array_equal(law.clamp(tau), law.clamp(_t(tau)).numpy())


def test_observation(robot, reference, rng, random_state):
    cmd = _command(rng)
    ref = reference.query(rng.uniform(0, 5, N), cmd)
    state = random_state(rng, N)
    to_t = {f.name: _t(getattr(state, f.name)) for f in fields(state)}
    ref_t = type(ref).trusted(**{f.name: _t(getattr(ref, f.name)) for f in fields(ref)})
    cmd_t = Command.trusted(v_xy=_t(cmd.v_xy), yaw_rate=_t(cmd.yaw_rate), yaw=_t(cmd.yaw))
    gait = reference.gait
    a = build_observation(state, ref, cmd, *gait)
    b = build_observation(RobotState(**to_t), ref_t, cmd_t, *gait)
    np.testing.assert_array_equal(a, b.numpy())


def test_reward(robot, rng):
    s, j = 20, 12
    lo, hi, qd = soft_limits(robot.q_lower, robot.q_upper, robot.qd_limit)
    kw = dict(
        v_xy=rng.normal(size=(N, 2)), yaw_rate=rng.normal(size=N), roll=rng.normal(size=N),
        pitch=rng.normal(size=N), yaw=rng.uniform(-4, 4, N), height=rng.uniform(0, 0.4, N),
        cmd_v_xy=rng.normal(size=(N, 2)), cmd_yaw_rate=rng.normal(size=N),
        cmd_yaw=rng.uniform(-4, 4, N), h_ref=np.full(N, 0.3), q_ref=rng.normal(size=(N, j)),
        q=rng.normal(size=(N, j)), tau_sub=rng.normal(0, 20, (N, s, j)),
        q_sub=rng.normal(0, 2, (N, s, j)), qd_sub=rng.normal(0, 20, (N, s, j)),
        q_soft_lo=lo, q_soft_hi=hi, qd_soft=qd,
    )  # fmt: skip
    cfg = RewardConfig()
    a, parts_a = compute_reward(cfg, RewardInputs(**kw))
    b, parts_b = compute_reward(cfg, RewardInputs(**{k: _t(v) for k, v in kw.items()}))
    np.testing.assert_allclose(a, b.numpy(), rtol=1e-14, atol=1e-14)
    assert parts_a.keys() == parts_b.keys()
    for k in parts_a:
        np.testing.assert_allclose(parts_a[k], parts_b[k].numpy(), rtol=1e-14, atol=1e-14)


def test_terrain_lookup_and_wrap(rng):
    cfg = TerrainConfig()
    maps = np.stack(
        [height_map(k, 0.06, cfg, rng) for k in ("uneven", "stairs", "obstacles", "flat")]
    ).astype(np.float32)
    x, y = rng.uniform(-10, 30, 4), rng.uniform(-3, 3, 4)
    index = np.array([3, 0, 1, 2])
    a = terrain_height(maps, cfg, x, y, index=index)
    b = terrain_height(_t(maps), cfg, _t(x), _t(y), index=_t(index))
    np.testing.assert_array_equal(a, b.numpy())
    for u, v in zip(wrap_xy(x, y, cfg), wrap_xy(_t(x), _t(y), cfg), strict=True):
        np.testing.assert_array_equal(u, v.numpy())
