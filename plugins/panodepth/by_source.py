"""The `by_source` panoramic depth plugin: the panofloor flow's default, which picks the depth
plugin by what the scene source provides. Panoramas that carry a ground-truth range (the
synthetic homes, Structured3D) go to `with_depth` (`oracle`: the ground truth through its error
model); photographs alone (ZInD, a capture) go to `photos` (`layout`: the real-photo route, no
learned weights). The choice is made per home, logged, and both names are settings:
`pano_depth.photos=net`, or name a plugin outright (`pano_depth=net`) to skip the choice.
"""

from __future__ import annotations

import logging

from engine.artifacts import Panorama
from engine.stages import PanoramaDepthEstimator
from plugins.panodepth import BySourceDepthConfig

log = logging.getLogger(__name__)


class BySourceDepth(PanoramaDepthEstimator):
    Config = BySourceDepthConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        self._plugins: dict[str, PanoramaDepthEstimator] = {}

    def choose(self, panoramas: list[Panorama]) -> tuple[str, PanoramaDepthEstimator]:
        """(the plugin's name, the plugin) for a home's panoramas."""
        from engine.registry import registry

        c = self.config
        photos = any(p.depth is None for p in panoramas)
        name, settings = (c.photos, c.photos_settings) if photos else \
            (c.with_depth, c.with_depth_settings)
        if name not in self._plugins:
            self._plugins[name] = registry().build("pano_depth", name, dict(settings))
        return name, self._plugins[name]

    def estimate(self, panorama: Panorama):
        return self.choose([panorama])[1].estimate(panorama)

    def estimate_for_map(self, panorama: Panorama):
        return self.choose([panorama])[1].estimate_for_map(panorama)

    def estimate_with_outline(self, panorama: Panorama):
        return self.choose([panorama])[1].estimate_with_outline(panorama)

    def estimate_home(self, panoramas: list[Panorama]) -> list[tuple]:
        name, plugin = self.choose(panoramas)
        kind = "photographs without ground-truth range" if name == self.config.photos else \
            "panoramas with ground-truth range"
        log.info("pano_depth by_source: %d %s -> %s", len(panoramas), kind, name)
        return plugin.estimate_home(panoramas)
