"""Constructed density maps with known rooms, walls, doors and windows (pixel units).

A wall face is a ridge of density along a segment, Gaussian across it (sigma 0.6 px, so its
centre line is known to sub-pixel precision) and flat along it; rooms have a faint, speckled
floor; everything outside the home is empty. Wall faces lie exactly on the rooms' polygons,
which is where the segmenter's outline should end up.
"""

from __future__ import annotations

import numpy as np
from skimage.draw import polygon as fill_polygon

from engine.artifacts import DensityMap

SIZE = 256
SIGMA = 0.6


def segment_distance(cols: np.ndarray, rows: np.ndarray, a, b) -> tuple[np.ndarray, np.ndarray]:
    """Distance of every pixel centre to segment a-b, and its position along it (0..1)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    t = ((cols - a[0]) * d[0] + (rows - a[1]) * d[1]) / float(d @ d)
    tc = np.clip(t, 0.0, 1.0)
    return np.hypot(cols - (a[0] + tc * d[0]), rows - (a[1] + tc * d[1])), t


class MapBuilder:
    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.d = np.zeros((SIZE, SIZE), np.float64)
        self.rows, self.cols = np.mgrid[0:SIZE, 0:SIZE].astype(float)

    def floor(self, poly, level: float = 0.05) -> MapBuilder:
        rr, cc = fill_polygon(np.asarray(poly)[:, 1], np.asarray(poly)[:, 0], (SIZE, SIZE))
        self.d[rr, cc] = np.maximum(self.d[rr, cc], level * self.rng.uniform(0.5, 1.5, len(rr)))
        return self

    def ridge(self, a, b, level: float = 1.0, gaps=()) -> MapBuilder:
        """A wall face from a to b; `gaps` are (t0, t1, level) stretches (fractions of the
        segment) where the face has only `level` of its density (doors: a lintel, or nothing)."""
        dist, t = segment_distance(self.cols, self.rows, a, b)
        value = np.full_like(dist, level)
        for t0, t1, gap_level in gaps:
            value[(t > t0) & (t < t1)] = gap_level
        self.d = np.maximum(self.d, value * np.exp(-0.5 * (dist / SIGMA) ** 2) * (dist < 3))
        return self

    def outline(self, poly, level: float = 1.0) -> MapBuilder:
        poly = np.asarray(poly, float)
        for i in range(len(poly)):
            self.ridge(poly[i], poly[(i + 1) % len(poly)], level)
        return self

    def density(self, name: str = "built") -> DensityMap:
        # 4 cm per pixel in x, 3 cm in y: the RoomFormer normalisation keeps no aspect ratio
        return DensityMap((self.d / self.d.max()).astype(np.float32), [0.0, 0.0], [0.04, 0.03], name)


def interior_angles(poly: np.ndarray) -> np.ndarray:
    """Interior angles (degrees) of a polygon of either orientation."""
    p = np.asarray(poly, float)
    area2 = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    to_prev, to_next = np.roll(p, 1, axis=0) - p, np.roll(p, -1, axis=0) - p
    cross = to_next[:, 0] * to_prev[:, 1] - to_next[:, 1] * to_prev[:, 0]
    return np.degrees(np.arctan2(np.sign(area2) * cross, np.sum(to_next * to_prev, axis=1))) % 360.0


def match_corners(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """For every true corner, the distance to the nearest predicted one and its index."""
    dist = np.linalg.norm(np.asarray(truth, float)[:, None] - np.asarray(pred, float)[None], axis=2)
    return dist.min(1), dist.argmin(1)
