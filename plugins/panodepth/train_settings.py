"""Settings of the `net` plugin's two trainers (light: no torch). `doorway train depth` trains the
depth network (train_depth.py), `doorway train walls` its wall head (train_walls.py); the data
settings (which homes) are the training flow's (flows/train/data.py), composed beside these by
conf/train/depth.yaml and conf/train/walls.yaml."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from engine.errors import ConfigError
from engine.ranges import ranged


@dataclass
class DepthTrainConfig:
    """The `net` depth network trained on the homes with the seed's loss (Sec. 4.1, Eq. 1:
    BerHu - 0.5 SSIM + density-map term); writes OUT/net.pt and its card OUT/net.json."""

    out: Optional[str] = None
    """Output folder (net.pt, net.json); null = outputs/train/depth (in a sweep: each job's
    folder). Use it as `pano_depth=net pano_depth.weights=OUT/net.pt`."""
    seed: int = ranged(0, "[0, inf)")
    """Seed of the initialisation, the random views and the batches."""
    steps: int = ranged(1000, "[1, inf)")
    """Optimiser steps."""
    batch: int = ranged(8, "[1, inf)")
    """Panoramas per step."""
    lr: float = ranged(2e-3, "(0, inf)")
    """Initial learning rate of Adam (cosine decay to 2 % of it)."""
    width: int = ranged(128, "[32, inf)")
    """Working width (height = width / 2), a multiple of 32."""
    views_per_room: int = ranged(2, "[0, inf)")
    """Extra panoramas rendered at random free positions in every room of every home."""
    render_width: int = ranged(0, "[0, inf)")
    """Width of those renders before resizing (0: twice `width`)."""
    threads: int = ranged(2, "[0, inf)")
    """torch CPU threads (0 counts as 1)."""
    ssim_weight: float = ranged(0.5, "[0, inf)")
    """Weight of -SSIM in the loss (the seed: 0.5)."""
    density_weight: float = ranged(1.0, "[0, inf)")
    """Weight of the density-map term (the seed: 1)."""
    density_size: int = ranged(64, "[1, inf)")
    """Density-map size of that term (pixels)."""
    time_limit: float = ranged(0.0, "[0, inf)")
    """Stop training after this many MINUTES (0: none); the card says at which step."""
    stop_after: int = ranged(0, "[0, inf)")
    """End after N steps while the learning-rate schedule still spans `steps` (replays a run that
    `time_limit` cut at step N; 0: run all steps)."""
    log_every: int = ranged(25, "[1, inf)")
    """Log the loss every N steps."""
    init: Optional[str] = None
    """Start from these weights (a net.pt) instead of a fresh network, e.g. to continue a
    CPU-limited run; the card records the file's SHA-256."""

    def __post_init__(self):  # checked when the settings are composed, before any data loads
        if self.width < 32 or self.width % 32:
            raise ConfigError(f"width={self.width}: must be a positive multiple of 32")


@dataclass
class WallsTrainConfig:
    """The `net` plugin's wall head (`pano_depth.wall_head`, net_walls_model.py) trained on the
    homes: its inputs computed by the plugin as at inference (the frozen depth network's features
    and the floor-boundary fit), its target the distance to the ground-truth room's outline along
    each working column; smooth L1 on log distance. Writes OUT/walls.pt and OUT/walls.json."""

    out: Optional[str] = None
    """Output folder (walls.pt, walls.json); null = outputs/train/walls (in a sweep: each job's
    folder). Use it as `pano_depth.wall_head=true pano_depth.wall_weights=OUT/walls.pt`."""
    seed: int = ranged(0, "[0, inf)")
    """Seed of the initialisation, the random views and the batches."""
    steps: int = ranged(5000, "[1, inf)")
    """Optimiser steps."""
    batch: int = ranged(16, "[1, inf)")
    """Panoramas per step."""
    lr: float = ranged(2e-3, "(0, inf)")
    """Initial learning rate of Adam (cosine decay to 2 % of it)."""
    depth_weights: Optional[str] = None
    """The depth network whose features the head reads (null: the shipped net.pt)."""
    views_per_room: int = ranged(6, "[0, inf)")
    """Extra panoramas rendered at random free positions in every room of every home."""
    render_width: int = ranged(512, "[2, inf)")
    """Width of those renders."""
    threads: int = ranged(2, "[0, inf)")
    """torch CPU threads (0 counts as 1)."""
    log_every: int = ranged(250, "[1, inf)")
    """Log the loss every N steps."""
