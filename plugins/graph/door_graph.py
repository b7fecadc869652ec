"""The `door_graph` graph builder (PanoFloor Sec. 5.1): every capture panorama is a node,
linked through doors to the next rooms and directly to the panoramas of its own room.

Nodes are the capture panoramas (position, the room containing it, or the nearest room within
`room_tolerance`; a node farther from every room keeps room -1). A capture position is never
dropped: the camera stood there, so it is walkable (the panofloor flow's clutter step keeps every
capture position out of the clutter).

Arcs, both ways each (the door index is -1 for an arc that passes through no door):
- through a door that connects exactly two distinct rooms: the node pair (one node in each room)
  with the shortest source -> door -> target detour; between two nodes only the door with the
  shortest detour is kept;
- inside a room: its nodes' minimum spanning tree plus each node's `room_links` nearest nodes of
  the same room (a direct walk, no door);
- with `bridges` (default), groups still not connected (the floorplan missed a door, or a node
  lies outside every room) are joined by their closest node pairs (networkx's minimum spanning
  tree over the groups), each listed as a note: the capture was one walk through the home, so the
  floorplan, not the home, lacks that link. Without `bridges` what is not connected to the start
  node is left out and listed.

`NavGraph.unreachable` lists, one line each, what is left out or linked in a way the floorplan
does not support: a door that connects one room or three, a room with no node, a node outside
every room, a bridge (and, without bridges, every node not connected to the start node: the
lowest id of the largest group).
"""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np

from engine.artifacts import Floorplan, GraphArc, GraphNode, NavGraph
from engine.floorplans import room_distance, room_of
from engine.stages import GraphBuilder
from plugins.graph import DoorGraphConfig

NO_DOOR = -1  # GraphArc.door of an arc inside one room or across a bridge


class DoorGraph(GraphBuilder):
    """See this module's docstring and plugins.graph.DoorGraphConfig."""

    Config = DoorGraphConfig

    def build(self, floorplan: Floorplan, positions: list[np.ndarray], names: list[str]) -> NavGraph:
        c = self.config
        return door_graph(floorplan, positions, names, c.room_tolerance, c.room_links, c.bridges)


def room_arcs(nodes: list[GraphNode], links: int) -> list[tuple[int, int]]:
    """Unordered node pairs inside one room: the minimum spanning tree of their distances plus
    each node's `links` nearest."""
    if len(nodes) < 2:
        return []
    g = nx.Graph()
    for a, b in itertools.combinations(nodes, 2):
        g.add_edge(a.node_id, b.node_id, weight=float(np.linalg.norm(a.position[:2] - b.position[:2])))
    pairs = {tuple(sorted(e)) for e in nx.minimum_spanning_edges(g, data=False)}
    for n in nodes:
        near = sorted(g[n.node_id].items(), key=lambda kv: (kv[1]["weight"], kv[0]))[: max(0, links)]
        pairs |= {tuple(sorted((n.node_id, m))) for m, _ in near}
    return sorted(pairs)


def door_graph(floorplan: Floorplan, positions: list[np.ndarray], names: list[str],
               room_tolerance: float = 0.3, room_links: int = 2, bridges: bool = True) -> NavGraph:
    notes: list[str] = []
    labels = {int(r.room_id): r.label for r in floorplan.rooms}
    nodes = capture_nodes(floorplan, positions, names, room_tolerance, notes)
    by_room: dict[int, list[GraphNode]] = {}
    for n in nodes:
        if n.room_id >= 0:
            by_room.setdefault(n.room_id, []).append(n)
    pairs = door_pairs(floorplan, by_room, labels, notes)
    for members in by_room.values():
        for key in room_arcs(members, room_links):
            pairs.setdefault(key, NO_DOOR)
    for rid, label in labels.items():
        if rid not in by_room:
            notes.append(f"room {rid} ({label}): no capture node in it")
    g = nx.Graph()
    g.add_nodes_from(n.node_id for n in nodes)
    g.add_edges_from(pairs)
    keep = {n.node_id for n in nodes}
    if bridges:
        for s, t, d in group_bridges(g, {n.node_id: n for n in nodes}):
            pairs[(min(s, t), max(s, t))] = NO_DOOR
            rs, rt = nodes[s].room_id, nodes[t].room_id
            notes.append(f"nodes {s} and {t} (rooms {rs} and {rt}): no door of the floorplan joins "
                         f"their parts of the tour; linked directly ({d:.2f} m apart)")
    else:
        keep = start_group(g, nodes, labels, notes)
    arcs = []
    for (s, t), k in sorted(pairs.items()):
        if s in keep and t in keep:
            arcs += [GraphArc(s, t, k), GraphArc(t, s, k)]
    arcs.sort(key=lambda a: (a.source, a.target))
    return NavGraph([n for n in nodes if n.node_id in keep], arcs, floorplan, notes)


def capture_nodes(floorplan: Floorplan, positions: list[np.ndarray], names: list[str],
                  room_tolerance: float, notes: list[str]) -> list[GraphNode]:
    """One node per capture position, in the room containing it (or the nearest within
    `room_tolerance`); one outside every room keeps room -1 and a note."""
    nodes = []
    for i, (pos, name) in enumerate(zip(positions, names, strict=True)):
        pos = np.asarray(pos, float).reshape(3)
        room = room_of(floorplan, pos[:2], room_tolerance)
        if room is None:
            room = -1
            notes.append(f"node {i} ({name}): outside every room of the floorplan "
                         f"({room_distance(floorplan, pos[:2]):.2f} m from the nearest); kept, in no room")
        nodes.append(GraphNode(i, pos, room, name))
    return nodes


def door_pairs(floorplan: Floorplan, by_room: dict[int, list[GraphNode]], labels: dict[int, str],
               notes: list[str]) -> dict[tuple[int, int], int]:
    """Unordered node pair -> door index: for each door between two distinct rooms, the pair
    (one node in each room) with the shortest detour through it; between two nodes, the door
    with the shortest detour. A door that does not join two rooms gets a note."""
    best: dict[tuple[int, int], tuple[float, int]] = {}  # node pair -> (detour, door)
    for k, door in enumerate(floorplan.openings):
        if door.kind != "door":
            continue
        rooms = sorted(set(int(r) for r in door.rooms))
        if len(rooms) != 2 or any(r not in labels for r in rooms):
            notes.append(f"door {k}: connects rooms {rooms}; a door must connect exactly two "
                         "distinct rooms of the floorplan")
            continue
        centre = np.asarray(door.segment, float).mean(0)
        pairs = [(float(np.linalg.norm(s.position[:2] - centre) + np.linalg.norm(t.position[:2] - centre)),
                  s.node_id, t.node_id)
                 for s in by_room.get(rooms[0], []) for t in by_room.get(rooms[1], [])]
        if not pairs:
            continue
        detour, s, t = min(pairs)
        key = (min(s, t), max(s, t))
        if key not in best or detour < best[key][0]:
            best[key] = (detour, k)
    return {key: k for key, (_, k) in best.items()}


def start_group(g: nx.Graph, nodes: list[GraphNode], labels: dict[int, str],
                notes: list[str]) -> set[int]:
    """Without bridges: the largest connected group (ties: the lowest id), with a note for
    every node left out."""
    groups = sorted(nx.connected_components(g), key=lambda c: (-len(c), min(c))) if nodes else []
    keep = groups[0] if groups else set()
    start = min(keep) if keep else -1
    for n in nodes:
        if n.node_id not in keep:
            notes.append(f"room {n.room_id} ({labels.get(n.room_id, '?')}), node {n.node_id}: "
                         f"not reachable from the start node {start} through any door")
    return keep


def group_bridges(g: nx.Graph, nodes: dict[int, GraphNode]) -> list[tuple[int, int, float]]:
    """(s, t, metres) node pairs that join the connected groups of `g` into one: the minimum
    spanning tree of the groups, each pair of groups at their two closest nodes."""
    groups = sorted((sorted(c) for c in nx.connected_components(g)), key=lambda c: c[0])
    if len(groups) < 2:
        return []
    xy = {i: nodes[i].position[:2] for i in g.nodes}
    h = nx.Graph()
    for (i, a), (j, b) in itertools.combinations(enumerate(groups), 2):
        d, s, t = min((float(np.linalg.norm(xy[s] - xy[t])), s, t) for s in a for t in b)
        h.add_edge(i, j, weight=d, pair=(s, t))
    return sorted((*h[i][j]["pair"], h[i][j]["weight"]) for i, j in nx.minimum_spanning_edges(h, data=False))
