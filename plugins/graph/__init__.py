"""Graph-builder plugins (stage `graph_builder`): specs here (light imports only),
implementations in submodules."""

from dataclasses import dataclass

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class DoorGraphConfig:
    """Capture panoramas as nodes, arcs through doors, inside rooms, and bridges where the
    floorplan leaves parts of the walk apart (plugins/graph/door_graph.py)."""

    room_tolerance: float = ranged(0.3, "[0, inf)")
    """Metres: a node outside every room joins the nearest room within this distance."""
    room_links: int = ranged(2, "[0, inf)")
    """Inside a room, each node is also linked to this many nearest nodes of the same room (on
    top of their minimum spanning tree)."""
    bridges: bool = True
    """Join parts of the tour no door connects by their closest node pair (each listed as a
    note); false: leave out what the start node cannot reach."""


SPECS = [
    PluginSpec("door_graph", "graph_builder", DoorGraphConfig, "plugins.graph.door_graph.DoorGraph",
               "capture panoramas as nodes, linked through doors, inside rooms and by bridges"),
]
