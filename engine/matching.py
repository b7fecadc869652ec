"""SIFT plumbing shared by every SIFT user (the localizer, the geometric-consistency metric):
brute-force descriptor matching with Lowe's ratio test, grey uint8 conversion, a cache of
extracted features keyed by image content, and features carried over to a derived image (points
moved by optical flow, descriptors kept).

Distances come from one BLAS matrix product, |q|^2 + |a|^2 - 2 q.a, instead of OpenCV's
BFMatcher loop: 2-5x faster at a thousand descriptors. For OpenCV SIFT descriptors the result is
exactly BFMatcher(NORM_L2).knnMatch(k=2) + the ratio test: their entries are integers stored as
float32, so every dot product (2 q.a <= 2 * 128 * 255^2 < 2^24), partial sum and squared distance
is an integer that float32 holds exactly, whatever the order of the sums, and the square roots
are correctly rounded alike (tests/engine/test_matching.py)."""

from __future__ import annotations

import hashlib
import threading
import weakref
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


class CarriedFeatures:
    """Features handed to a derived image, keyed by its content and kept while the object that
    stands for it (an anchor Frame) lives. Lifetime, not a count, bounds the store, so whether a
    lookup finds them never depends on what other threads did in between."""

    def __init__(self):
        self._items: dict[bytes, list] = {}  # key -> [value, owners alive]
        self._lock = threading.Lock()

    def put(self, owner: object, gray: np.ndarray, value) -> None:
        k = FeatureCache.key(gray)
        with self._lock:
            entry = self._items.setdefault(k, [value, 0])
            entry[0] = value
            entry[1] += 1
        weakref.finalize(owner, self._release, k)

    def _release(self, k: bytes) -> None:
        with self._lock:
            entry = self._items.get(k)
            if entry is not None:
                entry[1] -= 1
                if entry[1] <= 0:
                    del self._items[k]

    def get(self, gray: np.ndarray):
        """The value put for this image content, or None."""
        if not self._items:
            return None
        k = FeatureCache.key(gray)
        with self._lock:
            entry = self._items.get(k)
        return None if entry is None else entry[0]

    def __len__(self) -> int:
        return len(self._items)


GAIN_WINDOW_PX = 15
"""Side of the local-mean window that `track_points` divides out (pixels): a generated frame's
lighting drifts smoothly, over far more than a flow window, so the ratio to a 15 px box mean keeps
the texture and drops the gain. Without it a 5 % gain added 0.08 px to the median flow error and
lost 3 % of the points (a test room's render against a render 0.15 deg / 5 mm away, the scene of
tests/transition/test_localizer.py)."""


def gain_normalized(gray: np.ndarray, window: int = GAIN_WINDOW_PX) -> np.ndarray:
    """uint8 image / its local box mean, x 128 (a smooth multiplicative gain cancels)."""
    f = gray.astype(np.float32) + 1.0
    ratio = f / cv2.blur(f, (int(window), int(window)), borderType=cv2.BORDER_REFLECT)
    return np.clip(ratio * 128.0 + 0.5, 0, 255).astype(np.uint8)


def track_points(source: np.ndarray, target: np.ndarray, points: np.ndarray, *, window: int,
                 levels: int, max_shift: float) -> tuple[np.ndarray, np.ndarray]:
    """(positions in `target`, found) of `points` (N x 2 pixels of `source`; both images grey
    uint8 of one size) by pyramidal Lucas-Kanade optical flow on the gain-normalized images:
    `window` px square, `levels` pyramid levels above full size. A point is found when the flow
    converged and moved it by at most `max_shift` px along each axis."""
    pts = np.asarray(points, np.float64).reshape(-1, 2)
    if len(pts) == 0:
        return pts.copy(), np.zeros(0, bool)
    p0 = np.ascontiguousarray(pts, np.float32).reshape(-1, 1, 2)
    p1, status, _ = cv2.calcOpticalFlowPyrLK(
        gain_normalized(source), gain_normalized(target), p0, None,
        winSize=(int(window), int(window)), maxLevel=int(levels),
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.01))
    moved = p1.reshape(-1, 2).astype(np.float64)
    found = status.reshape(-1).astype(bool) & np.all(np.abs(moved - pts) <= float(max_shift), axis=1)
    return moved, found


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
    # |t|^2 - 2 q.t ranks a row's train descriptors like |q - t|^2 (|q|^2 is the row's constant,
    # added to the two kept values only): three fewer passes over the N x M matrix
    d = (q * np.float32(-2.0)) @ t.T
    d += np.einsum("ij,ij->i", t, t)[None, :]
    rows = np.arange(len(q))
    nearest = np.argmin(d, axis=1)  # two passes of min: 3x cheaper than argpartition here
    first = d[rows, nearest]
    d[rows, nearest] = np.inf
    second = d.min(axis=1)
    q_sq = np.einsum("ij,ij->i", q, q)
    first = np.maximum(first + q_sq, np.float32(0.0))
    second = np.maximum(second + q_sq, np.float32(0.0))
    d1, d2nd = np.sqrt(first).astype(np.float64), np.sqrt(second).astype(np.float64)
    keep = d1 < float(ratio) * d2nd  # a tie for the nearest fails, whichever index wins it
    return np.flatnonzero(keep), nearest[keep].astype(int), d1[keep] / np.maximum(d2nd[keep], 1e-9)
