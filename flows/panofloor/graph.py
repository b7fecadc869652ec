"""The door-based navigation graph (PanoFloor Sec. 5.1).

Nodes are the capture panoramas (position, the room containing it). Each door that connects
exactly two distinct rooms of the floorplan links every node of one room with every node of the
other, both ways; between two nodes the door with the shortest source -> door -> target detour
is kept (one arc, one video per ordered pair). What cannot be part of the tour is listed in
`NavGraph.unreachable` with its reason and left out, the rest is still exported:
a door that connects one room or three, a node outside every room or inside clutter, a room with
no node, and everything not connected (networkx) to the start node (the lowest id of the largest
connected group).
"""

from __future__ import annotations

import networkx as nx
import numpy as np
from shapely.geometry import Point, Polygon

from engine.artifacts import Floorplan, GraphArc, GraphNode, NavGraph, artifact
from flows.panofloor.artifacts import HomeDepth, HomeFloorplan


@artifact
class HomeGraph:
    name: str
    graph: NavGraph | None = None
    error: str = ""


def room_of(floorplan: Floorplan, xy: np.ndarray, tolerance: float) -> int | None:
    """Id of the room containing `xy`, else of the nearest room within `tolerance` metres."""
    best, best_d = None, tolerance
    for room in floorplan.rooms:
        poly = Polygon(np.asarray(room.polygon, float))
        d = poly.distance(Point(xy))
        if d == 0.0:
            return int(room.room_id)
        if d <= best_d:
            best, best_d = int(room.room_id), d
    return best


def in_clutter(floorplan: Floorplan, xy: np.ndarray) -> bool:
    return any(len(c) >= 3 and Polygon(np.asarray(c, float)).buffer(0).contains(Point(xy))
               for c in floorplan.clutter)


def door_graph(floorplan: Floorplan, positions: list[np.ndarray], names: list[str],
               room_tolerance: float = 0.3) -> NavGraph:
    unreachable: list[str] = []
    labels = {int(r.room_id): r.label for r in floorplan.rooms}
    nodes: list[GraphNode] = []
    for i, (pos, name) in enumerate(zip(positions, names)):
        pos = np.asarray(pos, float).reshape(3)
        room = room_of(floorplan, pos[:2], room_tolerance)
        if room is None:
            unreachable.append(f"node {i} ({name}): outside every room of the floorplan")
        elif in_clutter(floorplan, pos[:2]):
            unreachable.append(f"node {i} ({name}): inside clutter, no path can start there")
        else:
            nodes.append(GraphNode(i, pos, room, name))
    by_room: dict[int, list[GraphNode]] = {}
    for n in nodes:
        by_room.setdefault(n.room_id, []).append(n)
    best: dict[tuple[int, int], tuple[float, int]] = {}
    for k, door in enumerate(floorplan.openings):
        if door.kind != "door":
            continue
        rooms = sorted(set(int(r) for r in door.rooms))
        if len(rooms) != 2 or any(r not in labels for r in rooms):
            unreachable.append(f"door {k}: connects rooms {rooms}; a door must connect exactly two "
                               "distinct rooms of the floorplan")
            continue
        centre = np.asarray(door.segment, float).mean(0)
        for a, b in (rooms, rooms[::-1]):
            for s in by_room.get(a, []):
                for t in by_room.get(b, []):
                    detour = float(np.linalg.norm(s.position[:2] - centre)
                                   + np.linalg.norm(t.position[:2] - centre))
                    if (s.node_id, t.node_id) not in best or detour < best[(s.node_id, t.node_id)][0]:
                        best[(s.node_id, t.node_id)] = (detour, k)
    arcs = [GraphArc(s, t, k) for (s, t), (_, k) in sorted(best.items())]
    for rid, label in labels.items():
        if rid not in by_room:
            unreachable.append(f"room {rid} ({label}): no capture node in it")
    g = nx.DiGraph()
    g.add_nodes_from(n.node_id for n in nodes)
    g.add_edges_from((a.source, a.target) for a in arcs)
    groups = sorted(nx.weakly_connected_components(g), key=lambda c: (-len(c), min(c))) if nodes else []
    keep = groups[0] if groups else set()
    start = min(keep) if keep else -1
    for n in nodes:
        if n.node_id not in keep:
            unreachable.append(f"room {n.room_id} ({labels.get(n.room_id, '?')}), node {n.node_id}: "
                               f"not reachable from the start node {start} through any door")
    return NavGraph([n for n in nodes if n.node_id in keep],
                    [a for a in arcs if a.source in keep and a.target in keep], floorplan, unreachable)


def graph_home(home: HomeFloorplan, depths: list[HomeDepth], params: dict, ctx) -> HomeGraph:
    """Step: the navigation graph of one home, on the predicted floorplan or (`floorplan:
    reference`) the ground truth."""
    depth = depths[ctx.index]
    if home.error or depth.error:
        return HomeGraph(home.name, error=home.error or depth.error)
    which = params.get("floorplan", "predicted")
    floorplan = home.reference if which == "reference" else home.floorplan
    if floorplan is None:
        return HomeGraph(home.name, error=f"home '{home.name}': no {which} floorplan for the tour")
    positions = [np.asarray(T, float)[:3, 3] for T in depth.poses]
    graph = door_graph(floorplan, positions, list(depth.panoramas), float(params.get("room_tolerance", 0.3)))
    return HomeGraph(home.name, graph)
