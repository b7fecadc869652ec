"""The `by_source` labeller: the panofloor flow's default, picking the labeller by what the scene
source provides, as pano_depth `by_source` does: `with_depth` (`none`) for panoramas that carry
a ground-truth range, `photos` (`layout`: doors and windows along the predicted walls) for
photographs alone. Logged per panorama kind; `pano_semantics=NAME` skips the choice.
"""

from __future__ import annotations

import logging

from engine.artifacts import Panorama
from engine.stages import PanoramaSemantics
from plugins.panosemantics import BySourceSemanticsConfig

log = logging.getLogger(__name__)


class BySourceSemantics(PanoramaSemantics):
    Config = BySourceSemanticsConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        self._plugins: dict[str, PanoramaSemantics] = {}
        self._logged: set[str] = set()

    def choose(self, panorama: Panorama) -> PanoramaSemantics:
        from engine.registry import registry

        c = self.config
        name, settings = (c.photos, c.photos_settings) if panorama.depth is None else \
            (c.with_depth, c.with_depth_settings)
        if name not in self._plugins:
            self._plugins[name] = registry().build("pano_semantics", name, dict(settings))
        if name not in self._logged:
            self._logged.add(name)
            log.info("pano_semantics by_source: %s -> %s", "photographs without ground-truth "
                     "range" if panorama.depth is None else "panoramas with ground-truth range", name)
        return self._plugins[name]

    def places_doors_for(self, panorama: Panorama) -> bool:
        return self.choose(panorama).places_doors_for(panorama)

    def labels(self, panorama: Panorama):
        return self.choose(panorama).labels(panorama)

    def labels_with_range(self, panorama: Panorama, range_map):
        return self.choose(panorama).labels_with_range(panorama, range_map)
