"""Density-map plugins (stage `density_map`): specs here (light imports only), implementations
in submodules."""

from dataclasses import dataclass

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class RoomformerDensityConfig:
    """Point-density maps as the RoomFormer / HEAT preprocessing builds them, and the
    below-horizon height-occupancy map for clutter (plugins/densitymap/roomformer.py)."""

    size: int = ranged(256, "[8, inf)")
    """Pixels per side of the (square) map."""
    min_range: float = ranged(0.5, "[0, inf)")
    """Metres: nearer pixels are left out (the camera rig, the floor under it)."""
    xy_step: float = ranged(0.01, "(0, inf)")
    """Metres: voxel size in x and y (one point per voxel)."""
    z_step: float = ranged(0.1, "(0, inf)")
    """Metres: voxel size in z, and the height bins of the below-horizon map."""
    pad: float = ranged(0.1, "[0, inf)")
    """Bounds padded by this fraction of the points' extent, per axis."""
    floor_band: float = ranged(0.1, "[0, inf)")
    """Metres above the floor bin left out of the below-horizon (clutter) map."""


SPECS = [
    PluginSpec("roomformer", "density_map", RoomformerDensityConfig,
               "plugins.densitymap.roomformer.RoomformerDensity",
               "voxel-deduplicated point counts on a padded per-axis grid (RoomFormer / HEAT)"),
]
