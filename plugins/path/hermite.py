"""PanoFloor Sec. 5.1: a source -> door -> target path of two cubic Hermite segments.

Both segments share the door point and the door tangent vector, so the path is C1 there by
construction. The free parameters are the tangent direction and magnitude at the source, at the
door (direction within a cone around the door normal) and at the target; scipy's dual_annealing
minimises Eq. 9 over them, seeded, within `maxfun` evaluations and a wall-clock budget. The two
segments are optimised jointly (the seed optimises one after the other; jointly costs the same and
lets the door tangent serve both halves). Local search is off: the clutter and wall terms count
samples, so the cost is piecewise constant and gradients say nothing.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import dual_annealing

from engine.artifacts import CameraPath, Floorplan, GraphNode, Opening
from engine.stages import PathPlanner
from plugins.path import HermiteAnnealingConfig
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
        best = {"f": np.inf, "x": None}
        start = time.perf_counter()

        def cost(x) -> float:
            if best["x"] is not None and time.perf_counter() - start > c.time_budget_s:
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
        cost(x0)  # the initial path is always a candidate
        out_of_time = False
        hit = min(c.w_clutter, c.w_wall)
        try:
            dual_annealing(cost, bounds, x0=x0, seed=int(c.seed), maxiter=int(c.maxiter),
                           maxfun=int(c.maxfun), no_local_search=True)
            if best["f"] >= hit and c.retry_maxfun > 0:
                # still touching clutter or a wall: a second, longer search from the best so far
                dual_annealing(cost, bounds, x0=best["x"], seed=int(c.seed) + 1, maxiter=int(c.maxiter),
                               maxfun=int(c.retry_maxfun), no_local_search=True)
        except _OutOfTime:
            out_of_time = True
        first, second = halves(best["x"])
        return finish(c, scorer, door, context, first, second,
                      {"total": float(best["f"]), "evaluations": float(evals[0]),
                       "time_s": float(time.perf_counter() - start), "out_of_time": float(out_of_time)})
