"""Terrains: periodic training maps (:mod:`.periodic`), the evaluation course (:mod:`.course`),
and the shared heightfield (:mod:`.heightfield`) and box (:mod:`.boxes`) geometry."""

from hiercontrol.terrains.periodic import (
    BOX_KINDS,
    KINDS,
    TerrainConfig,
    TerrainKind,
    add_terrain,
    height_map,
    terrain_height,
    wrap_xy,
    write_terrain,
)

__all__ = [
    "BOX_KINDS",
    "KINDS",
    "TerrainConfig",
    "TerrainKind",
    "add_terrain",
    "height_map",
    "terrain_height",
    "wrap_xy",
    "write_terrain",
]
