"""Path planners on constructed floorplans: ends at the nodes, clutter and walls avoided where the
straight baseline hits them, C1 through the door, trimming near a door one view cannot see."""

import dataclasses

import numpy as np
import pytest

from engine import geometry
from engine.artifacts import Floorplan, GraphNode
from engine.testing import samples
from plugins.path import HermiteAnnealingConfig, StraightConfig
from plugins.path.hermite import HermiteAnnealingPlanner, hermite, hermite_length
from plugins.path.straight import StraightPlanner

FAST = dict(disocclusion_views=0, maxfun=150, time_budget_s=30.0)


def two_rooms(clutter=()):
    g = samples.nav_graph()  # rooms [0,3]x[0,3] and [3,6]x[0,3], door x=3, y in [1, 2]
    return Floorplan(g.floorplan.rooms, g.floorplan.openings, [np.asarray(c, float) for c in clutter]), g


def positions(path):
    return np.stack([T[:3, 3] for T in path.poses])


def test_hermite_length_matches_a_straight_segment_and_a_known_curve():
    p0, p1 = np.zeros(2), np.array([3.0, 4.0])
    assert hermite_length(p0, p1, p1 - p0, p1 - p0) == pytest.approx(5.0, rel=1e-9)
    # a curved arc: 8-point Gauss-Legendre against a dense polyline of the same curve
    ends = (np.array([1.0, 0.0]), np.array([0.0, 1.0]), np.array([0.0, 1.5]), np.array([-1.5, 0.0]))
    length = hermite_length(*ends)
    pts = hermite(*ends, np.linspace(0, 1, 2001))
    assert length == pytest.approx(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum(), rel=1e-4)


def test_optimised_path_avoids_clutter_the_straight_path_hits():
    box = [[1.9, 1.2], [2.4, 1.2], [2.4, 1.8], [1.9, 1.8]]  # on the line node0 -> door centre
    fp, g = two_rooms([box])
    planner = StraightPlanner(StraightConfig(disocclusion_views=0))
    straight = planner.plan(g.nodes[0], g.nodes[1], fp.openings[0], fp, {})
    opt = HermiteAnnealingPlanner(HermiteAnnealingConfig(**FAST)).plan(g.nodes[0], g.nodes[1], fp.openings[0], fp, {})
    assert straight.cost["clutter_hits"] > 0
    assert opt.cost["clutter_hits"] == 0 and opt.cost["crosses_wall"] == 0 and opt.cost["wall_hits"] == 0
    for path in (straight, opt):
        xyz = positions(path)
        np.testing.assert_allclose(xyz[0], g.nodes[0].position, atol=1e-9)
        np.testing.assert_allclose(xyz[-1], g.nodes[1].position, atol=1e-9)


def test_direct_interpolation_crosses_the_wall_and_the_optimised_path_does_not():
    fp, _ = two_rooms()
    a = GraphNode(0, np.array([1.5, 0.4, 1.6]), 0)
    b = GraphNode(1, np.array([4.5, 0.4, 1.6]), 1)  # the line y = 0.4 hits the wall below the door
    direct = StraightPlanner(StraightConfig(via_door=False, disocclusion_views=0)).plan(a, b, fp.openings[0], fp, {})
    opt = HermiteAnnealingPlanner(HermiteAnnealingConfig(**FAST)).plan(a, b, fp.openings[0], fp, {})
    assert direct.cost["crosses_wall"] == 1
    assert opt.cost["crosses_wall"] == 0 and opt.cost["min_wall_clearance"] >= 0.3


def test_the_path_is_smooth_through_the_door():
    fp, g = two_rooms()
    path = HermiteAnnealingPlanner(HermiteAnnealingConfig(**FAST)).plan(g.nodes[0], g.nodes[1], fp.openings[0], fp, {})
    xyz = positions(path)
    d = np.diff(xyz[:, :2], axis=0)
    heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    i = int(np.argmin(np.linalg.norm(xyz[:, :2] - [3.0, 1.5], axis=1)))
    # C1 at the door: the heading turns gradually (no kink) across the door sample
    assert abs(heading[min(i, len(heading) - 1)] - heading[max(i - 1, 0)]) < np.radians(10)


def test_same_seed_gives_the_same_path():
    fp, g = two_rooms()
    cfg = HermiteAnnealingConfig(**FAST, seed=4)
    a = HermiteAnnealingPlanner(cfg).plan(g.nodes[0], g.nodes[1], fp.openings[0], fp, {})
    b = HermiteAnnealingPlanner(cfg).plan(g.nodes[0], g.nodes[1], fp.openings[0], fp, {})
    np.testing.assert_array_equal(positions(a), positions(b))


def test_a_door_one_view_cannot_see_trims_the_transition_near_it():
    fp, g = two_rooms()
    pano = samples.panorama(32)
    blocked = np.full_like(pano.depth, 0.5)  # something 0.5 m away hides everything
    ctx = {"source_depth": blocked, "source_pose": geometry.yaw_pose(g.nodes[0].position),
           "target_depth": np.full_like(pano.depth, 8.0), "target_pose": geometry.yaw_pose(g.nodes[1].position)}
    path = StraightPlanner(StraightConfig(disocclusion_views=0)).plan(g.nodes[0], g.nodes[1], fp.openings[0], fp, ctx)
    xyz = positions(path)
    assert path.cost["door_visible_source"] == 0 and path.cost["door_visible_target"] == 1
    assert path.cost["trimmed"] > 0
    assert np.linalg.norm(xyz[:, :2] - [3.0, 1.5], axis=1).min() >= 0.6 - 1e-6
    np.testing.assert_allclose(xyz[0], g.nodes[0].position)
    np.testing.assert_allclose(xyz[-1], g.nodes[1].position)


def test_disocclusion_is_counted_from_the_end_panoramas():
    fp, g = two_rooms()
    pano = samples.panorama(32)
    ctx = {"source_depth": pano.depth, "source_pose": geometry.yaw_pose(g.nodes[0].position),
           "target_depth": pano.depth, "target_pose": geometry.yaw_pose(g.nodes[1].position)}
    path = StraightPlanner(StraightConfig(disocclusion_views=4, disocclusion_width=32)).plan(
        g.nodes[0], g.nodes[1], fp.openings[0], fp, ctx)
    assert 0.0 < path.cost["disocclusion"] < 1.0
    none = StraightPlanner(StraightConfig(disocclusion_views=0)).plan(g.nodes[0], g.nodes[1], fp.openings[0], fp, ctx)
    assert none.cost["disocclusion"] == 0.0


def test_an_arc_inside_one_room_goes_round_clutter_on_its_chord_through_a_waypoint():
    from flows.panofloor.paths import WAYPOINT_CLEARANCE, waypoint

    box = [[2.2, 2.2], [3.8, 2.2], [3.8, 3.8], [2.2, 3.8]]  # a table between the two nodes
    room = samples.nav_graph().floorplan.rooms[0]
    fp = Floorplan([dataclasses.replace(room, polygon=np.array([[0, 0], [6, 0], [6, 6], [0, 6]], float))],
                   [], [np.asarray(box, float)])
    a, b = GraphNode(0, np.array([1.0, 3.0, 1.6]), 0), GraphNode(1, np.array([5.0, 3.0, 1.6]), 0)
    via = waypoint(a, b, fp)
    centre = via.segment.mean(0)
    assert via.kind == "waypoint" and via.rooms == [0]
    assert centre[0] == pytest.approx(3.0) and abs(centre[1] - 3.0) >= 0.8 + WAYPOINT_CLEARANCE - 1e-9
    path = HermiteAnnealingPlanner(HermiteAnnealingConfig(**FAST)).plan(a, b, via, fp, {})
    assert path.cost["clutter_hits"] == 0 and path.cost["crosses_wall"] == 0
    np.testing.assert_allclose(positions(path)[[0, -1]], [a.position, b.position], atol=1e-9)


def test_the_way_back_is_the_same_path_reversed_and_scored_alike():
    from flows.panofloor.artifacts import HomeDepth
    from flows.panofloor.graph import HomeGraph
    from flows.panofloor.paths import plan_home
    from plugins.graph.door_graph import door_graph

    fp, g = two_rooms()
    graph = door_graph(fp, [n.position for n in g.nodes], ["a", "b"])
    depth = HomeDepth("h", ranges=[None, None], poses=[np.eye(4), np.eye(4)], panoramas=["a", "b"])

    class Ctx:
        index = 0

    planner = StraightPlanner(StraightConfig(disocclusion_views=0))
    out = plan_home(HomeGraph("h", graph), [depth], planner, Ctx(), {"reverse": True})
    (fwd, back), (arc0, arc1) = out.paths, out.graph.arcs
    assert (arc0.source, arc0.target, arc1.source, arc1.target) == (0, 1, 1, 0)
    np.testing.assert_allclose(arc1.path, arc0.path[::-1])
    # headings turn round: the camera looks where it goes
    d_back = positions(back)[1] - positions(back)[0]
    look = back.poses[0][:3, 0]
    assert np.dot(look[:2], d_back[:2]) > 0
    assert back.cost["reversed"] == 1 and back.cost["length"] == pytest.approx(fwd.cost["length"])
    independent = plan_home(HomeGraph("h", graph), [depth], planner, Ctx(), {"reverse": False})
    assert "reversed" not in independent.paths[1].cost
    np.testing.assert_allclose(independent.graph.arcs[1].path, arc1.path, atol=1e-9)  # straight: symmetric
