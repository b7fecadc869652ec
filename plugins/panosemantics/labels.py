"""The model-free labellers: `none` (no labels) and `oracle` (the ground truth)."""

from __future__ import annotations

import numpy as np

from engine.artifacts import Panorama
from engine.errors import InputError
from engine.stages import PanoramaSemantics
from plugins.panosemantics import NoSemanticsConfig, OracleSemanticsConfig


class NoSemantics(PanoramaSemantics):
    Config = NoSemanticsConfig

    def labels(self, panorama: Panorama) -> None:
        return None


class OracleSemantics(PanoramaSemantics):
    Config = OracleSemanticsConfig

    def labels(self, panorama: Panorama) -> np.ndarray:
        if panorama.semantic is None:
            raise InputError(f"{panorama.name or 'panorama'}: pano_semantics 'oracle' needs the "
                             "panorama's ground-truth labels, which this source does not give; "
                             "use pano_semantics=net or none")
        return np.asarray(panorama.semantic, np.uint8)
