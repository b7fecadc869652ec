"""render plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class RaycastConfig:
    """CPU ray casting with open3d's RaycastingScene (Embree). Pinhole depth is z-depth, panorama
    depth is range; normals are world-frame unit vectors facing the camera; misses have depth 0,
    semantic/space 0 and mask True."""

    shadows: bool = False
    """Cast shadow rays towards every point light (one extra ray cast per light)."""
    vertex_color_lighting: bool = False
    """Also light vertex-coloured meshes (PLY/OBJ, TSDF extracts); off because captured colours
    already contain the lighting."""
    light_radius: float = ranged(2.5, "(0, inf)")
    """Point-light falloff radius in metres: intensity / (1 + (d / radius)^2)."""
    background: list[float] = ranged([0.0, 0.0, 0.0], "[0, 1]")
    """RGB of pixels whose ray hits nothing."""
    cache_size: int = ranged(8, "[1, inf)")
    """How many scenes keep their Embree structures and texture atlas between calls."""
    max_texels: int = ranged(1_200_000, "[1, inf)")
    """Upper bound on the baked texels of one material (coarser texels beyond it)."""
    threads: int = ranged(0, "[0, inf)")
    """Ray-casting threads (0: all cores)."""


SPECS: list = [
    PluginSpec(
        name="raycast",
        stage="renderer",
        config=RaycastConfig,
        target="plugins.render.raycast.RaycastRenderer",
        description="CPU ray casting (open3d/Embree) with procedural textures and lighting",
        test_overrides={},
    ),
]
