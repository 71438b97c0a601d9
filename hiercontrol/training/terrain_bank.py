"""Per-env terrains of the batched env: kind per env, height map per episode, lookups and wrap."""

from __future__ import annotations

import numpy as np

from hiercontrol.sim.batched import BatchedSim
from hiercontrol.terrains.boxes import BoxPool, boxes_from_map
from hiercontrol.terrains.periodic import (
    BOX_KINDS,
    TerrainConfig,
    height_map,
    terrain_height,
    wrap_xy,
    write_terrain,
)
from hiercontrol.xp import Array, is_torch_array


class TerrainBank:
    """Env j gets terrain kind ``cfg.kinds[j % len(kinds)]``; its map is redrawn at each reset.

    The maps are periodic in x (``cfg.length``) and y (``cfg.width``), so a robot leaving the
    period is moved back by one period (:meth:`wrap`) without changing what it stands on.
    Each map collides as one of three things: the floor plane raised to 0 (a flat map), the
    model's box pool (a piecewise-flat map with ``cfg.collision == "boxes"``) or the heightfield.
    ``box_fallbacks`` counts box maps that needed more boxes than the pool holds.
    Lookups and the wrap take numpy or (the Warp device path) torch; the maps' device copy is
    refreshed for the envs redrawn since the last lookup.
    """

    def __init__(self, sim: BatchedSim, cfg: TerrainConfig, num_envs: int, fit: bool = True):
        self.sim, self.cfg, self.fit = sim, cfg, fit
        self.kind = [cfg.kinds[j % len(cfg.kinds)] for j in range(num_envs)]
        self.maps = np.zeros((num_envs, cfg.nrow, cfg.ncol), dtype=np.float32)
        m = sim.nominal
        self._terrain, self._floor = m.geom("terrain").id, m.geom("floor").id
        self.floor_z = float(m.geom_pos[self._floor, 2])
        self.pool = BoxPool(m)
        self.ground_geoms = [self._floor, self._terrain, *self.pool.ids.tolist()]
        self.box_fallbacks = 0
        self._device_maps = None  # torch copy of ``maps`` (device path)
        self._redrawn = np.ones(num_envs, dtype=bool)  # rows the device copy lacks

    def regenerate(self, ids: np.ndarray, heights: np.ndarray, rng: np.random.Generator) -> None:
        """New maps for envs ``ids`` at difficulties ``heights`` (m), written into their models."""
        cfg = self.cfg
        for i, h in zip(ids, heights, strict=True):
            hm = height_map(self.kind[i], float(h), cfg, rng)
            model = self.sim.models[i]
            self.maps[i] = hm
            self._redrawn[i] = True
            rough = bool(hm.any())
            boxes = None
            if rough and len(self.pool) and self.kind[i] in BOX_KINDS:
                boxes = boxes_from_map(hm, cfg.x0, cfg.y0, cfg.resolution, len(self.pool))
                self.box_fallbacks += boxes is None
            if len(self.pool):
                self.pool.write(model, boxes if boxes is not None else np.zeros((0, 6)))
            on_hfield = rough and boxes is None
            if on_hfield:
                write_terrain(model, hm, fit=self.fit)  # fit: robot geoms above it skip it
            # A flat map (or boxes) stands on the floor plane raised to 0: one contact per foot
            # instead of the heightfield's 2-4, about half the cost of a physics step.
            model.geom_contype[self._terrain] = model.geom_conaffinity[self._terrain] = on_hfield
            model.geom_pos[self._floor, 2] = self.floor_z if on_hfield else 0.0

    def height(self, ids: Array, x: Array, y: Array) -> Array:
        """Terrain height (n,) under world points (x, y) of envs ``ids`` (MuJoCo's surface)."""
        if is_torch_array(x):
            return terrain_height(self.device_maps(x), self.cfg, x, y, index=ids)
        return terrain_height(self.maps, self.cfg, x, y, index=ids)

    def device_maps(self, like):
        """The maps as a torch tensor on ``like``'s device, redrawn rows uploaded."""
        import torch

        if self._device_maps is None or self._device_maps.device != like.device:
            self._device_maps = torch.as_tensor(self.maps, device=like.device)
            self._redrawn[:] = False
        elif self._redrawn.any():
            rows = np.flatnonzero(self._redrawn)
            dev_rows = torch.as_tensor(rows, device=like.device)
            self._device_maps[dev_rows] = torch.as_tensor(self.maps[rows], device=like.device)
            self._redrawn[:] = False
        return self._device_maps

    def wrap(self, state: Array) -> Array:
        """Move bases outside the period back into it (in place); returns the x shift (N,)
        such that unwrapped x = wrapped x + shift. numpy or torch (the device path, whose
        caller writes the wrapped bases back into the worlds)."""
        xw, yw, shift = wrap_xy(state[:, 1], state[:, 2], self.cfg)
        state[:, 1], state[:, 2] = xw, yw
        return -shift[:, 0]
