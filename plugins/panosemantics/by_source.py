"""The `by_source` labeller: the panofloor flow's default, picking the labeller by what the scene
source provides, as pano_depth `by_source` does: `generated` (`net`, the labeller trained on
generated homes) for the panoramas of a generated home (a ground-truth range and the renderer's
labels), `with_depth` (`none`) for other panoramas with a ground-truth range (Structured3D),
`photos` (`net`, its door labels placing doors) for photographs alone; without torch the
defaults are `none` for generated homes and `layout` for photographs. Logged
per panorama kind; `pano_semantics=NAME` skips the choice. A plugin is built when the first
panorama of its kind arrives, so a source without generated homes never needs torch.
"""

from __future__ import annotations

import logging

from engine.artifacts import Panorama
from engine.errors import ConfigError
from engine.stages import PanoramaSemantics
from engine.models import torch_installed
from plugins.panosemantics import BySourceSemanticsConfig

log = logging.getLogger(__name__)
KINDS = {"photos": "photographs without ground-truth range",
         "generated": "generated panoramas (ground-truth range and labels)",
         "with_depth": "panoramas with ground-truth range"}


class BySourceSemantics(PanoramaSemantics):
    Config = BySourceSemanticsConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        self._plugins: dict[str, PanoramaSemantics] = {}
        self._logged: set[str] = set()

    def choose(self, panorama: Panorama) -> PanoramaSemantics:
        from engine.registry import registry

        c = self.config
        key = "photos" if panorama.depth is None else \
            "generated" if panorama.semantic is not None else "with_depth"
        name, settings = getattr(c, key), getattr(c, f"{key}_settings")
        if key not in self._plugins:  # one per kind: two kinds may name a plugin with other settings
            try:
                self._plugins[key] = registry().build("pano_semantics", name, dict(settings))
            except ConfigError as err:  # e.g. `net` without torch: name the setting that chose it
                instead = "layout for doors and windows read off the photographs" if key == "photos" \
                    else "none for openings from the density map alone"
                raise ConfigError(f"{err} (chosen by pano_semantics.{key}={name}; set "
                                  f"pano_semantics.{key}={instead}, no torch needed)") from err
        if key not in self._logged:
            self._logged.add(key)
            log.info("pano_semantics by_source: %s -> %s", KINDS[key], name)
            if key in ("photos", "generated") and name != "net" and not torch_installed():
                log.warning("pano_semantics by_source: torch is not installed, so %s get `%s` "
                            "labels; with torch (pip install 'doorway[torch]') the default is "
                            "`net`, whose windows and doors score higher (docs/panofloor.md)",
                            {"photos": "photographs", "generated": "generated homes"}[key], name)
        return self._plugins[key]

    def places_doors_for(self, panorama: Panorama) -> bool:
        photo = panorama.depth is None and self.config.photos_doors
        return photo or self.choose(panorama).places_doors_for(panorama)

    def labels(self, panorama: Panorama):
        return self.choose(panorama).labels(panorama)

    def labels_with_range(self, panorama: Panorama, range_map):
        return self.choose(panorama).labels_with_range(panorama, range_map)
