"""render plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass
from typing import Any

from engine.ranges import plugin_settings, ranged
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


@dataclass
class CapturedViewsConfig:
    """Image-based rendering for captured scenes (plugins/render/captured_views.py): the `base`
    renderer's geometry coloured from the captured photographs that see each pixel (the capture
    stage keeps them: capture_a.views); a scene without photographs renders as with `base`. The
    defaults are a priori choices (a hand-held RGB-D sensor's depth noise), not tuned."""

    base: str = "raycast"
    """The renderer plugin that casts the geometry (depth, labels, the colour of unseen pixels)."""
    base_settings: dict[str, Any] = plugin_settings("renderer", "base")
    """Its settings (`+renderer.base_settings.threads=1`)."""
    nearest: int = ranged(4, "[1, inf)")
    """Photographs tried per rendered view, the closest first."""
    angle_weight: float = ranged(0.5, "[0, inf)")
    """Metres of camera distance one radian of viewing-direction difference counts for when
    ranking the photographs."""
    depth_tol: float = ranged(0.05, "[0, inf)")
    """A photograph sees a surface point when its depth there agrees within depth_tol (metres)
    + depth_tol_rel x the depth."""
    depth_tol_rel: float = ranged(0.03, "[0, 1]")
    """Relative part of that tolerance (sensor noise grows with depth)."""


SPECS: list = [
    PluginSpec(
        name="raycast",
        stage="renderer",
        config=RaycastConfig,
        target="plugins.render.raycast.RaycastRenderer",
        description="CPU ray casting (open3d/Embree) with procedural textures and lighting",
        test_overrides={},
    ),
    PluginSpec(
        name="captured_views",
        stage="renderer",
        config=CapturedViewsConfig,
        target="plugins.render.captured_views.CapturedViewsRenderer",
        description="image-based: a base renderer's geometry coloured from the captured photographs",
        test_overrides={},
    ),
]
