"""The evaluation course of Sec. 3.2: terrains and dynamic obstacles in a row along +x.

A course is a list of :class:`Segment` s laid out one after another from ``CourseConfig.start``
(a flat run-up; the robot spawns at x = 0), separated by ``gap`` metres of flat ground and
followed by a flat ``finish``. Ground segments (stairs, obstacles, lateral stairs, uneven) are
one heightfield; seesaws and floating blocks are bodies with joints; the slippery patch is a
thin low-friction slab. :func:`build_course` adds it all to a robot's ``MjSpec`` and returns
each segment's x range, which the course run uses for its per-segment table. One file: the
segment list, its heights and the bodies built from it are one concept (the course).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hiercontrol.terrains.heightfield import EPS as _EPS
from hiercontrol.terrains.heightfield import floor_geom, ground_friction, write_heights

SegmentKind = Literal[
    "flat",
    "stairs",
    "obstacles",
    "lateral_stairs",
    "uneven",
    "seesaw",
    "floating_blocks",
    "slippery",
]
GROUND_KINDS = ("flat", "stairs", "obstacles", "lateral_stairs", "uneven")
PIT = 0.12  # m, depth of the floating blocks' pit below z = 0
SLAB = 0.03  # m, thickness of the slippery slab, set into the ground
VISUAL_STRIDE = 4  # the drawn heightfield keeps every 4th sample (8 cm)
MAX_HFIELD_SAMPLES = 10_000_000  # the paper's course has 0.27 M (35.5 m x 3 m at 2 cm)


class Segment(BaseModel):
    """One stretch of the course. ``height`` means, by kind: stair rise, bar height, lateral
    step, largest random height, seesaw pivot height (top of the level plank); unused for
    flat, slippery and floating blocks."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    kind: SegmentKind
    length: float = Field(gt=0, le=50, description="along x, m")
    height: float = Field(0.06, ge=0, le=0.3, description="m")
    name: str | None = Field(None, description="label in the table (default: kind)")
    stair_run: float = Field(0.30, gt=0, description="tread depth, m")
    stair_steps: int = Field(4, ge=1, le=20, description="steps up (then as many down)")
    obstacle_width: float = Field(0.10, gt=0, description="bar depth along x, m")
    obstacle_spacing: float = Field(1.0, gt=0, description="bar start to bar start, m")
    lateral_band: float = Field(1.0, gt=0, description="band length along x, m")
    sampling: float = Field(0.04, gt=0, description="grid of the random heights, m")
    friction: float = Field(0.15, gt=0, le=2, description="slippery patch friction")
    plank_width: float = Field(1.2, gt=0, description="seesaw plank width (y), m")
    plank_mass: float = Field(8.0, gt=0, description="seesaw plank mass, kg")
    block_size: float = Field(0.25, gt=0, description="floating block edge (x and y), m")
    block_field_width: float = Field(1.5, gt=0, description="blocks span this width (y), m")
    block_mass: float = Field(2.0, gt=0, description="kg")
    block_stiffness: float = Field(2000.0, gt=0, description="slider spring, N/m")
    block_damping: float = Field(50.0, ge=0, description="slider damper, Ns/m")

    @property
    def label(self) -> str:
        return self.name or self.kind

    @model_validator(mode="after")
    def _fits(self) -> Segment:
        if self.kind == "stairs" and 2 * self.stair_steps * self.stair_run > self.length + _EPS:
            raise ValueError(
                f"stairs: {self.stair_steps} steps up and down of {self.stair_run} m need "
                f"length >= {2 * self.stair_steps * self.stair_run} m, got {self.length}"
            )
        if self.kind == "seesaw" and not 0.04 < self.height < self.length / 2:
            raise ValueError(
                f"seesaw: height must be in (0.04 m plank, length/2), got {self.height}"
            )
        if self.kind == "floating_blocks":
            n = self.length / self.block_size
            if abs(n - round(n)) > 1e-6 or round(n) < 1:
                raise ValueError(
                    f"floating_blocks: length {self.length} must be a whole number of "
                    f"block_size {self.block_size}"
                )
        return self


def default_segments() -> tuple[Segment, ...]:
    """Sec. 3.2's course, in the paper's order, every height 6 cm."""
    return (
        Segment(kind="stairs", length=3.0),
        Segment(kind="obstacles", length=4.0),
        Segment(kind="lateral_stairs", length=4.0),
        Segment(kind="uneven", length=6.0),
        Segment(kind="seesaw", length=2.0, height=0.08, name="seesaw_1"),
        Segment(kind="seesaw", length=2.0, height=0.08, name="seesaw_2"),
        Segment(kind="floating_blocks", length=3.0),
        Segment(kind="slippery", length=3.0),
    )


class CourseConfig(BaseModel):
    """The segment list (order kept), flat run-up, gaps and finish, width and heightfield grid.
    ``seed`` draws the random heights and nothing else."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    segments: tuple[Segment, ...] = Field(default_factory=default_segments, min_length=1)
    start: float = Field(2.0, ge=0.5, description="flat run-up before the first segment, m")
    gap: float = Field(0.5, ge=0, description="flat ground between segments, m")
    finish: float = Field(2.0, ge=0.5, description="flat ground after the last segment, m")
    width: float = Field(3.0, gt=0.5, le=20, description="course width (y), m")
    resolution: float = Field(0.02, gt=0, le=0.1, description="heightfield grid, m")
    seed: int = Field(0, ge=0, description="numpy seed of the random heights")

    @model_validator(mode="after")
    def _grid(self) -> CourseConfig:
        # the heightfield is (width / resolution) x (total_length / resolution) float64s
        samples = (self.total_length + 1.0) / self.resolution * (self.width / self.resolution)
        if not samples <= MAX_HFIELD_SAMPLES:
            raise ValueError(
                f"the course heightfield would have {samples:.3g} samples (length "
                f"{self.total_length:g} m x width {self.width:g} m at {self.resolution:g} m), "
                f"more than {MAX_HFIELD_SAMPLES:.0e}: shorten the course or coarsen resolution"
            )
        for s in self.segments:
            if s.kind == "uneven" and s.sampling < self.resolution:
                raise ValueError(f"uneven sampling {s.sampling} < resolution {self.resolution}")
        return self

    @property
    def total_length(self) -> float:
        """Spawn (x = 0) to the end of the finish, m."""
        seg = sum(s.length for s in self.segments)
        return self.start + seg + self.gap * (len(self.segments) - 1) + self.finish


@dataclass(frozen=True)
class SegmentSpan:
    """Where a segment lies on the built course."""

    name: str
    kind: str
    x0: float
    x1: float


@dataclass(frozen=True)
class Course:
    """A built course: the segments' spans, the finish line and the heightfield (for tests)."""

    spans: tuple[SegmentSpan, ...]
    finish_x: float
    heights: np.ndarray  # (nrow, ncol), m
    x0: float  # world x of heightfield column 0
    y0: float  # world y of row 0
    resolution: float
    width: float  # across y, centred on y = 0 (CourseConfig.width), m

    def write(self, model: mujoco.MjModel) -> None:
        """Write the heights into ``model``'s "course" heightfield (after compiling)."""
        write_heights(model, "course", self.heights, offset=PIT)
        coarse = self.heights[::VISUAL_STRIDE, ::VISUAL_STRIDE]
        write_heights(model, "course_visual", coarse, offset=PIT)

    def height(self, x: float, y: float) -> float:
        """Static ground height at (x, y) (nearest grid sample; 0 outside the grid)."""
        c = int(round((x - self.x0) / self.resolution))
        r = int(round((y - self.y0) / self.resolution))
        if 0 <= r < self.heights.shape[0] and 0 <= c < self.heights.shape[1]:
            return float(self.heights[r, c])
        return 0.0


def layout(cfg: CourseConfig) -> tuple[SegmentSpan, ...]:
    """Each segment's x range, in order."""
    spans, x = [], cfg.start
    for i, s in enumerate(cfg.segments):
        spans.append(SegmentSpan(s.label, s.kind, x, x + s.length))
        x += s.length + (cfg.gap if i + 1 < len(cfg.segments) else 0.0)
    return tuple(spans)


def _ground(s: Segment, u: np.ndarray, y: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Heights (len(y), len(u)) of a ground segment; u in [0, length) from its start."""
    h, shape = s.height, (len(y), len(u))
    if s.kind == "stairs":
        up = np.ceil(u / s.stair_run - _EPS)
        down = np.ceil((s.length - u) / s.stair_run - _EPS)
        return np.broadcast_to(h * np.clip(np.minimum(up, down), 0, s.stair_steps), shape)
    if s.kind == "obstacles":
        rel = np.mod(u - s.obstacle_spacing / 2 + _EPS, s.obstacle_spacing)
        on = (rel < s.obstacle_width) & (u >= s.obstacle_spacing / 2 - _EPS)
        return np.broadcast_to(h * on, shape)
    if s.kind == "lateral_stairs":
        band = np.floor(u / s.lateral_band + _EPS).astype(int)
        return h * ((band[None, :] % 2 == 0) == (y[:, None] >= 0))
    if s.kind == "uneven":
        nx = int(np.ceil(s.length / s.sampling)) + 2
        ny = int(np.ceil((y[-1] - y[0]) / s.sampling)) + 2
        coarse = rng.uniform(0.0, h, (ny, nx))
        fu, fv = u / s.sampling, (y - y[0]) / s.sampling
        c0, r0 = np.floor(fu).astype(int), np.floor(fv).astype(int)
        a, b = (fu - c0)[None, :], (fv - r0)[:, None]
        lo = (1 - a) * coarse[np.ix_(r0, c0)] + a * coarse[np.ix_(r0, c0 + 1)]
        hi = (1 - a) * coarse[np.ix_(r0 + 1, c0)] + a * coarse[np.ix_(r0 + 1, c0 + 1)]
        return (1 - b) * lo + b * hi
    return np.zeros(shape)


def course_heights(cfg: CourseConfig) -> tuple[np.ndarray, float, float]:
    """The heightfield (nrow, ncol), the world x of column 0 and the world y of row 0."""
    res, back = cfg.resolution, 1.0
    ncol = int(round((cfg.total_length + back) / res)) + 1
    nrow = int(round(cfg.width / res)) + 1
    x0, y0 = -back, -cfg.width / 2
    x = x0 + res * np.arange(ncol)
    y = y0 + res * np.arange(nrow)
    heights = np.zeros((nrow, ncol))
    rng = np.random.default_rng(cfg.seed)
    for s, span in zip(cfg.segments, layout(cfg), strict=True):
        if s.kind not in GROUND_KINDS:
            continue
        cols = (x >= span.x0 - _EPS) & (x < span.x1 - _EPS)
        heights[:, cols] = _ground(s, x[cols] - span.x0, y, rng)
    return heights, x0, y0


def _add_seesaw(spec: mujoco.MjSpec, s: Segment, span: SegmentSpan, i: int) -> None:
    thick = 0.04
    half = s.length / 2
    # The hinge is under the plank, so its centre of mass is above it and it tips to a side.
    pivot = s.height - thick
    body = spec.worldbody.add_body(name=f"seesaw{i}", pos=[span.x0 + half, 0.0, pivot])
    # Limits stop the plank when an end reaches the ground; it starts with its near end down.
    tilt = float(np.arcsin(min(1.0, pivot / half)))
    body.add_joint(
        name=f"seesaw{i}_hinge",
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=[0, 1, 0],
        range=[-tilt, tilt],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        damping=1.0,
        ref=-tilt,  # the compiled pose (below) is the joint angle -tilt: angles are from level
    )
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half, s.plank_width / 2, thick / 2],
        pos=[0, 0, thick / 2],
        mass=s.plank_mass,
        friction=[0.8, 0.005, 0.0001],
        priority=1,
        rgba=[0.6, 0.4, 0.2, 1],
    )
    spec.add_exclude(bodyname1="world", bodyname2=f"seesaw{i}")
    body.quat = [np.cos(tilt / 2), 0.0, -np.sin(tilt / 2), 0.0]  # near (low-x) end down


def block_field(s: Segment, width: float) -> tuple[int, int]:
    """Blocks along x and across y of a floating-blocks segment on a course ``width`` wide."""
    nx = max(1, int(np.floor(s.length / s.block_size + _EPS)))
    ny = max(1, int(np.floor(min(width, s.block_field_width) / s.block_size + _EPS)))
    return nx, ny


def _add_blocks(spec: mujoco.MjSpec, s: Segment, span: SegmentSpan, width: float, i: int) -> None:
    thick, g = 0.1, 9.81
    nx, ny = block_field(s, width)
    gap = 0.004  # blocks must not touch one another
    xs = span.x0 + s.block_size * (np.arange(nx) + 0.5)
    ys = s.block_size * (np.arange(ny) - (ny - 1) / 2)
    for a, x in enumerate(xs):
        for b, y in enumerate(ys):
            name = f"blocks{i}_{a}_{b}"
            body = spec.worldbody.add_body(name=name, pos=[float(x), float(y), 0.0])
            body.add_joint(
                name=f"{name}_slide",
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=[0, 0, 1],
                stiffness=s.block_stiffness,
                damping=s.block_damping,
                # the spring's rest point is lifted so the block floats level at z = 0
                springref=s.block_mass * g / s.block_stiffness,
            )
            body.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                # contype 2 / conaffinity 1: the robot's geoms (contype 1) touch it, other
                # blocks (contype 2 & conaffinity 1 = 0) do not
                contype=2,
                conaffinity=1,
                size=[s.block_size / 2 - gap, s.block_size / 2 - gap, thick / 2],
                pos=[0, 0, -thick / 2],
                mass=s.block_mass,
                friction=[0.8, 0.005, 0.0001],
                priority=1,
                rgba=[0.3, 0.5, 0.7, 1] if (a + b) % 2 else [0.35, 0.55, 0.75, 1],
            )
            spec.add_exclude(bodyname1="world", bodyname2=name)


def build_course(spec: mujoco.MjSpec, cfg: CourseConfig | None = None) -> Course:
    """Add the course to ``spec`` (a robot's spec with its "floor"); returns the layout.

    Compile the spec, then call :meth:`Course.write` on the model: MuJoCo's compiler rescales
    heightfield data to [0, 1], so the heights are written after compiling, as
    :func:`~hiercontrol.terrains.periodic.write_terrain` does. The floor plane drops under the
    heightfield, so feet touch one surface, not two. Floating blocks sit in a pit (the
    heightfield is cut ``PIT`` deep under them) and ride on their springs alone: they do not
    collide with the ground or with each other. The slippery slab is set ``SLAB`` deep into the
    ground, its top flush with it, so feet sinking into the soft contact still touch only it.
    """
    cfg = cfg or CourseConfig()
    heights, x0, y0 = course_heights(cfg)
    spans = layout(cfg)
    res = cfg.resolution
    xs = x0 + res * np.arange(heights.shape[1])
    ys = y0 + res * np.arange(heights.shape[0])
    for s, span in zip(cfg.segments, spans, strict=True):
        # Cut strictly inside the covered area, so the pit's edge slopes lie under the blocks
        # (or the slab) and no foot can step into a gap.
        inside_x = (xs > span.x0 + _EPS) & (xs < span.x1 - _EPS)
        if s.kind == "floating_blocks":
            half_y = block_field(s, cfg.width)[1] * s.block_size / 2
            inside_y = np.abs(ys) < half_y - _EPS
            heights[np.ix_(inside_y, inside_x)] = -PIT
        elif s.kind == "slippery":
            heights[:, inside_x] = -SLAB
    elev = float(heights.max()) + PIT + 0.01
    nrow, ncol = heights.shape
    spec.add_hfield(
        name="course",
        nrow=nrow,
        ncol=ncol,
        size=[(ncol - 1) * res / 2, (nrow - 1) * res / 2, elev, 0.1],
        userdata=np.zeros(nrow * ncol).tolist(),
    )
    floor = floor_geom(spec)
    friction = ground_friction(spec)
    if floor is not None:
        floor.pos = [floor.pos[0], floor.pos[1], -PIT - 0.01]
    centre = [x0 + (ncol - 1) * res / 2, y0 + (nrow - 1) * res / 2, -PIT]
    spec.worldbody.add_geom(
        name="course",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="course",
        pos=centre,
        friction=friction,
        priority=1,
        group=3,  # hidden: the coarser copy below is what renderers draw
        rgba=[0.55, 0.55, 0.6, 1],
    )
    # Software OpenGL spends most of a frame on the fine grid's triangles; a copy at every
    # VISUAL_STRIDE-th sample, which collides with nothing, draws several times faster.
    vr, vc = (nrow - 1) // VISUAL_STRIDE + 1, (ncol - 1) // VISUAL_STRIDE + 1
    spec.add_hfield(
        name="course_visual",
        nrow=vr,
        ncol=vc,
        size=[(vc - 1) * res * VISUAL_STRIDE / 2, (vr - 1) * res * VISUAL_STRIDE / 2, elev, 0.1],
        userdata=np.zeros(vr * vc).tolist(),
    )
    spec.worldbody.add_geom(
        name="course_visual",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="course_visual",
        pos=[
            x0 + (vc - 1) * res * VISUAL_STRIDE / 2,
            y0 + (vr - 1) * res * VISUAL_STRIDE / 2,
            -PIT,
        ],
        contype=0,
        conaffinity=0,
        rgba=[0.55, 0.55, 0.6, 1],
    )
    for i, (s, span) in enumerate(zip(cfg.segments, spans, strict=True)):
        if s.kind == "seesaw":
            _add_seesaw(spec, s, span, i)
        elif s.kind == "floating_blocks":
            _add_blocks(spec, s, span, cfg.width, i)
        elif s.kind == "slippery":
            thick = SLAB
            spec.worldbody.add_geom(
                name=f"slippery{i}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[s.length / 2, cfg.width / 2, thick / 2],
                pos=[(span.x0 + span.x1) / 2, 0.0, -thick / 2],  # top flush with the ground
                friction=[s.friction, 0.005, 0.0001],
                priority=2,  # above the ground's priority 1: its friction wins
                rgba=[0.7, 0.85, 0.95, 1],
            )
    finish = spans[-1].x1 + cfg.finish / 2
    return Course(spans, finish, heights, x0, y0, res, cfg.width)
