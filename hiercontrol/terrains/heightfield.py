"""Heightfield plumbing shared by the training maps and the course: the ground's friction, the
elevation-scaled height write and MuJoCo's surface at (x, y).

MuJoCo stores heightfield data in [0, 1] times the elevation ``hfield_size[2]`` and draws each grid
cell as two triangles split along the diagonal from (row, col) to (row + 1, col + 1).
"""

from __future__ import annotations

import mujoco
import numpy as np

from hiercontrol.xp import Array, is_torch_array, namespace

EPS = 1e-9  # keeps samples that fall exactly on a step edge on a fixed side
DEFAULT_FRICTION = (0.6, 0.005, 0.0001)


def floor_geom(spec: mujoco.MjSpec):
    """The robot spec's "floor" plane, or None."""
    return next((g for g in spec.geoms if g.name == "floor"), None)


def ground_friction(spec: mujoco.MjSpec) -> list[float]:
    """The floor's friction (sliding, torsional, rolling): what terrain added to ``spec`` takes."""
    floor = floor_geom(spec)
    return list(floor.friction) if floor is not None else list(DEFAULT_FRICTION)


def write_heights(model: mujoco.MjModel, name: str, heights: np.ndarray, offset: float = 0.0):
    """Write ``heights + offset`` (nrow, ncol), m, into hfield ``name`` at its current elevation."""
    hid = model.hfield(name).id
    nrow, ncol = int(model.hfield_nrow[hid]), int(model.hfield_ncol[hid])
    if heights.shape != (nrow, ncol):
        raise ValueError(f"hfield {name!r} is {(nrow, ncol)}, heights {heights.shape}")
    adr, elev = int(model.hfield_adr[hid]), float(model.hfield_size[hid, 2])
    model.hfield_data[adr : adr + nrow * ncol] = ((heights + offset) / elev).ravel()


def surface_height(
    heights: Array,
    x0: float,
    y0: float,
    resolution: float,
    x: Array,
    y: Array,
    k: tuple = (),
) -> Array:
    """MuJoCo's surface of grid ``heights`` (..., nrow, ncol) at (x, y), clamped to the grid.

    Column 0 is at world x ``x0``, row 0 at ``y0``. ``k``: leading indices into a stack of maps,
    one per point (e.g. ``(index,)``). numpy, or torch tensors on one device (then ``heights``
    and ``k`` are tensors too).
    """
    nrow, ncol = heights.shape[-2:]
    u: Array
    v: Array
    if is_torch_array(x):
        u, v = (x - x0) / resolution, (y - y0) / resolution
        c0 = u.floor().long().clamp(0, ncol - 2)
        r0 = v.floor().long().clamp(0, nrow - 2)
        fu, fv = (u - c0).clamp(0.0, 1.0), (v - r0).clamp(0.0, 1.0)
        where = namespace(x).where
    else:
        u = (np.asarray(x, dtype=float) - x0) / resolution
        v = (np.asarray(y, dtype=float) - y0) / resolution
        c0 = np.clip(np.floor(u).astype(int), 0, ncol - 2)
        r0 = np.clip(np.floor(v).astype(int), 0, nrow - 2)
        fu, fv = np.clip(u - c0, 0.0, 1.0), np.clip(v - r0, 0.0, 1.0)
        where = np.where
    z00, z10 = heights[(*k, r0, c0)], heights[(*k, r0, c0 + 1)]
    z01, z11 = heights[(*k, r0 + 1, c0)], heights[(*k, r0 + 1, c0 + 1)]
    lower = fu >= fv  # the triangle (r, c), (r, c + 1), (r + 1, c + 1)
    return where(
        lower,
        z00 + fu * (z10 - z00) + fv * (z11 - z10),
        z00 + fv * (z01 - z00) + fu * (z11 - z01),
    )
