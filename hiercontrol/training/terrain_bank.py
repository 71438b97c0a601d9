"""Per-env terrains of the batched env: kind per env, height map per episode, lookups and wrap."""

from __future__ import annotations

import numpy as np

from hiercontrol.sim.batched import BatchedSim
from hiercontrol.sim.terrain import (
    TerrainConfig,
    height_map,
    terrain_height,
    wrap_xy,
    write_terrain,
)


class TerrainBank:
    """Env j gets terrain kind ``cfg.kinds[j % len(kinds)]``; its map is redrawn at each reset.

    The maps are periodic in x (``cfg.length``) and y (``cfg.width``), so a robot leaving the
    period is moved back by one period (:meth:`wrap`) without changing what it stands on.
    """

    def __init__(self, sim: BatchedSim, cfg: TerrainConfig, num_envs: int, fit: bool = True):
        self.sim, self.cfg, self.fit = sim, cfg, fit
        self.kind = [cfg.kinds[j % len(cfg.kinds)] for j in range(num_envs)]
        self.maps = np.zeros((num_envs, cfg.nrow, cfg.ncol), dtype=np.float32)
        m = sim.nominal
        self._terrain, self._floor = m.geom("terrain").id, m.geom("floor").id
        self.floor_z = float(m.geom_pos[self._floor, 2])

    def regenerate(self, ids: np.ndarray, heights: np.ndarray, rng: np.random.Generator) -> None:
        """New maps for envs ``ids`` at difficulties ``heights`` (m), written into their models."""
        for i, h in zip(ids, heights, strict=True):
            hm = height_map(self.kind[i], float(h), self.cfg, rng)
            model = self.sim.models[i]
            write_terrain(model, hm, fit=self.fit)  # fit: robot geoms above it skip it
            self.maps[i] = hm
            # A flat map is the floor plane raised to 0: one contact per foot instead of the
            # heightfield's 2-4, about half the cost of a physics step.
            rough = int(hm.any())
            model.geom_contype[self._terrain] = model.geom_conaffinity[self._terrain] = rough
            model.geom_pos[self._floor, 2] = self.floor_z if rough else 0.0

    def height(self, ids: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Terrain height (n,) under world points (x, y) of envs ``ids`` (MuJoCo's surface)."""
        return terrain_height(self.maps, self.cfg, x, y, index=ids)

    def wrap(self, state: np.ndarray) -> np.ndarray:
        """Move bases outside the period back into it (in place); returns the x shift (N,)
        such that unwrapped x = wrapped x + shift."""
        xw, yw, shift = wrap_xy(state[:, 1], state[:, 2], self.cfg)
        state[:, 1], state[:, 2] = xw, yw
        return -shift[:, 0]
