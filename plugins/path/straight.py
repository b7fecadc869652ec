"""Pose interpolation baseline (seed Fig. 8): straight lines, no optimisation."""

from __future__ import annotations

import numpy as np

from engine.artifacts import CameraPath, Floorplan, GraphNode, Opening
from engine.stages import PathPlanner
from plugins.path import StraightConfig
from plugins.path.scoring import PathScorer, door_centre, finish, node_xyz, sample_count


def line(a: np.ndarray, b: np.ndarray, per_metre: float) -> np.ndarray:
    t = np.linspace(0.0, 1.0, sample_count(float(np.linalg.norm(b - a)), per_metre))[:, None]
    return (1 - t) * a + t * b


class StraightPlanner(PathPlanner):
    """See plugins.path.StraightConfig."""

    Config = StraightConfig

    def plan(self, source: GraphNode, target: GraphNode, door: Opening, floorplan: Floorplan,
             context: dict[str, np.ndarray]) -> CameraPath:
        c = self.config
        a, b = node_xyz(source), node_xyz(target)
        scorer = PathScorer(c, floorplan, context)
        if c.via_door:
            mid = np.array([*door_centre(door), 0.5 * (a[2] + b[2])])
            first, second = line(a, mid, c.samples_per_metre), line(mid, b, c.samples_per_metre)
        else:
            whole = line(a, b, c.samples_per_metre)
            k = len(whole) // 2
            first, second = whole[: k + 1], whole[k:]
        return finish(c, scorer, door, context, first, second, {})
