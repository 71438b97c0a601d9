"""Piecewise-flat terrain as boxes: a height grid whose map is constant on rectangles (stairs,
lateral stairs, bars) becomes one box per rectangle, standing on z = 0.

A foot on a heightfield is tested against every triangle under it (3-4 contacts); on a box it is
one primitive test, so a step on stairs or bars costs about what flat ground does. Box edges lie
halfway between the last low and the first high grid sample, where the heightfield's one-cell
ramp crosses half the step, so the two surfaces agree at every grid sample and differ only
inside the ramp cells (MuJoCo's heightfield cannot draw a vertical face).

Models are compiled with a fixed pool of boxes (MuJoCo sizes arrays at compile time); an unused
box is parked far below the ground, where the broadphase never pairs it with the robot. The world
body's bounding-volume tree (MuJoCo's midphase) is compiled from the parked positions, so every
write refits it (:class:`BoxPool`): without that, feet pass through the moved boxes.
"""

from __future__ import annotations

import mujoco
import numpy as np

PARK_Z = -50.0  # m: where unused pool boxes wait
_MIN_HALF = 1e-4  # m: MuJoCo needs positive box sizes


def boxes_from_map(
    heights: np.ndarray,
    x0: float,
    y0: float,
    resolution: float,
    max_boxes: int | None = None,
) -> np.ndarray | None:
    """Boxes (K, 6) ``[x_lo, x_hi, y_lo, y_hi, top, 0]`` covering ``heights`` (nrow, ncol) > 0.

    Rows are grouped into bands of identical rows, each band's row into runs of equal height;
    every run above 0 is a box spanning its cells (to half a cell past its outer samples, the
    grid's border at its edges). None when the map needs more than ``max_boxes`` boxes (it is
    not piecewise flat on rectangles, e.g. uneven ground).
    """
    heights = np.asarray(heights, dtype=float)
    nrow, ncol = heights.shape
    x_end, y_end = x0 + (ncol - 1) * resolution, y0 + (nrow - 1) * resolution
    new_band = np.flatnonzero(np.any(heights[1:] != heights[:-1], axis=1)) + 1
    bands = np.split(np.arange(nrow), new_band)
    if max_boxes is not None and len(bands) > max_boxes:
        return None
    out = []
    for rows in bands:
        line = heights[rows[0]]
        starts = np.concatenate([[0], np.flatnonzero(line[1:] != line[:-1]) + 1])
        ends = np.concatenate([starts[1:] - 1, [ncol - 1]])
        for c0, c1 in zip(starts, ends, strict=True):
            if line[c0] <= 0:
                continue
            out.append(
                [
                    max(x0, x0 + (c0 - 0.5) * resolution),
                    min(x_end, x0 + (c1 + 0.5) * resolution),
                    max(y0, y0 + (rows[0] - 0.5) * resolution),
                    min(y_end, y0 + (rows[-1] + 0.5) * resolution),
                    line[c0],
                    0.0,
                ]
            )
            if max_boxes is not None and len(out) > max_boxes:
                return None
    return np.asarray(out, dtype=float).reshape(-1, 6)


def box_surface(boxes: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Height of the box terrain at points (x, y) (M,): the top of a box covering it, else 0."""
    x, y = np.asarray(x, dtype=float)[:, None], np.asarray(y, dtype=float)[:, None]
    b = boxes[None]
    inside = (x >= b[..., 0]) & (x <= b[..., 1]) & (y >= b[..., 2]) & (y <= b[..., 3])
    return np.where(inside, b[..., 4], 0.0).max(axis=1, initial=0.0)


def add_box_pool(spec: mujoco.MjSpec, n: int, friction: list[float], rgba: list[float]) -> None:
    """Add ``n`` parked ground boxes ``terrain_box{k}`` to ``spec``'s world body."""
    for k in range(n):
        spec.worldbody.add_geom(
            name=f"terrain_box{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.1, 0.1, 0.1],
            pos=[0.0, 0.0, PARK_Z],
            contype=1,
            conaffinity=1,
            friction=friction,
            priority=1,  # the ground's friction wins, as for the heightfield
            rgba=rgba,
        )


class BoxPool:
    """The pool geoms of one compiled model layout and the world-body tree nodes to refit."""

    def __init__(self, model: mujoco.MjModel):
        ids, k = [], 0
        while True:
            try:
                ids.append(model.geom(f"terrain_box{k}").id)
            except KeyError:
                break
            k += 1
        self.ids = np.asarray(ids, dtype=int)
        adr, num = int(model.body_bvhadr[0]), int(model.body_bvhnum[0])
        self.adr, self.num = adr, num
        nodeid = np.asarray(model.bvh_nodeid[adr : adr + num])
        child = np.asarray(model.bvh_child[adr : adr + num])
        depth = np.asarray(model.bvh_depth[adr : adr + num])
        where = {int(g): j for j, g in enumerate(nodeid) if g >= 0}
        if len(self.ids) and any(int(g) not in where for g in self.ids):
            raise RuntimeError("a pool box is missing from the world body's bounding-volume tree")
        self.leaf = np.asarray([where[int(g)] for g in self.ids], dtype=int)
        # internal nodes level by level from the deepest: children are refitted first
        self.levels = [
            np.flatnonzero((depth == d) & (nodeid < 0)) for d in range(int(depth.max()), -1, -1)
        ]
        self.child = child
        if (child[nodeid < 0] <= np.flatnonzero(nodeid < 0)[:, None]).any():
            raise RuntimeError("unexpected bounding-volume tree layout (child before parent)")

    def __len__(self) -> int:
        return len(self.ids)

    def write(self, model: mujoco.MjModel, boxes: np.ndarray) -> None:
        """Place ``boxes`` (K, 6) on the first K pool geoms, park the rest, refit the tree."""
        write_boxes(model, self.ids, boxes)
        if not len(self.ids):
            return
        aabb = model.bvh_aabb[self.adr : self.adr + self.num]
        aabb[self.leaf, :3] = model.geom_pos[self.ids]  # axis-aligned, centred on the geom
        aabb[self.leaf, 3:] = model.geom_size[self.ids]
        for nodes in self.levels:
            a, b = aabb[self.child[nodes, 0]], aabb[self.child[nodes, 1]]
            lo = np.minimum(a[:, :3] - a[:, 3:], b[:, :3] - b[:, 3:])
            hi = np.maximum(a[:, :3] + a[:, 3:], b[:, :3] + b[:, 3:])
            aabb[nodes, :3], aabb[nodes, 3:] = (lo + hi) / 2, (hi - lo) / 2


def pool_ids(model: mujoco.MjModel) -> np.ndarray:
    """Geom ids of the box pool, in order (empty when the model has none)."""
    return BoxPool(model).ids


def write_boxes(model: mujoco.MjModel, ids: np.ndarray, boxes: np.ndarray) -> None:
    """Place ``boxes`` (K, 6) on the first K pool geoms ``ids``; park the rest.

    Sizes, bounding boxes and bounding spheres are written together (``mj_setConst`` would
    recompute the same). The world body's tree is not refitted: use :meth:`BoxPool.write`.
    """
    if len(boxes) > len(ids):
        raise ValueError(f"{len(boxes)} boxes do not fit the pool of {len(ids)}")
    k = len(boxes)
    half = np.full((len(ids), 3), _MIN_HALF)
    pos = np.zeros((len(ids), 3))
    pos[:, 2] = PARK_Z
    if k:
        half[:k, 0] = (boxes[:, 1] - boxes[:, 0]) / 2
        half[:k, 1] = (boxes[:, 3] - boxes[:, 2]) / 2
        half[:k, 2] = boxes[:, 4] / 2
        pos[:k, 0] = (boxes[:, 0] + boxes[:, 1]) / 2
        pos[:k, 1] = (boxes[:, 2] + boxes[:, 3]) / 2
        pos[:k, 2] = boxes[:, 4] / 2
    half = np.maximum(half, _MIN_HALF)
    model.geom_size[ids] = half
    model.geom_pos[ids] = pos
    model.geom_aabb[ids, :3] = 0.0
    model.geom_aabb[ids, 3:] = half
    model.geom_rbound[ids] = np.linalg.norm(half, axis=1)
