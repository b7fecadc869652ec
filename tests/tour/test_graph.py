"""The navigation graph: arcs both ways through two-room doors and inside rooms; bad doors,
rooms without nodes and links the floorplan lacks listed with their reason; every capture
position is a node."""

import numpy as np

from engine.artifacts import Floorplan, Opening, Room
from plugins.graph.door_graph import door_graph


def rooms(n):
    return [Room(np.array([[3 * i, 0], [3 * i + 3, 0], [3 * i + 3, 3], [3 * i, 3]], float), i, f"r{i}")
            for i in range(n)]


def door(x, ids):
    return Opening(np.array([[x, 1.0], [x, 2.0]]), "door", ids)


def centres(n):
    return [np.array([3 * i + 1.5, 1.5, 1.6]) for i in range(n)]


def test_a_door_between_two_rooms_links_their_nodes_both_ways():
    g = door_graph(Floorplan(rooms(3), [door(3, [0, 1]), door(6, [1, 2])]), centres(3), ["a", "b", "c"])
    assert sorted((a.source, a.target, a.door) for a in g.arcs) == [(0, 1, 0), (1, 0, 0), (1, 2, 1), (2, 1, 1)]
    assert [n.room_id for n in g.nodes] == [0, 1, 2] and g.unreachable == []


def test_bad_doors_are_listed_and_unlinked_rooms_are_bridged_by_their_closest_nodes():
    fp = Floorplan(rooms(4), [door(3, [0, 1]), door(6, [1]), door(9, [1, 2, 3]),
                              Opening(np.array([[0.0, 1.0], [0.0, 2.0]]), "window", [0])])
    g = door_graph(fp, centres(4), list("abcd"))
    assert {(a.source, a.target, a.door) for a in g.arcs} == {
        (0, 1, 0), (1, 0, 0), (1, 2, -1), (2, 1, -1), (2, 3, -1), (3, 2, -1)}
    text = " | ".join(g.unreachable)
    assert "door 1: connects rooms [1]" in text and "door 2: connects rooms [1, 2, 3]" in text
    assert "nodes 1 and 2 (rooms 1 and 2): no door of the floorplan joins" in text
    assert "nodes 2 and 3 (rooms 2 and 3)" in text and "(3.00 m apart)" in text
    assert [n.node_id for n in g.nodes] == [0, 1, 2, 3]


def test_without_bridges_what_no_door_reaches_is_left_out_and_listed():
    fp = Floorplan(rooms(3), [door(3, [0, 1])])
    g = door_graph(fp, centres(3), list("abc"), bridges=False)
    assert {(a.source, a.target) for a in g.arcs} == {(0, 1), (1, 0)}
    assert "room 2 (r2), node 2: not reachable from the start node 0" in " | ".join(g.unreachable)
    assert [n.node_id for n in g.nodes] == [0, 1]


def test_nodes_of_one_room_are_linked_directly_and_a_door_links_its_nearest_pair():
    fp = Floorplan(rooms(2), [door(3, [0, 1])])
    pos = [np.array([0.5, 1.5, 1.6]), np.array([1.5, 1.5, 1.6]), np.array([2.5, 1.5, 1.6]),
           np.array([4.5, 1.5, 1.6])]
    g = door_graph(fp, pos, list("abcd"), room_links=1)
    pairs = {(a.source, a.target): a.door for a in g.arcs}
    # room 0: the spanning tree 0-1-2 (each node's nearest is on it); the door: node 2 (nearest) to 3
    assert pairs == {(0, 1): -1, (1, 0): -1, (1, 2): -1, (2, 1): -1, (2, 3): 0, (3, 2): 0}
    assert g.unreachable == []
    everyone = door_graph(fp, pos, list("abcd"), room_links=2)
    assert {(a.source, a.target) for a in everyone.arcs} >= {(0, 2), (2, 0)}


def test_a_capture_in_clutter_or_outside_every_room_is_still_a_reachable_node():
    clutter = [np.array([[4.0, 1.0], [5.0, 1.0], [5.0, 2.0], [4.0, 2.0]])]
    pos = centres(2) + [np.array([20.0, 20.0, 1.6])]
    g = door_graph(Floorplan(rooms(2), [door(3, [0, 1])], clutter), pos, ["a", "b", "c"])
    assert [n.node_id for n in g.nodes] == [0, 1, 2]
    assert [n.room_id for n in g.nodes] == [0, 1, -1]
    text = " | ".join(g.unreachable)
    assert "clutter" not in text
    assert "node 2 (c): outside every room of the floorplan" in text
    assert "nodes 1 and 2 (rooms 1 and -1)" in text
    assert {(a.source, a.target) for a in g.arcs} == {(0, 1), (1, 0), (1, 2), (2, 1)}


def test_reachable_nodes_counts_what_the_arcs_connect_to_the_start():
    from engine.artifacts import GraphArc, GraphNode, NavGraph
    from flows.panofloor.tour_eval import reachable_nodes

    nodes = [GraphNode(i, np.zeros(3), 0) for i in range(4)]
    arcs = [GraphArc(0, 1, -1), GraphArc(1, 0, -1), GraphArc(2, 3, -1)]
    assert reachable_nodes(NavGraph(nodes, arcs)) == 2
    assert reachable_nodes(NavGraph(nodes, arcs + [GraphArc(1, 2, 0)])) == 4
    assert reachable_nodes(NavGraph([], [])) == 0
