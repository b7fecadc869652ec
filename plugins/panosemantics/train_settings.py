"""Settings of `doorway train semantics`, the `net` labeller's trainer (train.py; light: no
torch). The data settings (which homes) are the training flow's (flows/train/data.py), composed
beside these by conf/train/semantics.yaml."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from engine.errors import ConfigError
from engine.ranges import ranged


@dataclass
class SemanticsTrainConfig:
    """The `net` labeller (door / window / other per pixel) trained on the homes' rendered
    labels with a class-weighted cross-entropy; writes OUT/semantics.pt and OUT/semantics.json."""

    out: Optional[str] = None
    """Output folder (semantics.pt, semantics.json); null = outputs/train/semantics (in a sweep:
    each job's folder). Use it as `pano_semantics=net pano_semantics.weights=OUT/semantics.pt`."""
    seed: int = ranged(0, "[0, inf)")
    """Seed of the initialisation, the random views and the batches."""
    steps: int = ranged(2000, "[1, inf)")
    """Optimiser steps."""
    batch: int = ranged(8, "[1, inf)")
    """Panoramas per step."""
    lr: float = ranged(2e-3, "(0, inf)")
    """Initial learning rate of Adam (cosine decay to 2 % of it)."""
    width: int = ranged(128, "[32, inf)")
    """Working width (height = width / 2), a multiple of 32."""
    class_weights: list[float] = ranged([1.0, 3.0, 3.0], "[0, inf)")
    """Cross-entropy weights of the classes other, door, window (doors and windows cover 0.6 %
    and 2.2 % of the training pixels)."""
    views_per_room: int = ranged(2, "[0, inf)")
    """Extra panoramas rendered at random free positions in every room of every home."""
    render_width: int = ranged(512, "[2, inf)")
    """Width of those renders."""
    threads: int = ranged(2, "[0, inf)")
    """torch CPU threads (0 counts as 1)."""
    log_every: int = ranged(50, "[1, inf)")
    """Log the loss every N steps."""

    def __post_init__(self):  # checked when the settings are composed, before any data loads
        if self.width < 32 or self.width % 32:
            raise ConfigError(f"width={self.width}: must be a positive multiple of 32")
        if len(self.class_weights) != 3:
            raise ConfigError(f"class_weights={list(self.class_weights)}: give three weights "
                              "[other, door, window]")
