"""SIFT + PnP frame localizer with the TranSpace quality gates (seed section 5.2).

SIFT on query and anchor, brute-force L2 kNN matching with Lowe's ratio test; the space-balanced
PnP and the gates are plugins.pose.gated_pnp, shared with the learned-matcher localizer.

SIFT dominates the cost (two extractions per localization at 320x240; matching is one BLAS
product, engine.matching; PnP ~3 %). Extractions are cached by image content: a frame that comes back (an
anchor used for several queries, the closing iteration's middle frame tried against both anchors,
a pass resumed after re-generation) is not extracted again."""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict

import cv2
import numpy as np

from engine.artifacts import Frame, Localization
from engine.matching import ratio_test_matches
from engine.stages import FrameLocalizer
from plugins.pose import SiftPnPConfig
from plugins.pose.gated_pnp import check_pair, gated_pnp, to_gray_u8


class FeatureCache:
    """Thread-safe LRU of (keypoints, descriptors) keyed by the grey image's bytes: exact, since
    SIFT is a deterministic function of the image for a fixed configuration."""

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
        if self.size <= 0:
            return compute(gray)
        k = self.key(gray)
        with self._lock:
            if k in self._items:
                self._items.move_to_end(k)
                self.hits += 1
                return self._items[k]
            self.misses += 1
        value = compute(gray)  # outside the lock: two passes extract in parallel
        with self._lock:
            self._items[k] = value
            while len(self._items) > self.size:
                self._items.popitem(last=False)
        return value


class SiftPnPLocalizer(FrameLocalizer):
    """See plugins.pose.SiftPnPConfig."""

    Config = SiftPnPConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        self.cache = FeatureCache(int(self.config.feature_cache))

    def _extract(self, gray: np.ndarray):
        # a detector per call: flows localize regions (and passes) on parallel threads
        sift = cv2.SIFT_create(nfeatures=int(self.config.max_features),
                               contrastThreshold=float(self.config.contrast_threshold))
        kps, desc = sift.detectAndCompute(gray, None)
        pts = np.array([k.pt for k in kps], np.float64).reshape(-1, 2)
        for a in (pts, desc):  # shared between callers through the cache
            if a is not None:
                a.setflags(write=False)
        return pts, desc

    def features(self, image: np.ndarray):
        return self.cache.get(to_gray_u8(image), self._extract)

    def localize(self, query: Frame, anchor: Frame) -> Localization:
        c = self.config
        check_pair("sift_pnp", query, anchor)
        pq, dq = self.features(query.image)
        pa, da = self.features(anchor.image)
        if dq is None or da is None or len(pq) < 6 or len(pa) < 6:
            return Localization(None, False, f"too few SIFT features (query {len(pq)}, anchor {len(pa)})")
        qi, ai, score = ratio_test_matches(dq, da, c.ratio)
        return gated_pnp(query, anchor, pq[qi].reshape(-1, 2), pa[ai].reshape(-1, 2),
                         score, c)
