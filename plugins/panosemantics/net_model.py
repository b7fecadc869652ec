"""The `net` semantics network: the gravity-aware U-Net of engine/gravity_net.py (shared with the
`net` depth plugin: k x 1 then 1 x k convolutions, circular in longitude, the latitude as an input
channel, column and row context at the bottleneck) with a per-pixel class head instead of the
range head. Doors and windows are tall, vertical structures whose extent
along longitude is what the floorplan needs, which is what those features are shaped for.

Input: RGB in [0, 1], B x 3 x H x W (W = 2H); output: class logits B x len(CLASSES) x H x W.
Imported only once torch is known to exist.
"""

from __future__ import annotations

import torch
import torch.nn as nn

from engine.gravity_net import GravityUNet, circular_pad_lon

CLASSES = ("other", "door", "window")  # output channels; engine.artifacts.SEM names
DEFAULT_ARCH = {"channels": [16, 24, 32, 48], "kernels": [3, 3, 5, 5]}


class GravitySegNet(GravityUNet):
    def __init__(self, channels=None, kernels=None, classes: int = len(CLASSES)):
        super().__init__(channels, kernels)
        refine = self.head.in_channels
        self.head = nn.Conv2d(refine, int(classes), (3, 3), padding=(1, 0))
        self.arch = {"channels": self.arch["channels"], "kernels": self.arch["kernels"],
                     "classes": int(classes)}

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        return self.head(circular_pad_lon(self.features(rgb), 1))
