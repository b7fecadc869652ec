"""Plugins that exist only for engine tests (added to the registry in-process)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.artifacts import Frame, InpaintRequest
from engine.ranges import ranged
from engine.registry import PluginSpec
from engine.stages import DepthEstimator, Inpainter

CALLS = {"inpaint": 0}


@dataclass
class MeanFillConfig:
    level: float = ranged(0.5, "[0, 1]")
    """Grey level written into the mask."""


class MeanFill(Inpainter):
    Config = MeanFillConfig

    def inpaint(self, request: InpaintRequest) -> list[Frame]:
        CALLS["inpaint"] += 1
        out = []
        for _ in range(request.candidates):
            img = request.view.image.copy()
            img[request.view.mask] = self.config.level
            out.append(Frame(img, request.view.camera, request.view.pose, mask=request.view.mask))
        return out


@dataclass
class ConstDepthConfig:
    value: float = ranged(1.0, "(0, inf)")
    """Depth everywhere, metres."""


class ConstDepth(DepthEstimator):
    Config = ConstDepthConfig

    def estimate(self, frame: Frame) -> np.ndarray:
        return np.full(frame.image.shape[:2], self.config.value, np.float32)


SPECS = [
    PluginSpec("mean_fill_test", "inpainter", MeanFillConfig, "toyplugins.MeanFill", "test fill"),
    PluginSpec("const_test", "depth", ConstDepthConfig, "toyplugins.ConstDepth", "test depth"),
]


def register() -> None:
    from engine.registry import registry

    reg = registry()
    for spec in SPECS:
        if spec.name not in reg.specs[spec.stage]:
            reg.add(spec)
    reg.register_configs()
