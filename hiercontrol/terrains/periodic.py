"""Periodic training terrains (Fig. 4 of the paper) as one MuJoCo heightfield per env.

Every kind is a height function of (x mod length, y mod width), sampled on a grid that covers
``x in [-margin, length + margin]`` and ``y in [-width/2 - margin_y, width/2 + margin_y]``,
both edges included: ``ncol = (length + 2 margin) / resolution + 1`` columns (x) and
``nrow = (width + 2 margin_y) / resolution + 1`` rows (y); with the defaults 501 x 151, row 0
at y = -1.5, column 0 at x = -1. Column ``c`` and ``c + length/resolution`` hold the same
heights (and likewise rows one width apart), so an env can wrap the robot's base by one period
and the feet, up to a margin away from the base, stay on identical terrain.

Heights are >= 0 m and zero on the spawn strip ``|x mod length| <= start_flat/2`` (all y).
The model is compiled once (:func:`add_terrain`); :func:`write_terrain` rewrites the heights
of one MjModel in place, so all envs keep the same sizes and ``mujoco.rollout`` takes them.
With ``collision="boxes"`` the model also holds a pool of boxes (:mod:`hiercontrol.terrains.boxes`)
and piecewise-flat maps (stairs, lateral stairs, bars) collide as boxes instead of the
heightfield; uneven ground always uses the heightfield. One file: the config, the five height
functions and the model writes are one concept (the periodic training map).
"""

from __future__ import annotations

from typing import Literal, get_args

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hiercontrol.terrains.boxes import add_box_pool
from hiercontrol.terrains.heightfield import EPS as _EPS
from hiercontrol.terrains.heightfield import floor_geom, ground_friction, surface_height
from hiercontrol.xp import Array, is_torch_array, namespace

TerrainKind = Literal["flat", "stairs", "lateral_stairs", "uneven", "obstacles"]
KINDS: tuple[str, ...] = get_args(TerrainKind)
BOX_KINDS = ("stairs", "lateral_stairs", "obstacles")  # piecewise flat on rectangles


def _whole(value: float, step: float) -> int | None:
    """``value / step`` when it is a whole number (to 1e-6), else None."""
    n = value / step
    return int(round(n)) if abs(n - round(n)) < 1e-6 else None


def _cells(value: float, step: float) -> int:
    """``value / step``, a whole number in a validated config."""
    n = _whole(value, step)
    if n is None:
        raise ValueError(f"{value} is not a whole number of {step}")
    return n


class TerrainConfig(BaseModel):
    """Terrain geometry, SI units. Difficulty ``h`` (m) is passed to :func:`height_map`.

    ``kinds`` are the kinds a training bank cycles through (env j: ``kinds[j % len(kinds)]``).
    ``stair_steps`` steps go up from the spawn strip and back down (None: as many as fit in
    half a period, 12 with the defaults, so the top is ``12 h`` high). ``uneven`` heights are
    drawn on the ``uneven_sampling`` grid and bilinearly interpolated onto the fine grid
    (choice: the surface a 4 cm heightfield would have, no vertical cliffs).
    ``max_elevation`` is the largest height any map may have: the contact bounding box is
    compiled for it. ``floor_z`` moves the robot spec's "floor" plane below the heightfield, so
    feet on flat terrain touch one surface, not two coincident ones (None: leave it).
    ``collision`` "boxes" lets stairs, lateral stairs and bars collide as boxes from a pool of
    ``box_pool`` (a map needing more falls back to the heightfield); "heightfield" keeps every
    map on the heightfield (the surface the course is built from).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    kinds: tuple[TerrainKind, ...] = Field(
        ("stairs", "lateral_stairs", "uneven", "obstacles"), min_length=1
    )
    length: float = Field(8.0, gt=0, description="x period, m")
    width: float = Field(2.0, gt=0, description="y period, m")
    margin: float = Field(1.0, ge=0, description="periodic extension beyond [0, length] in x, m")
    margin_y: float = Field(0.5, ge=0, description="periodic extension beyond +-width/2, m")
    resolution: float = Field(0.02, gt=0, le=0.1, description="grid spacing, m")
    start_flat: float = Field(0.5, ge=0, description="flat spawn strip around x = 0, m")
    stair_run: float = Field(0.30, gt=0, description="tread depth, m")
    stair_steps: int | None = Field(None, ge=1, description="steps per flight (None: fill)")
    uneven_sampling: float = Field(0.04, gt=0, description="grid of the random heights, m")
    obstacle_width: float = Field(0.10, gt=0, description="bar depth along x, m")
    obstacle_spacing: tuple[float, float] = Field((0.8, 1.6), description="clear gap range, m")
    lateral_stair_length: float = Field(1.0, gt=0, description="band length along x, m")
    max_elevation: float = Field(2.0, gt=0, description="largest terrain height, m")
    base_thickness: float = Field(0.1, gt=0, description="heightfield slab below z = 0, m")
    floor_z: float | None = Field(-0.01, le=0, description="floor plane height, m")
    rgba: tuple[float, float, float, float] = (0.55, 0.55, 0.6, 1.0)
    collision: Literal["heightfield", "boxes"] = "heightfield"
    box_pool: int = Field(32, ge=1, le=512, description="boxes compiled per model")

    @model_validator(mode="after")
    def _consistent(self) -> TerrainConfig:
        res = self.resolution
        for name in ("length", "margin", "margin_y"):
            if _whole(getattr(self, name), res) is None:
                raise ValueError(f"{name}={getattr(self, name)} must be a multiple of resolution")
        if _whole(self.width / 2, res) is None:
            raise ValueError(f"width/2={self.width / 2} must be a multiple of resolution")
        for name in ("length", "width"):
            if _whole(getattr(self, name), self.uneven_sampling) is None:
                raise ValueError(f"{name} must be a multiple of uneven_sampling")
        if self.uneven_sampling < res:
            raise ValueError("uneven_sampling must be >= resolution")
        bands = _whole(self.length, self.lateral_stair_length)
        if bands is None or bands % 2:
            raise ValueError("length must be an even multiple of lateral_stair_length")
        lo, hi = self.obstacle_spacing
        if not 0 < lo <= hi:
            raise ValueError(f"obstacle_spacing must satisfy 0 < lo <= hi, got {(lo, hi)}")
        if self.obstacle_width + max(lo, self.start_flat) > self.length:
            raise ValueError("length leaves no room for one obstacle and its gap")
        if self.start_flat >= self.length:
            raise ValueError("start_flat must be shorter than length")
        if self.stair_steps is not None and self.stair_steps > self.max_stair_steps:
            raise ValueError(f"stair_steps > {self.max_stair_steps}, the steps in half a period")
        if self.max_stair_steps < 1:
            raise ValueError("stair_run is longer than half a period minus start_flat/2")
        return self

    @property
    def max_stair_steps(self) -> int:
        return int(np.floor((self.length - self.start_flat) / 2 / self.stair_run + _EPS))

    @property
    def steps(self) -> int:
        """Steps per stairs flight (``stair_steps`` or as many as fit)."""
        return self.stair_steps or self.max_stair_steps

    @property
    def ncol(self) -> int:
        """Grid columns (x), both ends included."""
        return _cells(self.length + 2 * self.margin, self.resolution) + 1

    @property
    def nrow(self) -> int:
        """Grid rows (y), both edges included."""
        return _cells(self.width + 2 * self.margin_y, self.resolution) + 1

    @property
    def x0(self) -> float:
        """World x of column 0."""
        return -self.margin

    @property
    def y0(self) -> float:
        """World y of row 0."""
        return -self.width / 2 - self.margin_y


def _tile_coords(cfg: TerrainConfig) -> tuple[np.ndarray, np.ndarray]:
    """x mod length (nL,) and y mod width (nW,) of one period of grid samples, from x = y = 0."""
    nl, nw = _cells(cfg.length, cfg.resolution), _cells(cfg.width, cfg.resolution)
    return np.arange(nl) * cfg.resolution, np.arange(nw) * cfg.resolution


def _stairs(cfg: TerrainConfig, h: float) -> np.ndarray:
    x, y = _tile_coords(cfg)
    d = np.minimum(x, cfg.length - x)  # periodic distance to the spawn centre
    step = np.clip(np.ceil((d - cfg.start_flat / 2) / cfg.stair_run - _EPS), 0, cfg.steps)
    return np.broadcast_to(h * step, (len(y), len(x)))


def _lateral_stairs(cfg: TerrainConfig, h: float) -> np.ndarray:
    x, y = _tile_coords(cfg)
    band = np.floor(x / cfg.lateral_stair_length + _EPS).astype(int)
    left = y < cfg.width / 2 - _EPS  # y mod width in [0, W/2): the y >= 0 side
    high = (band[None, :] % 2 == 0) == left[:, None]
    return h * high


def _uneven(cfg: TerrainConfig, h: float, rng: np.random.Generator) -> np.ndarray:
    x, y = _tile_coords(cfg)
    s = cfg.uneven_sampling
    coarse = rng.uniform(0.0, h, (_cells(cfg.width, s), _cells(cfg.length, s)))
    ny, nx = coarse.shape
    u, v = x / s, y / s
    c0, r0 = np.floor(u + _EPS).astype(int), np.floor(v + _EPS).astype(int)
    fu, fv = np.clip(u - c0, 0, 1)[None, :], np.clip(v - r0, 0, 1)[:, None]
    c0, r0 = c0 % nx, r0 % ny
    c1, r1 = (c0 + 1) % nx, (r0 + 1) % ny  # periodic neighbours: tiles by construction
    bottom = (1 - fu) * coarse[np.ix_(r0, c0)] + fu * coarse[np.ix_(r0, c1)]
    top = (1 - fu) * coarse[np.ix_(r1, c0)] + fu * coarse[np.ix_(r1, c1)]
    return (1 - fv) * bottom + fv * top


def obstacle_starts(cfg: TerrainConfig, rng: np.random.Generator) -> np.ndarray:
    """Bar start positions in [0, length): gaps U(obstacle_spacing) except the closing one.

    Bars are laid one after another until another would leave less than
    ``max(lo, start_flat)`` before the period closes; that closing gap (adjusted to close the
    period, in [max(lo, start_flat), max(lo, start_flat) + width + hi)) is centred on x = 0.
    """
    lo, hi = cfg.obstacle_spacing
    w, closing_min = cfg.obstacle_width, max(lo, cfg.start_flat)
    starts = [0.0]
    while True:
        nxt = starts[-1] + w + rng.uniform(lo, hi)
        if nxt + w + closing_min > cfg.length:
            break
        starts.append(nxt)
    closing = cfg.length - (starts[-1] + w)
    return np.asarray(starts) + closing / 2


def _obstacles(cfg: TerrainConfig, h: float, rng: np.random.Generator) -> np.ndarray:
    x, y = _tile_coords(cfg)
    starts = obstacle_starts(cfg, rng)
    rel = np.mod(x[None, :] - starts[:, None] + _EPS, cfg.length)
    on = (rel < cfg.obstacle_width).any(axis=0)
    return np.broadcast_to(h * on, (len(y), len(x)))


def height_map(
    kind: str, h: float, cfg: TerrainConfig, rng: np.random.Generator | None = None
) -> np.ndarray:
    """Heights (nrow, ncol) in m of terrain ``kind`` at difficulty ``h`` (see module docstring).

    Row i is at y = cfg.y0 + i resolution, column j at x = cfg.x0 + j resolution. ``h``: stair
    rise per ``stair_run`` (top ``cfg.steps * h``), lateral step height, bar height, upper
    bound of the uniform random heights. ``rng`` is needed for "uneven" and "obstacles".
    The spawn strip is cut flat afterwards (on uneven ground: a curb of up to h at its edges).
    """
    if kind not in KINDS:
        raise ValueError(f"unknown terrain kind {kind!r}; allowed: {', '.join(KINDS)}")
    if not (np.isfinite(h) and h >= 0):
        raise ValueError(f"terrain height h must be finite and >= 0, got {h}")
    if kind in ("uneven", "obstacles") and rng is None:
        raise ValueError(f"terrain kind {kind!r} is random: pass rng")
    nl, nw = _cells(cfg.length, cfg.resolution), _cells(cfg.width, cfg.resolution)
    if kind == "flat" or h == 0:
        tile = np.zeros((nw, nl))
    elif kind == "stairs":
        tile = _stairs(cfg, h)
    elif kind == "lateral_stairs":
        tile = _lateral_stairs(cfg, h)
    else:
        assert rng is not None  # refused above
        tile = _uneven(cfg, h, rng) if kind == "uneven" else _obstacles(cfg, h, rng)
    x, _ = _tile_coords(cfg)
    tile = np.where(np.minimum(x, cfg.length - x) <= cfg.start_flat / 2 + _EPS, 0.0, tile)
    cols = np.mod(np.arange(cfg.ncol) - _cells(cfg.margin, cfg.resolution), nl)
    rows = np.mod(np.arange(cfg.nrow) - _cells(cfg.margin_y + cfg.width / 2, cfg.resolution), nw)
    heights = tile[np.ix_(rows, cols)]
    if heights.max() > cfg.max_elevation:
        raise ValueError(
            f"{kind} at h={h} reaches {heights.max():.3f} m > max_elevation={cfg.max_elevation}"
        )
    return heights


def add_terrain(spec: mujoco.MjSpec, cfg: TerrainConfig) -> None:
    """Add the "terrain" hfield asset and geom (flat until :func:`write_terrain`) to ``spec``.

    Size ``[(length + 2 margin)/2, width/2 + margin_y, max_elevation, base_thickness]``; the
    geom sits at (length/2, 0, 0), so column 0 is at x = -margin and row 0 at y = y0. It
    collides with everything (contype = conaffinity = 1) and takes the floor's friction.
    """
    n = cfg.nrow * cfg.ncol
    rx = (cfg.length + 2 * cfg.margin) / 2
    ry = cfg.width / 2 + cfg.margin_y
    spec.add_hfield(
        name="terrain",
        nrow=cfg.nrow,
        ncol=cfg.ncol,
        size=[rx, ry, cfg.max_elevation, cfg.base_thickness],
        userdata=np.zeros(n).tolist(),
    )
    floor = floor_geom(spec)
    friction = ground_friction(spec)
    if floor is not None and cfg.floor_z is not None:
        floor.pos = [floor.pos[0], floor.pos[1], cfg.floor_z]
    spec.worldbody.add_geom(
        name="terrain",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="terrain",
        pos=[cfg.length / 2, 0.0, 0.0],
        contype=1,
        conaffinity=1,
        friction=friction,
        priority=1,  # the ground's friction wins over the robot geoms' default 1.0
        rgba=list(cfg.rgba),
    )
    if cfg.collision == "boxes":
        add_box_pool(spec, cfg.box_pool, friction, list(cfg.rgba))


_MIN_FIT = 1e-3  # m: the elevation of a fitted flat map (MuJoCo needs a positive one)


def write_terrain(
    model: mujoco.MjModel, heights: np.ndarray, max_height: float | None = None, fit: bool = False
) -> None:
    """Write ``heights`` (nrow, ncol), m, into ``model``'s "terrain" hfield in place.

    MuJoCo stores data in [0, 1] times the elevation ``hfield_size[2]``. The elevation stays the
    compiled one (``TerrainConfig.max_elevation``) unless ``max_height`` (not above it) is
    given: contact bounding boxes come from it, and ``mj_setConst`` (domain randomisation)
    recomputes them from the current value, so shrinking it for one flat map would make every
    later, higher map fall through. ``fit`` sets the elevation to the map's own top instead and
    the geom's bounding box and sphere with it (as ``mj_setConst`` would): robot geoms above the
    map then skip the heightfield narrowphase (the batched env; the surface is the same up to
    float rounding). Array sizes never change, so models stay rollout-compatible.
    A viewer must re-upload the hfield (``mjr_uploadHField``) to show the change.
    """
    hid, gid = model.hfield("terrain").id, model.geom("terrain").id
    nrow, ncol = int(model.hfield_nrow[hid]), int(model.hfield_ncol[hid])
    heights = np.asarray(heights, dtype=float)
    if heights.shape != (nrow, ncol):
        raise ValueError(f"heights must have shape ({nrow}, {ncol}), got {heights.shape}")
    if not np.isfinite(heights).all() or heights.min() < 0:
        raise ValueError("heights must be finite and >= 0")
    top = float(heights.max())
    compiled = float(model.geom_aabb[gid, 2] + model.geom_aabb[gid, 5])  # aabb top = elevation
    if fit:
        compiled = max_height = max(top, _MIN_FIT)
    elev = compiled if max_height is None else float(max_height)
    if top > elev * (1 + 1e-9):
        what = "the compiled TerrainConfig.max_elevation" if max_height is None else "max_height"
        raise ValueError(f"heights reach {top} m, above the elevation {elev} m ({what})")
    if elev > compiled * (1 + 1e-9):
        raise ValueError(
            f"elevation {elev} m exceeds the compiled {compiled} m (TerrainConfig.max_elevation)"
        )
    adr = int(model.hfield_adr[hid])
    model.hfield_data[adr : adr + nrow * ncol] = (heights / elev).ravel()
    model.hfield_size[hid, 2] = elev
    if fit:
        sx, sy, _, base = model.hfield_size[hid]
        model.geom_aabb[gid, 2], model.geom_aabb[gid, 5] = (elev - base) / 2, (elev + base) / 2
        model.geom_rbound[gid] = np.sqrt(sx * sx + sy * sy + max(elev, base) ** 2)


def wrap_xy(x: Array, y: Array, cfg: TerrainConfig) -> tuple[Array, Array, Array]:
    """``(x', y', shift)``: x' in [0, length), y' in [-width/2, width/2), shift (N, 2) = new - old.

    Whole periods only, so the terrain under a wrapped point is unchanged. numpy or torch.
    """
    if not is_torch_array(x):
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    xp = namespace(x, y)
    dx = -cfg.length * xp.floor(x / cfg.length)
    dy = -cfg.width * xp.floor((y + cfg.width / 2) / cfg.width)
    return x + dx, y + dy, xp.stack([dx, dy], axis=-1)


def terrain_height(
    heights: Array,
    cfg: TerrainConfig,
    x: Array,
    y: Array,
    index: Array | None = None,
) -> Array:
    """Terrain height at world (x, y) (N,), periodic; MuJoCo's hfield surface inside its area.

    ``heights`` is one map (nrow, ncol) for all points, or a stack (M, nrow, ncol): point k
    reads map ``index[k]`` (default: map k, M = N). Interpolation is MuJoCo's: each cell is
    two triangles split along the diagonal from (row, col) to (row + 1, col + 1), so the
    result is MuJoCo's surface, not a bilinear approximation of it. numpy, or torch tensors
    (``heights``, ``x``, ``y`` and ``index``) on one device.
    """
    torch_in = is_torch_array(heights)
    if not torch_in:
        heights = np.asarray(heights)
    if heights.ndim not in (2, 3) or heights.shape[-2:] != (cfg.nrow, cfg.ncol):
        raise ValueError(
            f"heights must be (nrow, ncol) = {(cfg.nrow, cfg.ncol)}, got {heights.shape}"
        )
    xw, yw, _ = wrap_xy(x, y, cfg)
    if heights.ndim == 3:
        if torch_in:
            k = namespace(heights).arange(heights.shape[0], device=heights.device)
            k = k if index is None else index
        else:
            k = np.arange(heights.shape[0]) if index is None else np.asarray(index, dtype=int)
        if xw.ndim != 1 or k.shape != xw.shape:
            raise ValueError(f"{k.shape[0]} maps need as many points, got x of shape {xw.shape}")
        k = (k,)
    elif index is not None:
        raise ValueError("index selects maps from a stack (M, nrow, ncol), got one map")
    else:
        k = ()
    return surface_height(heights, cfg.x0, cfg.y0, cfg.resolution, xw, yw, k)
