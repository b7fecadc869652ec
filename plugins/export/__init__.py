"""Exporter plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class TourExportConfig:
    """The tour folder the WebXR viewer loads (docs/tour.md): tour.json (graph, floorplan in
    metres, file names), panos/node_<id>.jpg and node_<id>_stereo.jpg (top-bottom, left eye on
    top), videos/arc_<s>_<t>.mp4."""

    folder: str = "tour"
    """Sub-folder of the step's output folder the tour is written into."""
    start: int = ranged(-1, "[-1, inf)")
    """Node id the tour starts at (-1: the first reachable node)."""


SPECS: list = [
    PluginSpec("tour", "exporter", TourExportConfig, "plugins.export.tour.TourExporter",
               "Tour folder: tour.json + stereo/mono panoramas + transition videos"),
]
