"""Box terrain: the same surface as the heightfield at every grid sample, in the batched env."""

import mujoco
import numpy as np
import pytest

from hiercontrol.robots import load_robot
from hiercontrol.terrains.boxes import (
    PARK_Z,
    BoxPool,
    add_box_pool,
    box_surface,
    boxes_from_map,
    pool_ids,
)
from hiercontrol.terrains.periodic import BOX_KINDS, TerrainConfig, add_terrain, height_map

CFG = TerrainConfig(collision="boxes")


def _grid(cfg):
    xs = cfg.x0 + cfg.resolution * np.arange(cfg.ncol)
    ys = cfg.y0 + cfg.resolution * np.arange(cfg.nrow)
    return np.meshgrid(xs, ys)


@pytest.mark.parametrize("kind", BOX_KINDS)
def test_boxes_reproduce_the_map_at_every_sample(kind):
    hm = height_map(kind, 0.07, CFG, np.random.default_rng(3))
    boxes = boxes_from_map(hm, CFG.x0, CFG.y0, CFG.resolution, CFG.box_pool)
    assert boxes is not None and 0 < len(boxes) <= CFG.box_pool
    x, y = _grid(CFG)
    # sample points sit half a cell inside a box's edges: no ambiguity at the faces
    np.testing.assert_allclose(box_surface(boxes, x.ravel(), y.ravel()), hm.ravel(), atol=1e-12)


def test_uneven_ground_is_not_boxes_and_the_pool_bound_holds():
    hm = height_map("uneven", 0.05, CFG, np.random.default_rng(0))
    assert boxes_from_map(hm, CFG.x0, CFG.y0, CFG.resolution, CFG.box_pool) is None
    hm = height_map("stairs", 0.05, CFG)
    assert boxes_from_map(hm, CFG.x0, CFG.y0, CFG.resolution, 3) is None
    assert len(boxes_from_map(hm, CFG.x0, CFG.y0, CFG.resolution)) > 3


def test_box_edges_are_halfway_between_samples():
    hm = np.zeros((3, 6))
    hm[:, 2:4] = 0.1
    (b,) = boxes_from_map(hm, 0.0, 0.0, 0.02)
    np.testing.assert_allclose(b, [0.03, 0.07, 0.0, 0.04, 0.1, 0.0])


def _ball_over_pool() -> mujoco.MjModel:
    """A floor, a pool of 4 parked boxes and a 5 cm ball 0.5 m above x = 0.5."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1])
    add_box_pool(spec, 4, [1.0, 0.005, 0.0001], [1, 1, 1, 1])
    ball = spec.worldbody.add_body(name="ball", pos=[0.5, 0.0, 0.5])
    ball.add_freejoint()
    ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05], mass=1.0)
    return spec.compile()


def test_written_pool_collides_where_the_map_is_high():
    """A sphere dropped on a placed box rests at its top (the midphase tree is refitted: with the
    compiled one it falls through); once parked, the box holds nothing up."""
    m = _ball_over_pool()
    pool = BoxPool(m)
    ids = pool.ids
    assert len(ids) == 4
    pool.write(m, np.array([[0.3, 0.7, -0.2, 0.2, 0.12, 0.0]]))
    d = mujoco.MjData(m)
    for _ in range(1500):
        mujoco.mj_step(m, d)
    assert abs(d.qpos[2] - (0.12 + 0.05)) < 2e-3
    np.testing.assert_allclose(m.geom_pos[ids[1:], 2], PARK_Z)
    pool.write(m, np.zeros((0, 6)))  # all parked: the ball drops to the floor
    for _ in range(1500):
        mujoco.mj_step(m, d)
    assert abs(d.qpos[2] - 0.05) < 2e-3


def test_without_the_tree_refit_the_ball_falls_through():
    """Why :class:`BoxPool` refits the world body's tree: moving the geoms alone is not enough."""
    from hiercontrol.terrains.boxes import write_boxes

    m = _ball_over_pool()
    write_boxes(m, pool_ids(m), np.array([[0.3, 0.7, -0.2, 0.2, 0.12, 0.0]]))
    d = mujoco.MjData(m)
    for _ in range(1500):
        mujoco.mj_step(m, d)
    assert d.qpos[2] < 0.1  # not on the box's top at 0.17


def test_heightfield_mode_compiles_no_pool():
    spec = load_robot("a1").mj_spec()
    add_terrain(spec, TerrainConfig())
    assert len(pool_ids(spec.compile())) == 0
    spec = load_robot("a1").mj_spec()
    add_terrain(spec, CFG)
    assert len(pool_ids(spec.compile())) == CFG.box_pool


def test_env_on_boxes_stands_on_the_map():
    """Envs on box maps: hfield off, boxes placed, the robot's feet end at the map's height."""
    from hiercontrol.training.config import EnvConfig
    from hiercontrol.training.env import HierEnv

    env = HierEnv(EnvConfig(num_envs=4, terrain={"collision": "boxes"}), seed=0)
    env.curriculum.h[:] = 0.05
    env.reset_all()
    bank = env.terrain
    assert bank.box_fallbacks == 0
    for i, kind in enumerate(bank.kind):
        m = env.sim.models[i]
        on_boxes = (m.geom_pos[bank.pool.ids, 2] > PARK_Z).sum()
        assert bool(m.geom_contype[bank._terrain]) == (kind == "uneven")
        assert (on_boxes > 0) == (kind in BOX_KINDS)
    import torch

    for _ in range(5):
        env.step(torch.zeros(4, env.num_actions))
    assert env.diverged_total == 0
