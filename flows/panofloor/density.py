"""Steps: the density maps of each home, by the `density_map` stage (default `roomformer`,
plugins/densitymap/roomformer.py: the RoomFormer/HEAT preprocessing), and the denoiser on them.

`panofloor.density.source: exact` replaces the full map's values by the map of the home's exact
range counted on the same grid (flows/panofloor/exact.py): the map a perfect denoiser would
return, the denoiser ablation's ceiling.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from engine.artifacts import DensityMap, succeeded
from engine.errors import InputError
from engine.settings import as_settings
from engine.stages import DensityMapper
from flows.panofloor.settings import DensitySettings


def build_density(home, mapper: DensityMapper, params):
    """Step: the full and below-horizon maps of one home (HomeDepth -> HomeDensity; `params`: the
    `panofloor.density` section)."""
    from flows.panofloor.artifacts import HomeDensity

    s = as_settings(params, DensitySettings)
    full, below = mapper.maps(home.mapped_ranges(), home.poses, name=home.name)
    if s.source == "exact":
        if not home.gt_ranges or home.gt_floorplan is None:
            raise InputError(f"{home.name}: panofloor.density.source=exact needs the ground-truth "
                             "range and floorplan, which this home does not have; use "
                             "source=predicted")
        full = exact_map(home, full, mapper, s.exact_drop_beyond)
    cams = np.array([T[:2, 3] for T in home.poses]) if home.poses else np.zeros((0, 2))
    return HomeDensity(home.name, full, below, full.to_pixels(cams), reference=home.gt_floorplan)


def exact_map(home, full: DensityMap, mapper: DensityMapper, drop_beyond: float) -> DensityMap:
    """`full` with its values replaced by the map of the home's exact range on its grid, what
    lies beyond the true walls dropped as `pano_depth.drop_beyond` drops it (flows/panofloor/
    exact.py): the map a perfect denoiser would return."""
    from flows.panofloor.exact import beyond_walls_dropped

    ranges = beyond_walls_dropped(home.gt_floorplan, home.gt_ranges, home.poses, drop_beyond)
    return replace(full, density=mapper.on_grid(ranges, home.poses, full))


def density_image(density: np.ndarray) -> np.ndarray:
    """uint8 image of a normalised map (value x 255, as RoomFormer stores density.png)."""
    return np.clip(np.rint(np.asarray(density) * 255.0), 0, 255).astype(np.uint8)


def record_densities(recorder, topic: str, homes) -> None:
    for h in succeeded(homes):
        if h.density is not None:
            recorder.log_image(f"{topic}/{h.name}/density", density_image(h.density.density))
            recorder.log_image(f"{topic}/{h.name}/below", density_image(h.below.density))


def denoise_home(home, denoiser):
    """Step: the denoiser plugin on one home's full map (HomeDensity -> HomeMap)."""
    from flows.panofloor.artifacts import HomeMap

    return HomeMap(home.name, denoiser.denoise(home.density))


def record_maps(recorder, topic: str, homes) -> None:
    for h in succeeded(homes):
        if h.density is not None:
            recorder.log_image(f"{topic}/{h.name}", density_image(h.density.density))
