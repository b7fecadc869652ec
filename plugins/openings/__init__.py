"""Openings-placer plugins (stage `openings`): specs here (light imports only), implementations
in submodules."""

from dataclasses import dataclass

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class LabelledOpeningsConfig:
    """Windows from labelled panoramas placed on the floorplan's walls, the segmenter's doors
    confirmed by the door labels (or, with `doors_from_labels`, doors placed from them):
    plugins/openings/labelled.py."""

    min_columns: int = ranged(3, "[1, inf)")
    """Narrowest window run, in columns of a 512-wide panorama."""
    snap_tolerance: float = ranged(0.5, "[0, inf)")
    """Metres from a floorplan edge a window run's points may lie."""
    min_length: float = ranged(0.3, "[0, inf)")
    """Metres, shortest window."""
    merge_gap: float = ranged(0.1, "[0, inf)")
    """Metres between two panoramas' windows on one edge that still merge."""
    door_radius: float = ranged(0.3, "(0, inf)")
    """Metres around a door's segment its labelled pixels are counted in."""
    door_min_pixels: int = ranged(10, "[0, inf)")
    """Door pixels (at a 512-wide panorama) that confirm a door."""
    door_keep_connected: bool = True
    """Keep unconfirmed doors a capture room needs to stay reachable."""
    doors_from_labels: bool = False
    """Also place doors from the labelled door pixels (steps 5-7 of the module's docstring)."""
    door_gap: float = ranged(0.9, "[0, inf)")
    """Metres: door pixels along an edge closer than this are one door (jamb to jamb)."""
    door_min_length: float = ranged(0.6, "[0, inf)")
    """Metres, narrowest door placed from labels."""
    door_max_length: float = ranged(2.2, "(0, inf)")
    """Metres, widest door placed from labels."""
    door_merge: float = ranged(0.6, "[0, inf)")
    """Metres between midpoints: a labelled door replaces the segmenter's door."""


SPECS = [
    PluginSpec("labelled", "openings", LabelledOpeningsConfig,
               "plugins.openings.labelled.LabelledOpenings",
               "windows from labelled panoramas on the floorplan's walls; doors confirmed or placed"),
]
