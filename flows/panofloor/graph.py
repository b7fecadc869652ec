"""Step: the navigation graph of each home (PanoFloor Sec. 5.1), built by the `graph_builder`
stage (default `door_graph`, plugins/graph/door_graph.py) on the predicted floorplan or, with
`panofloor.tour.floorplan=reference`, the ground truth."""

from __future__ import annotations

import numpy as np

from engine.artifacts import NavGraph, artifact
from engine.errors import InputError
from engine.stages import GraphBuilder
from flows.panofloor.artifacts import HomeDepth, HomeFloorplan


@artifact
class HomeGraph:
    name: str
    graph: NavGraph | None = None


def graph_home(home: HomeFloorplan, depths: list[HomeDepth], builder: GraphBuilder, params: dict,
               ctx) -> HomeGraph:
    """Step: the navigation graph of one home, on the predicted floorplan or (`floorplan:
    reference`) the ground truth."""
    depth = depths[ctx.index]
    which = params["floorplan"]  # TourSettings.floorplan, given by flows.panofloor.build
    floorplan = home.reference if which == "reference" else home.floorplan
    if floorplan is None:
        raise InputError(f"home '{home.name}': no {which} floorplan for the tour")
    positions = [np.asarray(T, float)[:3, 3] for T in depth.poses]
    return HomeGraph(home.name, builder.build(floorplan, positions, list(depth.panoramas)))
