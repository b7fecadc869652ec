"""PanoFloor Sec. 5.1: a source -> door -> target path of two cubic Hermite segments.

Both segments share the door point and the door tangent vector, so the path is C1 there by
construction. The free parameters are the tangent direction and magnitude at the source, at the
door (direction within a cone around the door normal) and at the target; scipy's dual_annealing
minimises Eq. 9 over them, seeded, within `maxfun` evaluations and a wall-clock budget. The two
segments are optimised jointly (the seed optimises one after the other; jointly costs the same and
lets the door tangent serve both halves). Local search is off: the clutter and wall terms count
samples, so the cost is piecewise constant and gradients say nothing.

Feasibility (plugins/path/corridor.py): the search also starts from the two Hermite segments
fitted (least squares) to the shortest corridor through free space (inside the rooms, clear of
the wall and clutter margins), not only from the straight chords; most arcs that used to graze
furniture were ones where the straight start lies on the wrong side of it. A path that still
touches an obstacle after the budget is repaired by following the corridor with a C1 chain of
Hermite segments through its corners (Catmull-Rom tangents, the door point and tangent shared);
when even the corridor is blocked (`no_corridor` = 1), the cost reports by how much its widest
corridor misses the margins (`corridor_slack`, metres) and the free-space width at its narrowest
point (`corridor_width`), and the flow lists the arc.
"""

from __future__ import annotations

import dataclasses
import time
from types import SimpleNamespace

import numpy as np
import shapely
from scipy.optimize import dual_annealing, least_squares

from shapely.geometry import LineString

from engine.artifacts import CameraPath, Floorplan, GraphNode, Opening
from engine.stages import PathPlanner
from plugins.path import HermiteAnnealingConfig
from plugins.path.corridor import FreeSpace, waypoints
from plugins.path.scoring import PathScorer, door_centre, door_normal, finish, node_xyz, sample_count

GAUSS_T, GAUSS_W = np.polynomial.legendre.leggauss(8)
GAUSS_T, GAUSS_W = 0.5 * (GAUSS_T + 1.0), 0.5 * GAUSS_W


def hermite(p0, p1, m0, m1, t: np.ndarray) -> np.ndarray:
    """Points of the cubic Hermite segment at parameters t (Nx dims)."""
    t = np.asarray(t, float)[:, None]
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * p0 + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * p1
            + (t3 - t2) * m1)


def hermite_speed(p0, p1, m0, m1, t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, float)[:, None]
    d = ((6 * t * t - 6 * t) * p0 + (3 * t * t - 4 * t + 1) * m0 + (-6 * t * t + 6 * t) * p1
         + (3 * t * t - 2 * t) * m1)
    return np.linalg.norm(d, axis=1)


def hermite_length(p0, p1, m0, m1) -> float:
    """Arc length by 8-point Gauss-Legendre quadrature of |H'(t)|."""
    return float(np.dot(GAUSS_W, hermite_speed(p0, p1, m0, m1, GAUSS_T)))


def chain(points: np.ndarray, m_first: np.ndarray | None = None,
          m_last: np.ndarray | None = None) -> list[tuple]:
    """C1 chain of Hermite segments through `points` (Catmull-Rom tangents; the end tangents may
    be given): a list of (p0, p1, m0, m1)."""
    p = np.asarray(points, float)
    m = np.zeros_like(p)
    m[1:-1] = 0.5 * (p[2:] - p[:-2])
    m[0] = p[1] - p[0] if m_first is None else m_first
    m[-1] = p[-1] - p[-2] if m_last is None else m_last
    return [(p[i], p[i + 1], m[i], m[i + 1]) for i in range(len(p) - 1)]


def sample_chain(segments: list[tuple], per_metre: float) -> np.ndarray:
    """Samples of a chain, about `per_metre` per metre of each segment's chord (16 at least overall)."""
    total = sum(float(np.linalg.norm(s[1] - s[0])) for s in segments)
    n_total = sample_count(total, per_metre)
    out = [segments[0][0][None]]
    for s in segments:
        k = max(2, int(np.ceil(n_total * float(np.linalg.norm(s[1] - s[0])) / max(total, 1e-9))) + 1)
        out.append(hermite(*s, np.linspace(0, 1, k))[1:])
    return np.concatenate(out)


class _OutOfTime(Exception):
    """Raised inside the cost to stop dual_annealing at the time budget."""


def unit(angle: float) -> np.ndarray:
    return np.array([np.cos(angle), np.sin(angle)])


class HermiteAnnealingPlanner(PathPlanner):
    """See plugins.path.HermiteAnnealingConfig."""

    Config = HermiteAnnealingConfig

    def plan(self, source: GraphNode, target: GraphNode, door: Opening, floorplan: Floorplan,
             context: dict[str, np.ndarray]) -> CameraPath:
        c = self.config
        a, b = node_xyz(source), node_xyz(target)
        d2 = door_centre(door)
        z_door = 0.5 * (a[2] + b[2])
        chord1, chord2 = float(np.linalg.norm(d2 - a[:2])), float(np.linalg.norm(b[:2] - d2))
        chord = max(0.5 * (chord1 + chord2), 1e-3)
        normal = door_normal(door, a)
        base = float(np.arctan2(normal[1], normal[0]))
        cone = np.radians(c.door_cone_deg)
        n1 = sample_count(chord1, c.samples_per_metre)
        n2 = sample_count(chord2, c.samples_per_metre)
        t1, t2 = np.linspace(0, 1, n1), np.linspace(0, 1, n2)
        scorer = PathScorer(c, floorplan, context)

        def curves(x):
            m_src = unit(x[0]) * x[1] * max(chord1, 1e-3)
            m_door = unit(base + x[2]) * x[3] * chord
            m_tgt = unit(x[4]) * x[5] * max(chord2, 1e-3)
            return (a[:2], d2, m_src, m_door), (d2, b[:2], m_door, m_tgt)

        def lift(xy: np.ndarray, z0: float, z1: float) -> np.ndarray:
            s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
            f = s / s[-1] if s[-1] > 0 else np.linspace(0, 1, len(xy))
            return np.column_stack([xy, z0 + (z1 - z0) * f])

        def halves(x):
            s1, s2 = curves(x)
            return lift(hermite(*s1, t1), a[2], z_door), lift(hermite(*s2, t2), z_door, b[2])

        evals = [0]
        search_budget = 0.95 * c.time_budget_s  # the rest: repair, corridor measure, report
        searching = [False]  # the starting candidates are always scored, whatever the time
        best = {"f": np.inf, "x": None}
        start = time.perf_counter()

        def cost(x) -> float:
            if searching[0] and best["x"] is not None and time.perf_counter() - start > search_budget:
                raise _OutOfTime
            evals[0] += 1
            s1, s2 = curves(x)
            first, second = halves(x)
            xy = np.concatenate([first[:, :2], second[1:, :2]])
            length = hermite_length(*s1) + hermite_length(*s2)
            walls = np.count_nonzero(scorer.wall_distances(xy[1:-1]) < c.wall_safety)
            f = (c.w_length * length + c.w_disocclusion * scorer.disocclusion(first, second)
                 + c.w_clutter * scorer.clutter_hits(xy[1:-1]) + c.w_wall * walls)
            if f < best["f"]:
                best.update(f=f, x=np.array(x, float))
            return f

        dir1 = float(np.arctan2(*(d2 - a[:2])[::-1]))
        dir2 = float(np.arctan2(*(b[:2] - d2)[::-1]))
        x0 = np.array([dir1, 1.0, 0.0, 1.0, dir2, 1.0])
        bounds = [(dir1 - np.pi, dir1 + np.pi), (0.05, c.max_tangent), (-cone, cone),
                  (0.05, c.max_tangent), (dir2 - np.pi, dir2 + np.pi), (0.05, c.max_tangent)]
        hit = min(c.w_clutter, c.w_wall)
        free = self._free_space(scorer, floorplan, np.stack([a[:2], d2, b[:2]]))
        room1, room2 = free.room(source.room_id), free.room(target.room_id)
        route1, cross1 = free.shortest(a[:2], d2, room1)
        route2, cross2 = free.shortest(d2, b[:2], room2)
        x_fit = fit_to_route(curves, route1, route2, t1, t2, x0, bounds)
        cost(x0)  # the straight start and the corridor's fit are always candidates
        f_fit = cost(x_fit)
        start_x = x_fit if f_fit <= best["f"] else x0
        out_of_time, repaired = False, 0
        searching[0] = True
        try:
            dual_annealing(cost, bounds, x0=start_x, seed=int(c.seed), maxiter=int(c.maxiter),
                           maxfun=int(c.maxfun), no_local_search=True)
        except _OutOfTime:
            out_of_time = True
        first, second = halves(best["x"])
        f_best = best["f"]
        if f_best >= hit:
            # still touching clutter or a wall: follow the corridor with more Hermite segments
            rep = self._repair(route1, route2, a, b, z_door, scorer, lift)
            if rep is not None and rep[2] < f_best:
                first, second, f_best = rep
                repaired = 1
        if f_best >= hit and c.retry_maxfun > 0 and not out_of_time:
            # a second, longer search from the best two-segment path so far
            try:
                dual_annealing(cost, bounds, x0=best["x"], seed=int(c.seed) + 1, maxiter=int(c.maxiter),
                               maxfun=int(c.retry_maxfun), no_local_search=True)
            except _OutOfTime:
                out_of_time = True
            if best["f"] < f_best:
                first, second = halves(best["x"])
                f_best, repaired = best["f"], 0
        wall_margin = None
        if f_best >= hit:
            # no path keeps both margins: keep out of the furniture, nearer a wall if need be
            alt = self._clear_of_clutter(scorer, floorplan, a, b, d2, z_door, lift, source, target)
            if alt is not None:
                first, second, wall_margin = alt
                repaired = 1
        extra = {"total": float(f_best), "evaluations": float(evals[0]),
                 "out_of_time": float(out_of_time), "repaired": float(repaired),
                 "corridor_blocked_cells": float(cross1 + cross2)}
        if wall_margin is not None:
            extra["wall_margin_used"] = float(wall_margin)  # < wall_safety: kept out of clutter
        if f_best >= hit:
            # no clean path: say how far the widest corridor is from clearing the margins
            extra["no_corridor"] = 1.0
            extra["corridor_slack"] = float(min(free.best_slack(a[:2], d2, room1),
                                                free.best_slack(d2, b[:2], room2)))
            extra["corridor_width"] = float(min(free.narrowest_width(a[:2], d2, room1),
                                                free.narrowest_width(d2, b[:2], room2)))
        extra["time_s"] = float(time.perf_counter() - start)
        return finish(c, scorer, door, context, first, second, extra)

    def _free_space(self, scorer, floorplan, points_xy) -> FreeSpace:
        """The floorplan's free-space grid, built once for all arcs of one floorplan object (the
        same config: a planner's config does not change)."""
        cache = self.__dict__.setdefault("_free_cache", [])  # [(floorplan, FreeSpace)], newest last
        for fp, free in cache:
            if fp is floorplan and np.all((points_xy >= free.origin) & (points_xy <= free.far)):
                return free
        free = FreeSpace(scorer, floorplan, points_xy)
        cache[:] = cache[-3:] + [(floorplan, free)]  # a few homes (the flow may plan two at once)
        return free

    def _clear_of_clutter(self, scorer, floorplan, a, b, d2, z_door, lift, source, target):
        """When no path keeps both the wall and the clutter margin: a corridor path that keeps the
        clutter margin and comes closer to the walls than `wall_safety` (never through one), with
        the wall margin at 2/3, 1/3, then 1/6 of its value. A camera passing through furniture is
        worse than one passing near a wall, and Eq. 9 weighs a clutter sample like a wall-margin
        sample (w_c = w_w), so the annealer alone may pick the furniture. Returns (first, second,
        wall margin used) or None; the arc stays flagged `no_corridor`."""
        c = self.config
        for factor in (2 / 3, 1 / 3, 1 / 6):
            margin = float(c.wall_safety) * factor
            narrower = SimpleNamespace(config=dataclasses.replace(c, wall_safety=margin), walls=scorer.walls,
                                       clutter=scorer.clutter, wall_distances=scorer.wall_distances)
            free = FreeSpace(narrower, floorplan, np.stack([a[:2], d2, b[:2]]))
            route1, cross1 = free.shortest(a[:2], d2, free.room(source.room_id))
            route2, cross2 = free.shortest(d2, b[:2], free.room(target.room_id))
            if cross1 + cross2:
                continue
            rep = self._repair(route1, route2, a, b, z_door, scorer, lift)
            if rep is None:
                continue
            quality = scorer.report(rep[0], rep[1])
            if quality["clutter_hits"] == 0 and quality["crosses_wall"] == 0:
                return rep[0], rep[1], margin
        return None

    def _repair(self, route1, route2, a, b, z_door, scorer, lift):
        """(first, second, cost) of a C1 Hermite chain along the corridor's corners (both halves
        share the door point and tangent), the first that clears every obstacle as the corner
        tolerance shrinks, else the best; None without corners to follow."""
        c = self.config
        best = None
        for tol in (0.1, 0.05, 0.025):
            w1, w2 = waypoints(route1, tol), waypoints(route2, tol)
            if len(w1) + len(w2) <= 4:  # both straight: nothing beyond the two-segment model
                continue
            door_tangent = 0.5 * ((w1[-1] - w1[-2]) + (w2[1] - w2[0]))
            seg1 = chain(w1, m_last=door_tangent)
            seg2 = chain(w2, m_first=door_tangent)
            first = lift(sample_chain(seg1, c.samples_per_metre), a[2], z_door)
            second = lift(sample_chain(seg2, c.samples_per_metre), z_door, b[2])
            xy = np.concatenate([first[:, :2], second[1:, :2]])
            length = sum(hermite_length(*s) for s in seg1 + seg2)
            walls = np.count_nonzero(scorer.wall_distances(xy[1:-1]) < c.wall_safety)
            f = (c.w_length * length + c.w_disocclusion * scorer.disocclusion(first, second)
                 + c.w_clutter * scorer.clutter_hits(xy[1:-1]) + c.w_wall * walls)
            if best is None or f < best[2]:
                best = (first, second, f)
            if f < min(c.w_clutter, c.w_wall):
                break
        return best


def fit_to_route(curves, route1, route2, t1, t2, x0, bounds) -> np.ndarray:
    """The six tangent parameters whose two Hermite segments lie closest (least squares of the
    samples' distances, both ways) to the corridor's two halves."""
    lines = [LineString(route1), LineString(route2)]
    probes = [shapely.points(route[:: max(1, len(route) // 12)]) for route in (route1, route2)]
    lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    # a start whose directions follow each route's first and last steps (a quarter of the way)
    x_start = np.array(x0, float)
    for route, i_dir in ((route1, 0), (route2, 4)):
        j = max(1, len(route) // 4)
        v = route[j] - route[0]
        if np.linalg.norm(v) > 1e-6:
            x_start[i_dir] = _wrap_into(float(np.arctan2(v[1], v[0])), bounds[i_dir])
    x_start = np.clip(x_start, lo, hi)

    def residual(x):
        out = []
        for seg, t, line, probe in zip(curves(x), (t1, t2), lines, probes, strict=True):
            pts = hermite(*seg, t)
            out.append(shapely.distance(line, shapely.points(pts)))
            out.append(shapely.distance(LineString(pts), probe))
        return np.concatenate(out)

    try:
        return least_squares(residual, x_start, bounds=(lo, hi), max_nfev=40, diff_step=1e-3).x
    except ValueError:
        return x_start


def _wrap_into(angle: float, bound: tuple[float, float]) -> float:
    lo, hi = bound
    while angle < lo:
        angle += 2 * np.pi
    while angle > hi:
        angle -= 2 * np.pi
    return angle
