"""What one home carries through the panofloor flow, step by step.

Each per-home step returns its own small artifact (never the upstream arrays again, so the cache
stays lean). A home whose input is bad becomes an `engine.artifacts.ItemFailure` at the step that
found it, and later steps pass that on (the flow is built with item failures): the other homes of
the batch go on and the evaluation lists it as unavailable.
"""

from __future__ import annotations

from dataclasses import field
from typing import Any

import numpy as np

from engine.artifacts import DensityMap, Floorplan, artifact


@artifact
class HomeSpec:
    """One home of a batch: config overrides for the scene source (e.g. {"seed": 3})."""

    name: str
    overrides: dict[str, Any] = field(default_factory=dict)
    capture: str = ""
    """The capture it is part of ("": its own): the floors of one tour share their tour's, so
    `panofloor.tour.max_homes` gives a multi-floor home's tour every floor."""


@artifact
class HomeDepth:
    """Predicted range per panorama (metres, 0 invalid) with the poses, the ground truth range
    where the source has it, and the ground-truth floorplan (for evaluation)."""

    name: str
    ranges: list[np.ndarray] = field(default_factory=list)
    poses: list[np.ndarray] = field(default_factory=list)
    panoramas: list[str] = field(default_factory=list)
    gt_ranges: list[np.ndarray] = field(default_factory=list)
    gt_floorplan: Floorplan | None = None
    unmapped: list = field(default_factory=list)
    """Per panorama, None or HxW bool: pixels the density map and the openings step leave out
    (the plugin's `estimate_for_map`: another room seen through an opening)."""
    outlines: list = field(default_factory=list)
    """Per panorama, None or the Kx2 outline (world metres) of the room it stands in, from a
    plugin that estimates a room layout (`estimate_with_outline`); segmenters may use them."""

    def mapped_ranges(self) -> list[np.ndarray]:
        """The ranges with the `unmapped` pixels set to 0 (invalid): what is placed on the floor
        plan; the depth metrics score `ranges` itself."""
        masks = self.unmapped or [None] * len(self.ranges)
        return [r if m is None else np.where(m, 0.0, r).astype(np.float32)
                for r, m in zip(self.ranges, masks, strict=True)]


@artifact
class HomeDensity:
    """The full density map and the below-horizon (clutter) map, both on the same pixel grid."""

    name: str
    density: DensityMap | None = None
    below: DensityMap | None = None
    cameras_px: np.ndarray | None = None  # Nx2 (col, row) of the panorama centres
    reference: Floorplan | None = None  # ground truth (metres), when the source has it


@artifact
class HomeMap:
    """One density map of a home (e.g. the denoised one)."""

    name: str
    density: DensityMap | None = None


@artifact
class HomeClutter:
    """Clutter pixels (bool HxW on the density grid) and their outlines in metres."""

    name: str
    mask: np.ndarray | None = None
    polygons: list[np.ndarray] = field(default_factory=list)


@artifact
class HomeFloorplan:
    """The world-scaled floorplan (metres) with the grid it was segmented on."""

    name: str
    floorplan: Floorplan | None = None
    density: DensityMap | None = None
    reference: Floorplan | None = None


@artifact
class HomeLabels:
    """Per-panorama semantic labels (HxW uint8 SEM codes); empty when the labeller gives none."""

    name: str
    labels: list[np.ndarray] = field(default_factory=list)
    place_doors: bool = False
    """The labeller's door labels place doors (engine.stages.PanoramaSemantics.places_doors_for)."""
