"""Periodic heightfield terrains: geometry per kind, periodicity, MuJoCo agreement."""

import mujoco
import numpy as np
import pytest
from pydantic import ValidationError

from hiercontrol.terrains.periodic import (
    KINDS,
    TerrainConfig,
    add_terrain,
    height_map,
    obstacle_starts,
    terrain_height,
    wrap_xy,
    write_terrain,
)

CFG = TerrainConfig()
H = 0.06
RES = CFG.resolution
NL, NW = round(CFG.length / RES), round(CFG.width / RES)
MX, MY = round(CFG.margin / RES), round((CFG.margin_y + CFG.width / 2) / RES)


def col(x: float) -> int:
    return MX + round(x / RES)


def row(y: float) -> int:
    return MY + round(y / RES)


def bare_model(cfg: TerrainConfig = CFG) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1])
    add_terrain(spec, cfg)
    return spec.compile()


def ray_heights(model: mujoco.MjModel, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    gid = np.zeros(1, np.int32)
    out = []
    for a, b in zip(x, y, strict=True):
        dist = mujoco.mj_ray(
            model, data, np.array([a, b, 5.0]), np.array([0, 0, -1.0]), None, 1, -1, gid
        )
        assert gid[0] == model.geom("terrain").id
        out.append(5.0 - dist)
    return np.array(out)


def test_grid_layout():
    assert (CFG.nrow, CFG.ncol) == (151, 501)
    assert (CFG.x0, CFG.y0) == (-1.0, -1.5)
    for kind in KINDS:
        assert height_map(kind, H, CFG, np.random.default_rng(0)).shape == (151, 501)
    model = bare_model()
    hid = model.hfield("terrain").id
    assert (model.hfield_nrow[hid], model.hfield_ncol[hid]) == (151, 501)
    np.testing.assert_allclose(model.hfield_size[hid], [5.0, 1.5, CFG.max_elevation, 0.1])
    np.testing.assert_allclose(model.geom("terrain").pos, [4.0, 0, 0])


def test_flat_is_zero_and_zero_height_is_flat(rng):
    assert not height_map("flat", H, CFG).any()
    for kind in KINDS:
        assert not height_map(kind, 0.0, CFG, rng).any()


@pytest.mark.parametrize("kind", KINDS)
def test_periodic_and_spawn_flat(kind, rng):
    m = height_map(kind, H, CFG, rng)
    np.testing.assert_array_equal(m[:, : CFG.ncol - NL], m[:, NL:])  # x and x + length
    np.testing.assert_array_equal(m[: CFG.nrow - NW], m[NW:])  # y and y + width
    for x0 in (0.0, CFG.length):
        spawn = slice(col(x0 - CFG.start_flat / 2), col(x0 + CFG.start_flat / 2) + 1)
        assert not m[:, spawn].any()
    assert m.min() >= 0


def test_stairs_rise_per_run(rng):
    m = height_map("stairs", H, CFG, rng)
    assert CFG.steps == 12
    assert abs(m.max() - CFG.steps * H) < 1e-9
    assert (m == m[0]).all()  # constant in y
    prof = m[0, col(0) : col(CFG.length) + 1]
    np.testing.assert_array_equal(prof, prof[::-1])  # up then down: a pyramid
    half = prof[: NL // 2 + 1]
    levels, counts = np.unique(np.round(half / H, 9), return_counts=True)
    np.testing.assert_array_equal(levels, np.arange(CFG.steps + 1))
    assert np.all(np.diff(half) >= 0) and np.allclose(np.diff(half)[np.diff(half) > 0], H)
    treads = counts[1:-1] * RES  # first: spawn landing, last: the top
    assert np.all(np.abs(treads - CFG.stair_run) <= RES + 1e-9)


def test_stairs_step_count_is_configurable(rng):
    m = height_map("stairs", H, TerrainConfig(stair_steps=1), rng)
    assert abs(m.max() - H) < 1e-9


def test_lateral_stairs_alternate_sides(rng):
    m = height_map("lateral_stairs", H, CFG, rng)
    assert abs(m.max() - H) < 1e-9
    assert set(np.unique(m)) == {0.0, H}
    for band in range(round(CFG.length / CFG.lateral_stair_length)):
        x = (band + 0.5) * CFG.lateral_stair_length
        diff = m[row(0.5), col(x)] - m[row(-0.5), col(x)]
        assert diff == pytest.approx(H if band % 2 == 0 else -H, abs=1e-12)
    # the split lines are at y = 0 and y = +-width/2 (periodic in y)
    c = col(1.5)
    assert m[row(-0.98), c] == m[row(-0.98 + CFG.width), c] == H  # band 1: y < 0 high
    assert m[row(0.02), c] == m[row(-1.02), c] == 0


def test_uneven_bounded_spread_and_bilinear():
    m = height_map("uneven", H, CFG, np.random.default_rng(1))
    assert m.max() <= H and m.max() > 0.5 * H and m.min() >= 0
    body = m[:, col(0.5) : col(7.5)]
    assert body.std() > 0.15 * H
    # samples between two 4 cm nodes are their mean (bilinear, no cliffs)
    even_r = np.arange(row(-1.0), row(1.0), 2)
    c_mid = MX + np.arange(27, round(7.5 / RES), 2)  # x = 0.54, 0.58, ...: between nodes
    np.testing.assert_allclose(
        m[np.ix_(even_r, c_mid)],
        0.5 * (m[np.ix_(even_r, c_mid - 1)] + m[np.ix_(even_r, c_mid + 1)]),
        atol=1e-12,
    )
    # the same across rows, the y seam (y = 0 and y = -0.04 around y = -0.02) included
    odd_r = MY + np.arange(-CFG.width / 2 / RES + 1, CFG.width / 2 / RES, 2).astype(int)
    c_node = MX + np.arange(26, round(7.5 / RES), 2)
    np.testing.assert_allclose(
        m[np.ix_(odd_r, c_node)],
        0.5 * (m[np.ix_(odd_r - 1, c_node)] + m[np.ix_(odd_r + 1, c_node)]),
        atol=1e-12,
    )
    assert np.abs(np.diff(body, axis=1)).max() <= H  # steps span at least one cell


def test_obstacles_width_and_gaps(rng):
    m = height_map("obstacles", H, CFG, rng)
    assert abs(m.max() - H) < 1e-9 and set(np.unique(m)) == {0.0, H}
    assert (m == m[0]).all()
    on = m[0, col(0) : col(CFG.length)] > 0
    edges = np.flatnonzero(np.diff(on.astype(int)))
    rises, falls = edges[::2] + 1, edges[1::2] + 1
    assert on[0] == 0 and len(rises) == len(falls) >= 3
    widths = (falls - rises) * RES
    assert np.all(np.abs(widths - CFG.obstacle_width) <= RES + 1e-9)
    gaps = (rises[1:] - falls[:-1]) * RES
    lo, hi = CFG.obstacle_spacing
    assert np.all((gaps >= lo - RES - 1e-9) & (gaps <= hi + RES + 1e-9))
    closing = (rises[0] + NL - falls[-1]) * RES  # the gap around the spawn
    assert closing >= max(lo, CFG.start_flat) - RES
    starts = obstacle_starts(CFG, np.random.default_rng(3))
    assert starts[0] > CFG.start_flat / 2 and starts[-1] + CFG.obstacle_width < CFG.length


def test_same_seed_same_map():
    for kind in ("uneven", "obstacles"):
        a = height_map(kind, H, CFG, np.random.default_rng(7))
        b = height_map(kind, H, CFG, np.random.default_rng(7))
        c = height_map(kind, H, CFG, np.random.default_rng(8))
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, c)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"resolution": -0.02}, "resolution"),
        ({"length": 8.01}, "length"),
        ({"margin": -1.0}, "margin"),
        ({"obstacle_spacing": (1.6, 0.8)}, "obstacle_spacing"),
        ({"lateral_stair_length": 3.0}, "lateral_stair_length"),
        ({"uneven_sampling": 0.03}, "uneven_sampling"),
        ({"stair_steps": 40}, "stair_steps"),
        ({"kinds": ("stairs", "hills")}, "kinds"),
        ({"bogus": 1}, "bogus"),
    ],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ValidationError, match=field):
        TerrainConfig(**kwargs)


def test_unknown_kind_and_bad_height(rng):
    with pytest.raises(
        ValueError, match="allowed: flat, stairs, lateral_stairs, uneven, obstacles"
    ):
        height_map("hills", H, CFG, rng)
    with pytest.raises(ValueError, match="h must be"):
        height_map("stairs", -0.01, CFG, rng)
    with pytest.raises(ValueError, match="rng"):
        height_map("uneven", H, CFG)
    with pytest.raises(ValueError, match="max_elevation"):
        height_map("stairs", 0.2, CFG)  # 12 steps of 20 cm: 2.4 m


def test_wrap_xy_keeps_the_terrain(rng):
    x, y = np.array([-0.1, 8.1, 3.0, 16.5]), np.array([1.1, -1.1, 0.0, -0.2])
    xw, yw, shift = wrap_xy(x, y, CFG)
    np.testing.assert_allclose(xw, [7.9, 0.1, 3.0, 0.5])
    np.testing.assert_allclose(yw, [-0.9, 0.9, 0.0, -0.2])
    np.testing.assert_allclose(shift, np.stack([xw - x, yw - y], axis=1))
    m = height_map("uneven", H, CFG, rng)
    np.testing.assert_allclose(terrain_height(m, CFG, x, y), terrain_height(m, CFG, xw, yw))


def test_terrain_height_batched_maps(rng):
    maps = np.stack([height_map("uneven", H, CFG, rng) for _ in range(3)])
    x, y = rng.uniform(0, 8, 3), rng.uniform(-1, 1, 3)
    one = [terrain_height(maps[k], CFG, x[k : k + 1], y[k : k + 1])[0] for k in range(3)]
    np.testing.assert_allclose(terrain_height(maps, CFG, x, y), one)
    with pytest.raises(ValueError, match="maps need as many points"):
        terrain_height(maps, CFG, x[:2], y[:2])
    ids = np.array([2, 0])  # point k reads map ids[k]
    np.testing.assert_allclose(
        terrain_height(maps, CFG, x[:2], y[:2], index=ids),
        [
            terrain_height(maps[2], CFG, x[:1], y[:1])[0],
            terrain_height(maps[0], CFG, x[1:2], y[1:2])[0],
        ],
    )
    with pytest.raises(ValueError, match="index"):
        terrain_height(maps[0], CFG, x, y, index=ids)


@pytest.mark.parametrize("kind", ["uneven", "stairs", "lateral_stairs", "obstacles"])
def test_mujoco_surface_matches_terrain_height(kind, rng):
    model = bare_model()
    sizes = (model.hfield_data.shape, model.hfield_size.shape)
    m = height_map(kind, H, CFG, rng)
    write_terrain(model, m)
    assert (model.hfield_data.shape, model.hfield_size.shape) == sizes
    assert model.hfield_size[0, 2] == pytest.approx(CFG.max_elevation)  # never shrunk
    x = rng.uniform(-CFG.margin, CFG.length + CFG.margin, 150)
    y = rng.uniform(CFG.y0, -CFG.y0, 150)
    np.testing.assert_allclose(ray_heights(model, x, y), terrain_height(m, CFG, x, y), atol=1e-5)


def test_write_terrain_checks():
    model = bare_model()
    write_terrain(model, height_map("flat", H, CFG))
    assert model.hfield_size[0, 2] == pytest.approx(CFG.max_elevation)
    assert not model.hfield_data.any()
    with pytest.raises(ValueError, match="shape"):
        write_terrain(model, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="max_elevation"):
        write_terrain(model, np.full((CFG.nrow, CFG.ncol), CFG.max_elevation + 0.5))
    with pytest.raises(ValueError, match="max_height"):
        write_terrain(model, np.full((CFG.nrow, CFG.ncol), 0.2), max_height=0.1)


def test_a_flat_map_then_mj_setconst_does_not_shrink_later_terrain(rng):
    """Regression: randomisation calls mj_setConst, which recomputes the hfield's bounding box
    from the current elevation; a flat map must not leave a 1 mm box behind."""
    model = bare_model()
    write_terrain(model, height_map("flat", 0.0, CFG))
    mujoco.mj_setConst(model, mujoco.MjData(model))
    m = height_map("obstacles", 0.06, CFG, rng)
    write_terrain(model, m)
    x = rng.uniform(0, CFG.length, 100)
    y = rng.uniform(-0.5, 0.5, 100)
    np.testing.assert_allclose(ray_heights(model, x, y), terrain_height(m, CFG, x, y), atol=1e-5)


def test_floor_moves_below_the_terrain(a1):
    spec = a1.mj_spec()
    add_terrain(spec, CFG)
    model = spec.compile()
    assert model.geom("floor").pos[2] == pytest.approx(CFG.floor_z)
    np.testing.assert_allclose(
        model.geom_friction[model.geom("terrain").id], model.geom_friction[model.geom("floor").id]
    )


@pytest.mark.parametrize("kind, x", [("stairs", CFG.length / 2), ("uneven", 2.0)])
def test_robot_stands_on_terrain(a1, kind, x):
    from hiercontrol.references import StandReference

    spec = a1.mj_spec()
    add_terrain(spec, CFG)
    model = spec.compile()
    m = height_map(kind, H, CFG, np.random.default_rng(0))
    write_terrain(model, m)
    ground = float(terrain_height(m, CFG, np.array([x]), np.zeros(1))[0])
    if kind == "stairs":
        assert ground == pytest.approx(CFG.steps * H)
    data = mujoco.MjData(model)
    q = StandReference(a1).q[0]
    data.qpos[:3] = [x, 0.0, ground + 0.32]
    data.qpos[7:19] = q
    kp, kd = 60.0, 2.0
    data.ctrl[:12] = kp * q  # tau = kp (q_ref - q) - kd qd through the three actuators
    data.ctrl[12:24], data.ctrl[24:36] = kp, kd
    terrain_id = model.geom("terrain").id
    touched = set()
    for _ in range(100):
        mujoco.mj_step(model, data)
        touched |= {int(c.geom[0]) for c in data.contact[: data.ncon]} | {
            int(c.geom[1]) for c in data.contact[: data.ncon]
        }
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert data.qpos[2] > ground + 0.15
    assert terrain_id in touched and model.geom("floor").id not in touched


def test_fitted_elevation_keeps_the_surface_and_matches_mj_setconst(rng):
    """``fit`` shrinks the heightfield's box to the map (fewer narrowphase calls); the surface
    is MuJoCo's same, and the box and sphere are what mj_setConst derives."""
    model = bare_model()
    m = height_map("uneven", 0.05, CFG, rng)
    write_terrain(model, m, fit=True)
    gid, hid = model.geom("terrain").id, model.hfield("terrain").id
    assert model.hfield_size[hid, 2] == pytest.approx(m.max())
    box, sphere = model.geom_aabb[gid].copy(), float(model.geom_rbound[gid])
    mujoco.mj_setConst(model, mujoco.MjData(model))
    np.testing.assert_allclose(model.geom_aabb[gid], box, atol=1e-12)
    assert model.geom_rbound[gid] == pytest.approx(sphere)
    x = rng.uniform(0, CFG.length, 100)
    y = rng.uniform(-0.5, 0.5, 100)
    np.testing.assert_allclose(ray_heights(model, x, y), terrain_height(m, CFG, x, y), atol=1e-5)
    higher = height_map("obstacles", 0.08, CFG, rng)  # a later, higher map is not cut off
    write_terrain(model, higher, fit=True)
    np.testing.assert_allclose(
        ray_heights(model, x, y), terrain_height(higher, CFG, x, y), atol=1e-5
    )
