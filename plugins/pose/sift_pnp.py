"""SIFT + PnP frame localizer with the TranSpace quality gates (seed section 5.2).

SIFT on query and anchor, brute-force L2 kNN matching with Lowe's ratio test; the space-balanced
PnP and the gates are plugins.pose.gated_pnp, shared with the learned-matcher localizer.

SIFT dominates the cost (matching is one BLAS product, engine.matching; PnP ~3 %), so each image
is extracted at most once. Extractions are cached by image content: a frame that comes back (an
anchor used for several queries, the closing iteration's middle frame tried against both anchors,
a pass resumed after re-generation) is not extracted again. With `carry_features` an anchor
blended from a localized frame (`derived_anchor`) is not extracted at all: it carries the frame's
features, their points moved onto the anchor by optical flow, so the loop extracts one image per
generated frame instead of two (off by default: the setting says what it costs in accuracy)."""

from __future__ import annotations

import cv2
import numpy as np

from engine.artifacts import Frame, Localization
from engine.matching import (CarriedFeatures, FeatureCache, ratio_test_matches, to_gray_u8,
                             track_points)
from engine.stages import FrameLocalizer
from plugins.pose import SiftPnPConfig
from plugins.pose.gated_pnp import check_pair, gated_pnp


class SiftPnPLocalizer(FrameLocalizer):
    """See plugins.pose.SiftPnPConfig."""

    Config = SiftPnPConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        self.cache = FeatureCache(int(self.config.feature_cache))
        self.carried = CarriedFeatures()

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
        """(points N x 2, descriptors N x 128 or None) of an image: carried over to it, or
        extracted (once per content, through the cache)."""
        return self._features(to_gray_u8(image))

    def _features(self, gray: np.ndarray):
        carried = self.carried.get(gray)
        return carried if carried is not None else self.cache.get(gray, self._extract)

    def derived_anchor(self, source: Frame, anchor: Frame) -> None:
        c = self.config
        if not c.carry_features:
            return
        src, dst = to_gray_u8(source.image), to_gray_u8(anchor.image)
        if np.array_equal(src, dst):  # an unblended anchor: the cache already has its features
            return
        pts, desc = self._features(src)
        moved, found = track_points(src, dst, pts, window=c.carry_window, levels=c.carry_levels,
                                    max_shift=c.carry_max_shift)
        moved = moved[found]
        desc = None if desc is None else desc[found]
        for a in (moved, desc):
            if a is not None:
                a.setflags(write=False)
        self.carried.put(anchor, dst, (moved, desc))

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
