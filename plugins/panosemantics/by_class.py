"""The `by_class` labeller: door labels from one labeller and window labels from another, so
each class comes from the labeller that finds it best (for photographs: doors from `layout`,
which reads the next room's wall foot through the opening, windows from `net`). A pixel both
label is a door. Doors are placed from the labels when the door labeller places them
(`places_doors_for`). Both are built with it, so a labeller that cannot be built (`net`
without torch) stops whatever builds this one, with the setting that named it.
"""

from __future__ import annotations

import numpy as np

from engine.artifacts import SEM, Panorama
from engine.errors import ConfigError
from engine.stages import PanoramaSemantics
from plugins.panosemantics import ByClassSemanticsConfig


class ByClassSemantics(PanoramaSemantics):
    Config = ByClassSemanticsConfig

    def __init__(self, config=None, **fields):
        from engine.registry import registry

        super().__init__(config, **fields)
        self._plugins: dict[str, PanoramaSemantics] = {}
        for kind in ("doors", "windows"):
            name, settings = getattr(self.config, kind), getattr(self.config, f"{kind}_settings")
            try:
                self._plugins[kind] = registry().build("pano_semantics", name, dict(settings))
            except ConfigError as err:  # e.g. `net` without torch: name the setting that chose it
                raise ConfigError(f"{err} (chosen by pano_semantics {kind}={name})") from err

    def labeller(self, kind: str) -> PanoramaSemantics:
        """The labeller of `kind` (doors | windows)."""
        return self._plugins[kind]

    def places_doors_for(self, panorama: Panorama) -> bool:
        return self.labeller("doors").places_doors_for(panorama)

    def labels(self, panorama: Panorama):
        return combined(self.labeller("doors").labels(panorama),
                        self.labeller("windows").labels(panorama))

    def labels_with_range(self, panorama: Panorama, range_map):
        return combined(self.labeller("doors").labels_with_range(panorama, range_map),
                        self.labeller("windows").labels_with_range(panorama, range_map))


def combined(doors: np.ndarray | None, windows: np.ndarray | None) -> np.ndarray | None:
    """`door` where the first labels say door, else `window` where the second say window, else
    `none` (None when neither labeller gives labels)."""
    if doors is None and windows is None:
        return None
    shape = (doors if doors is not None else windows).shape
    out = np.full(shape, SEM["none"], np.uint8)
    if windows is not None:
        out[windows == SEM["window"]] = SEM["window"]
    if doors is not None:
        out[doors == SEM["door"]] = SEM["door"]
    return out
