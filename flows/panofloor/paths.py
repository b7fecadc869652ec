"""Transition paths: the path_planner plugin on every arc of a home's graph.

The planner gets the two end panoramas' predicted range and poses as context (for its
disocclusion term and the door-visibility test) and returns the poses along the transition; the
arc keeps the positions (`GraphArc.path`) and the planner's cost terms are kept per arc for the
evaluation. The same step runs the baseline planner (`path_baseline` slot) for comparison.

An arc whose planner found no path clear of walls and clutter (`cost["no_corridor"]`) stays in the
tour (it is still walkable, only closer to furniture than the margins ask) and is listed in the
graph's `unreachable` lines with the planner's measure of the narrowest corridor, so the export
shows it rather than hiding it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import field

import numpy as np

from engine.artifacts import CameraPath, NavGraph, artifact
from engine.errors import DoorwayError
from engine.stages import PathPlanner
from flows.panofloor.artifacts import HomeDepth
from flows.panofloor.graph import HomeGraph


@artifact
class HomePaths:
    """The graph with its arcs' paths filled in, and one CameraPath per arc (same order)."""

    name: str
    graph: NavGraph | None = None
    paths: list[CameraPath] = field(default_factory=list)
    error: str = ""


def plan_home(home: HomeGraph, depths: list[HomeDepth], planner: PathPlanner, ctx) -> HomePaths:
    depth = depths[ctx.index]
    if home.error:
        return HomePaths(home.name, error=home.error)
    graph = home.graph
    nodes = {n.node_id: n for n in graph.nodes}
    arcs, paths = [], []
    notes = list(graph.unreachable)
    try:
        for arc in graph.arcs:
            s, t = arc.source, arc.target
            context = {"source_depth": depth.ranges[s], "source_pose": depth.poses[s],
                       "target_depth": depth.ranges[t], "target_pose": depth.poses[t]}
            path = planner.plan(nodes[s], nodes[t], graph.floorplan.openings[arc.door],
                                graph.floorplan, context)
            paths.append(path)
            arcs.append(dataclasses.replace(arc, path=np.stack([T[:3, 3] for T in path.poses])))
            if path.cost.get("no_corridor"):
                notes.append(corridor_note(arc, path.cost))
    except DoorwayError as err:
        return HomePaths(home.name, error=str(err))
    return HomePaths(home.name, dataclasses.replace(graph, arcs=arcs, unreachable=notes), paths)


def corridor_note(arc, cost: dict) -> str:
    """The line the tour lists for an arc without a clutter-free corridor."""
    return (f"arc {arc.source} -> {arc.target} (door {arc.door}): kept, but no path clear of walls and "
            f"clutter: the widest corridor misses the safety margins by {max(-cost.get('corridor_slack', 0.0), 0.0):.2f} m "
            f"(free width {cost.get('corridor_width', 0.0):.2f} m at its narrowest); "
            f"{int(cost.get('clutter_hits', 0))} clutter and {int(cost.get('wall_hits', 0))} wall samples"
            + (f" (kept out of the clutter by passing up to {cost['wall_margin_used']:.2f} m from a wall)"
               if "wall_margin_used" in cost else ""))
