"""The `net` plugin's wall head (`wall_head`): one wall distance per panorama column.

The floor-boundary geometry of net_layout.py reads a column's wall distance D = h / tan(-lat)
to a fraction of a percent where the wall's foot is visible, but it is grossly wrong where it is
not: a foot hidden by furniture reads the furniture's front, a door column reads the next
room's wall, and a straight-wall fit can carry either along a whole wall (training homes: 18 %
of wall columns more than 10 % off). As in HorizonNet, a column is the natural unit of a room
layout: this head reads, per column, the depth network's features over the whole latitude range
together with the two geometric estimates (the column's own floor boundary and the fitted
walls) and predicts a correction to the fitted distance in log space. It is trained by
`doorway train walls` against the distance from the camera to its room's ground-truth outline
along each column (train_walls.py), so it learns where the geometry can be trusted and
where to move the wall (val homes: columns more than 10 % off 23 % -> 8 %).

Inputs, B x C x H x W at the depth network's working size: its refined features, its log
range, the normalised RGB and sin(latitude) (`head_inputs`), plus B x 2 x W geometric distances
(fitted, boundary; metres). Strided convolutions halve latitude four times, the rows are
averaged, and two circular 1-D convolutions along longitude give log D = log fitted + output
(initialised to zero: the untrained head returns the fitted walls). Every convolution wraps in
longitude, so a yaw of the camera rolls the output. Imported only once torch is known to exist.
"""

from __future__ import annotations

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

from engine.gravity_net import circular_pad_lon

DEFAULT_WALL_ARCH = {"channels": [32, 48, 64, 64], "feature_channels": 8}
GEOMETRY_CHANNELS = 2  # fitted walls, floor boundary


class WallHead(nn.Module):
    def __init__(self, channels=None, feature_channels: int = 8):
        super().__init__()
        channels = [int(c) for c in (channels or DEFAULT_WALL_ARCH["channels"])]
        self.arch = {"channels": channels, "feature_channels": int(feature_channels)}
        cin = int(feature_channels) + 1 + 3 + 1 + GEOMETRY_CHANNELS
        layers = []
        for c in channels:
            layers.append(nn.Sequential(nn.Conv2d(cin, c, 3, stride=(2, 1), padding=(1, 0)),
                                        nn.BatchNorm2d(c), nn.ReLU(inplace=True)))
            cin = c
        self.rows = nn.ModuleList(layers)
        self.column = nn.Conv1d(cin, cin, 5)
        self.out = nn.Conv1d(cin, 1, 3)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, inputs: torch.Tensor, geometry: torch.Tensor) -> torch.Tensor:
        """Log wall distance (log metres) per column, B x W, from `head_inputs` (B x C x H x W) and the
        geometric distances (B x 2 x W, metres, fitted first)."""
        log_geo = torch.log(geometry.clamp(min=0.05))
        x = torch.cat([inputs, (log_geo - 1.0)[:, :, None, :].expand(-1, -1, inputs.shape[2], -1)], 1)
        for layer in self.rows:
            x = layer(circular_pad_lon(x, 1))
        x = F.relu(self.column(F.pad(x.mean(dim=2), (2, 2), mode="circular")))
        correction = self.out(F.pad(x, (1, 1), mode="circular"))[:, 0]
        return log_geo[:, 0] + correction


def head_inputs(unet, rgb: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(the depth network's range B x H x W, the wall head's image inputs B x C x H x W) from
    one pass of the network over RGB in [0, 1] at its working size."""
    b, _, h, w = rgb.shape
    features = unet.features(rgb)
    log_range = unet.head(circular_pad_lon(features, 1)).clamp(-4.0, 4.0)
    lat = math.pi / 2 - (torch.arange(h, device=rgb.device, dtype=rgb.dtype) + 0.5) / h * math.pi
    sin_lat = torch.sin(lat)[None, None, :, None].expand(b, 1, h, w)
    return torch.exp(log_range[:, 0]), torch.cat([features, log_range, (rgb - 0.5) / 0.25, sin_lat], 1)
