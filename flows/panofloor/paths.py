"""Transition paths: the path_planner plugin on every arc of a home's graph.

The planner gets the two end panoramas' predicted range and poses as context (for its
disocclusion term and the door-visibility test) and returns the poses along the transition; the
arc keeps the positions (`GraphArc.path`) and the planner's cost terms are kept per arc for the
evaluation. The same step runs the baseline planner (`path_baseline` slot) for comparison.

An arc whose planner found no path clear of walls and clutter (`cost["no_corridor"]`) stays in the
tour (it is still walkable, only closer to furniture than the margins ask) and is listed in the
graph's `unreachable` lines with the planner's measure of the narrowest corridor, so the export
shows it rather than hiding it.

An arc without a door (inside one room, or a bridge between parts of the tour: graph.py) goes
through a waypoint instead, handed to the planner as an opening of kind "waypoint" (no wall gap
is cut for it): the midpoint of the two nodes or, inside a room, the nearest point on their
perpendicular bisector that keeps `WAYPOINT_CLEARANCE` from the room's walls and clutter.

With `reverse` (default) each node pair is planned once: the way back is the same path reversed
(the built-in planners score a path and its reverse alike: the length, wall and clutter terms
exactly, the disocclusion of each half from the end panorama it starts from at viewpoints
mirrored to the nearest sample), which halves the planning and lets the video step encode the
way back from the same frames.
"""

from __future__ import annotations

import dataclasses
from dataclasses import field

import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from engine.artifacts import CameraPath, Floorplan, GraphNode, NavGraph, Opening, artifact
from engine.floorplans import valid_area

from engine.stages import PathPlanner
from flows.panofloor.artifacts import HomeDepth
from flows.panofloor.graph import HomeGraph

WAYPOINT_HALF_WIDTH = 0.4  # metres: half the width of a waypoint's opening (as wide as a door)
WAYPOINT_CLEARANCE = 0.45  # metres a room waypoint keeps from walls and clutter when it can


@artifact
class HomePaths:
    """The graph with its arcs' paths filled in, and one CameraPath per arc (same order)."""

    name: str
    graph: NavGraph | None = None
    paths: list[CameraPath] = field(default_factory=list)


def waypoint(a: GraphNode, b: GraphNode, floorplan: Floorplan) -> Opening:
    """The opening an arc without a door passes through (see the module's docstring)."""
    pa, pb = np.asarray(a.position, float)[:2], np.asarray(b.position, float)[:2]
    chord = pb - pa
    length = float(np.linalg.norm(chord))
    along = chord / length if length > 1e-9 else np.array([1.0, 0.0])
    across = np.array([-along[1], along[0]])
    centre = 0.5 * (pa + pb)
    rooms = [r for r in floorplan.rooms if int(r.room_id) == a.room_id and a.room_id == b.room_id]
    if rooms:
        room = Polygon(np.asarray(rooms[0].polygon, float))
        room = room if room.is_valid else room.buffer(0)
        blocked = unary_union([room.exterior] + [valid_area(c)
                                                for c in floorplan.clutter if len(c) >= 3])
        for off in np.arange(0.0, max(3.0, 0.5 * length), 0.1):
            cands = [centre + s * off * across for s in ((1,) if off == 0 else (1, -1))]
            ok = [c for c in cands if room.contains(Point(c)) and blocked.distance(Point(c)) >= WAYPOINT_CLEARANCE]
            if ok:
                centre = ok[0]
                break
    seg = np.stack([centre - WAYPOINT_HALF_WIDTH * across, centre + WAYPOINT_HALF_WIDTH * across])
    return Opening(seg, "waypoint", sorted({a.room_id, b.room_id}), [0.0, 2.1])


def reversed_path(path: CameraPath) -> CameraPath:
    """The same path driven the other way: poses in reverse order, headings turned by 180
    degrees; its cost is the forward path's (ends swapped), its planning time none."""
    flip = np.diag([-1.0, -1.0, 1.0])
    poses = []
    for T in reversed(path.poses):
        R = np.array(T, float)
        R[:3, :3] = R[:3, :3] @ flip
        poses.append(R)
    cost = {k: v for k, v in path.cost.items() if k != "time_s"}
    if "door_visible_source" in cost:
        cost["door_visible_source"] = path.cost.get("door_visible_target", 1.0)
        cost["door_visible_target"] = path.cost["door_visible_source"]
    cost["reversed"] = 1.0
    return CameraPath(poses, cost)


def plan_home(home: HomeGraph, depths: list[HomeDepth], planner: PathPlanner, ctx,
              params: dict | None = None) -> HomePaths:
    depth = depths[ctx.index]
    graph = home.graph
    nodes = {n.node_id: n for n in graph.nodes}
    arcs, paths = [], []
    planned: dict[tuple[int, int], CameraPath] = {}
    notes = list(graph.unreachable)
    reverse = bool((params or {}).get("reverse", True))
    for arc in graph.arcs:
        s, t = arc.source, arc.target
        if reverse and (t, s) in planned:
            path = reversed_path(planned[(t, s)])
        else:
            context = {"source_depth": depth.ranges[s], "source_pose": depth.poses[s],
                       "target_depth": depth.ranges[t], "target_pose": depth.poses[t]}
            via = graph.floorplan.openings[arc.door] if arc.door >= 0 else \
                waypoint(nodes[s], nodes[t], graph.floorplan)
            path = planner.plan(nodes[s], nodes[t], via, graph.floorplan, context)
            planned[(s, t)] = path
        paths.append(path)
        arcs.append(dataclasses.replace(arc, path=np.stack([T[:3, 3] for T in path.poses])))
        if path.cost.get("no_corridor"):
            notes.append(corridor_note(arc, path.cost))
    return HomePaths(home.name, dataclasses.replace(graph, arcs=arcs, unreachable=notes), paths)


def corridor_note(arc, cost: dict) -> str:
    """The line the tour lists for an arc without a clutter-free corridor."""
    via = f"door {arc.door}" if arc.door >= 0 else "no door"
    miss = max(-cost.get("corridor_slack", 0.0), 0.0)
    return (f"arc {arc.source} -> {arc.target} ({via}): kept, but no path clear of walls and "
            f"clutter: the widest corridor misses the safety margins by {miss:.2f} m "
            f"(free width {cost.get('corridor_width', 0.0):.2f} m at its narrowest); "
            f"{int(cost.get('clutter_hits', 0))} clutter and {int(cost.get('wall_hits', 0))} wall samples"
            + (f" (kept out of the clutter by passing up to {cost['wall_margin_used']:.2f} m from a wall)"
               if "wall_margin_used" in cost else ""))
