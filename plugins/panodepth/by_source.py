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
        return self._choose(panoramas)[1:]

    def _choose(self, panoramas: list[Panorama]) -> tuple[str, str, PanoramaDepthEstimator]:
        """(the kind, photos or with_depth; the plugin's name; the plugin), one plugin per
        kind: both kinds may name one plugin with other settings."""
        from engine.registry import registry

        c = self.config
        key = "photos" if any(p.depth is None for p in panoramas) else "with_depth"
        name, settings = getattr(c, key), getattr(c, f"{key}_settings")
        if key not in self._plugins:
            self._plugins[key] = registry().build("pano_depth", name, dict(settings))
        return key, name, self._plugins[key]

    def estimate(self, panorama: Panorama):
        return self.choose([panorama])[1].estimate(panorama)

    def estimate_for_map(self, panorama: Panorama):
        return self.choose([panorama])[1].estimate_for_map(panorama)

    def estimate_with_outline(self, panorama: Panorama):
        return self.choose([panorama])[1].estimate_with_outline(panorama)

    def estimate_home(self, panoramas: list[Panorama]) -> list[tuple]:
        key, name, plugin = self._choose(panoramas)
        kind = "photographs without ground-truth range" if key == "photos" else \
            "panoramas with ground-truth range"
        log.info("pano_depth by_source: %d %s -> %s", len(panoramas), kind, name)
        return plugin.estimate_home(panoramas)
