"""Paths around clutter: the corridor start finds the way round furniture, and an arc with no
clutter-free corridor says so (with the corridor's measured width) and the tour lists it."""

import numpy as np
import pytest

from engine.artifacts import Floorplan, GraphArc, NavGraph
from engine.testing import samples
from flows.panofloor.artifacts import HomeDepth
from flows.panofloor.graph import HomeGraph
from flows.panofloor.paths import plan_home
from plugins.path import HermiteAnnealingConfig, StraightConfig
from plugins.path.corridor import FreeSpace
from plugins.path.hermite import HermiteAnnealingPlanner, chain, hermite
from plugins.path.scoring import PathScorer
from plugins.path.straight import StraightPlanner

FAST = dict(disocclusion_views=0, maxfun=150, retry_maxfun=100, time_budget_s=30.0)


def room_with_sofa(y_low: float):
    """Rooms [0,3]x[0,3] and [3,6]x[0,3], door x = 3, y in [1, 2]; a sofa x in [1.7, 2.1] from
    y = y_low up to the top wall stands between node 0 (1.5, 1.5) and the door: the only way
    round is the gap of width y_low along the bottom wall."""
    g = samples.nav_graph()
    sofa = np.array([[1.7, y_low], [2.1, y_low], [2.1, 3.0], [1.7, 3.0]])
    fp = Floorplan(g.floorplan.rooms, g.floorplan.openings, [sofa])
    return fp, g


def plan(fp, g, **kw):
    return HermiteAnnealingPlanner(HermiteAnnealingConfig(**{**FAST, **kw})).plan(
        g.nodes[0], g.nodes[1], fp.openings[0], fp, {})


def test_the_path_goes_round_the_sofa_through_the_gap_below_it():
    fp, g = room_with_sofa(0.9)  # gap 0.9 m: 0.3 m from the wall + 0.15 m from the sofa fit
    planner = StraightPlanner(StraightConfig(disocclusion_views=0))
    straight = planner.plan(g.nodes[0], g.nodes[1], fp.openings[0], fp, {})
    path = plan(fp, g)
    assert straight.cost["clutter_hits"] > 0
    assert path.cost["clutter_hits"] == 0 and path.cost["wall_hits"] == 0 and path.cost["crosses_wall"] == 0
    assert "no_corridor" not in path.cost
    xyz = np.stack([T[:3, 3] for T in path.poses])
    between = (xyz[:, 0] > 1.7) & (xyz[:, 0] < 2.1)
    assert between.any() and xyz[between, 1].max() < 0.9 - 0.15 + 1e-6  # under the sofa, not through it
    np.testing.assert_allclose(xyz[0], g.nodes[0].position, atol=1e-9)
    np.testing.assert_allclose(xyz[-1], g.nodes[1].position, atol=1e-9)


def test_a_gap_narrower_than_the_margins_is_reported_with_its_width():
    fp, g = room_with_sofa(0.35)  # 0.35 m < 0.3 m (wall) + 0.15 m (clutter): no clean corridor
    path = plan(fp, g)
    assert path.cost["no_corridor"] == 1.0
    assert path.cost["clutter_hits"] + path.cost["wall_hits"] > 0
    # widest corridor: the 0.35 m gap; at its best point it misses the margins by 0.05 m
    assert path.cost["corridor_width"] == pytest.approx(0.35, abs=0.06)
    assert path.cost["corridor_slack"] == pytest.approx(-0.05, abs=0.04)


def test_without_a_clean_corridor_the_path_keeps_out_of_the_sofa_and_nearer_the_wall():
    fp, g = room_with_sofa(0.35)  # room for the 0.15 m sofa margin plus a 0.1 m wall margin only
    path = plan(fp, g)
    assert path.cost["no_corridor"] == 1.0  # still flagged: the 0.3 m wall margin is not kept
    assert path.cost["clutter_hits"] == 0 and path.cost["crosses_wall"] == 0
    assert path.cost["wall_hits"] > 0 and path.cost["wall_margin_used"] < 0.3
    assert path.cost["min_wall_clearance"] >= path.cost["wall_margin_used"] - 0.05
    xyz = np.stack([T[:3, 3] for T in path.poses])
    between = (xyz[:, 0] > 1.7) & (xyz[:, 0] < 2.1)
    assert between.any() and xyz[between, 1].max() < 0.35  # under the sofa, not through it


def test_the_tour_lists_an_arc_without_a_clean_corridor():
    fp, g = room_with_sofa(0.35)
    graph = NavGraph(g.nodes, [GraphArc(0, 1, 0), GraphArc(1, 0, 0)], fp)
    depth = HomeDepth("h", ranges=[None, None], poses=[np.eye(4), np.eye(4)], panoramas=["p0", "p1"])

    class Ctx:
        index = 0

    planner = HermiteAnnealingPlanner(HermiteAnnealingConfig(**FAST))
    planner_plan = planner.plan

    def no_depth(source, target, door, floorplan, context):  # no panoramas in this test
        return planner_plan(source, target, door, floorplan, {})

    planner.plan = no_depth
    out = plan_home(HomeGraph("h", graph), [depth], planner, Ctx())
    assert len(out.graph.arcs) == 2  # kept: walkable, only closer to the sofa than the margins
    notes = [u for u in out.graph.unreachable if u.startswith("arc ")]
    assert len(notes) == 2 and "no path clear of walls and clutter" in notes[0]
    assert "free width 0.3" in notes[0] or "free width 0.4" in notes[0]


def test_free_space_cells_agree_with_the_cost_terms():
    fp, g = room_with_sofa(0.9)
    scorer = PathScorer(HermiteAnnealingConfig(**FAST), fp, {})
    free = FreeSpace(scorer, fp, np.array([[1.5, 1.5], [3.0, 1.5], [4.5, 1.5]]))
    rows, cols = np.nonzero(np.ones(free.shape, bool))
    xy = free.to_xy(np.column_stack([rows, cols]))
    inside = (xy[:, 0] > 0) & (xy[:, 0] < 6) & (xy[:, 1] > 0) & (xy[:, 1] < 3)
    counted = (scorer.wall_distances(xy) < 0.3) | np.array(
        [scorer.clutter_hits(p[None]) > 0 for p in xy])
    np.testing.assert_array_equal(free.free.ravel()[inside], ~counted[inside])
    assert not free.free.ravel()[~inside & ((xy[:, 0] < -0.2) | (xy[:, 1] < -0.2))].any()


def test_a_catmull_rom_chain_is_c1_and_passes_through_its_points():
    pts = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0], [3.0, 1.0]])
    segs = chain(pts)
    for s0, s1 in zip(segs, segs[1:], strict=False):
        np.testing.assert_allclose(s0[1], s1[0]) and np.testing.assert_allclose(s0[3], s1[2])
    ends = [hermite(*s, np.array([0.0, 1.0])) for s in segs]
    np.testing.assert_allclose(np.concatenate([e[:1] for e in ends] + [ends[-1][1:]]), pts, atol=1e-12)
