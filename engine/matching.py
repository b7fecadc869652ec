"""SIFT plumbing shared by every SIFT user (the localizer, the geometric-consistency metric):
brute-force descriptor matching with Lowe's ratio test, grey uint8 conversion, and a cache of
extracted features keyed by image content.

Distances come from one BLAS matrix product, |q|^2 + |a|^2 - 2 q.a, instead of OpenCV's
BFMatcher loop: 2-5x faster at a thousand descriptors. For OpenCV SIFT descriptors the result is
exactly BFMatcher(NORM_L2).knnMatch(k=2) + the ratio test: their entries are integers stored as
float32, so every dot product (< 128 * 255^2 < 2^24) and squared distance is exact in float32
and the square roots are correctly rounded alike (tests/engine/test_matching.py)."""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict

import cv2
import numpy as np


def to_gray_u8(image: np.ndarray) -> np.ndarray:
    """Grey uint8 image (what OpenCV's SIFT reads) from float RGB in [0, 1], uint8 RGB or grey."""
    img = np.asarray(image)
    if img.dtype != np.uint8:
        img = (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY) if img.ndim == 3 else img


class FeatureCache:
    """Thread-safe LRU of extracted features keyed by the grey image's bytes: exact, since SIFT
    is a deterministic function of the image for a fixed configuration. `size` 0 disables it."""

    def __init__(self, size: int):
        self.size = int(size)
        self._items: OrderedDict[bytes, tuple] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    @staticmethod
    def key(gray: np.ndarray) -> bytes:
        h = hashlib.blake2b(digest_size=16)
        h.update(repr(gray.shape).encode())
        h.update(np.ascontiguousarray(gray).data)
        return h.digest()

    def get(self, gray: np.ndarray, compute):
        """compute(gray), or the result kept from an earlier call on the same image."""
        if self.size <= 0:
            return compute(gray)
        k = self.key(gray)
        with self._lock:
            if k in self._items:
                self._items.move_to_end(k)
                self.hits += 1
                return self._items[k]
            self.misses += 1
        value = compute(gray)  # outside the lock: parallel passes extract in parallel
        with self._lock:
            self._items[k] = value
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return value


def ratio_test_matches(query: np.ndarray | None, train: np.ndarray | None,
                       ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(query indices, train indices, nearest / second-nearest distance ratio) of the matches
    whose nearest neighbour is closer than `ratio` x the second nearest. Needs >= 2 train
    descriptors (otherwise no match passes, as with a kNN matcher)."""
    empty = (np.zeros(0, int), np.zeros(0, int), np.zeros(0, np.float64))
    if query is None or train is None or len(query) == 0 or len(train) < 2:
        return empty
    q = np.asarray(query, np.float32)
    t = np.asarray(train, np.float32)
    d2 = q @ t.T
    d2 *= -2.0
    d2 += np.einsum("ij,ij->i", q, q)[:, None]
    d2 += np.einsum("ij,ij->i", t, t)[None, :]
    np.maximum(d2, 0.0, out=d2)
    rows = np.arange(len(q))
    nearest = np.argmin(d2, axis=1)  # two passes of min: 3x cheaper than argpartition here
    first = d2[rows, nearest]
    d2[rows, nearest] = np.inf
    second = d2.min(axis=1)
    d1, d2nd = np.sqrt(first).astype(np.float64), np.sqrt(second).astype(np.float64)
    keep = d1 < float(ratio) * d2nd  # a tie for the nearest fails, whichever index wins it
    return np.flatnonzero(keep), nearest[keep].astype(int), d1[keep] / np.maximum(d2nd[keep], 1e-9)
