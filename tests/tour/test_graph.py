"""The door graph: arcs both ways through two-room doors; bad doors, nodes in clutter and
unreachable rooms listed with their reason while the rest is kept."""

import numpy as np

from engine.artifacts import Floorplan, Opening, Room
from flows.panofloor.graph import door_graph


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


def test_bad_doors_and_unreachable_rooms_are_listed_and_the_rest_exported():
    fp = Floorplan(rooms(4), [door(3, [0, 1]), door(6, [1]), door(9, [1, 2, 3]),
                              Opening(np.array([[0.0, 1.0], [0.0, 2.0]]), "window", [0])])
    g = door_graph(fp, centres(4), list("abcd"))
    assert {(a.source, a.target) for a in g.arcs} == {(0, 1), (1, 0)}
    text = " | ".join(g.unreachable)
    assert "door 1: connects rooms [1]" in text and "door 2: connects rooms [1, 2, 3]" in text
    assert "room 2 (r2), node 2: not reachable from the start node 0" in text
    assert "room 3 (r3), node 3" in text
    assert [n.node_id for n in g.nodes] == [0, 1]


def test_a_node_inside_clutter_or_outside_every_room_is_left_out_with_its_reason():
    clutter = [np.array([[4.0, 1.0], [5.0, 1.0], [5.0, 2.0], [4.0, 2.0]])]
    pos = centres(2) + [np.array([20.0, 20.0, 1.6])]
    g = door_graph(Floorplan(rooms(2), [door(3, [0, 1])], clutter), pos, ["a", "b", "c"])
    text = " | ".join(g.unreachable)
    assert "node 1 (b): inside clutter" in text and "node 2 (c): outside every room" in text
    assert "room 1 (r1): no capture node in it" in text
    assert g.arcs == [] and [n.node_id for n in g.nodes] == [0]
