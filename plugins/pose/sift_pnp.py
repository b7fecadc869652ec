"""SIFT + PnP frame localizer with the TranSpace quality gates (seed section 5.2).

SIFT on query and anchor, brute-force L2 kNN matching with Lowe's ratio test; the space-balanced
PnP and the gates are plugins.pose.gated_pnp, shared with the learned-matcher localizer.

SIFT dominates the cost (two extractions per localization at 320x240; matching is one BLAS
product, engine.matching; PnP ~3 %). Extractions are cached by image content: a frame that comes
back (an anchor used for several queries, the closing iteration's middle frame tried against both
anchors, a pass resumed after re-generation) is not extracted again."""

from __future__ import annotations

import cv2
import numpy as np

from engine.artifacts import Frame, Localization
from engine.matching import FeatureCache, ratio_test_matches, to_gray_u8
from engine.stages import FrameLocalizer
from plugins.pose import SiftPnPConfig
from plugins.pose.gated_pnp import check_pair, gated_pnp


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
