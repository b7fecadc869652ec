"""SIFT + PnP frame localizer with the TranSpace quality gates (seed section 5.2).

SIFT on query and anchor, brute-force L2 kNN matching with Lowe's ratio test; the space-balanced
PnP and the gates are plugins.pose.gated_pnp, shared with the learned-matcher localizer."""

from __future__ import annotations

import cv2
import numpy as np

from engine.artifacts import Frame, Localization
from engine.stages import FrameLocalizer
from plugins.pose import SiftPnPConfig
from plugins.pose.gated_pnp import check_pair, gated_pnp, to_gray_u8


class SiftPnPLocalizer(FrameLocalizer):
    """See plugins.pose.SiftPnPConfig."""

    Config = SiftPnPConfig

    def features(self, image: np.ndarray):
        # a detector per call: flows localize regions on parallel threads
        sift = cv2.SIFT_create(nfeatures=int(self.config.max_features),
                               contrastThreshold=float(self.config.contrast_threshold))
        kps, desc = sift.detectAndCompute(to_gray_u8(image), None)
        pts = np.array([k.pt for k in kps], np.float64).reshape(-1, 2)
        return pts, desc

    def localize(self, query: Frame, anchor: Frame) -> Localization:
        c = self.config
        check_pair("sift_pnp", query, anchor)
        pq, dq = self.features(query.image)
        pa, da = self.features(anchor.image)
        if dq is None or da is None or len(pq) < 6 or len(pa) < 6:
            return Localization(None, False, f"too few SIFT features (query {len(pq)}, anchor {len(pa)})")
        knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(dq, da, k=2)
        qi, ai, score = [], [], []
        for pair in knn:
            if len(pair) == 2 and pair[0].distance < c.ratio * pair[1].distance:
                qi.append(pair[0].queryIdx)
                ai.append(pair[0].trainIdx)
                score.append(pair[0].distance / max(pair[1].distance, 1e-9))
        qi, ai = np.array(qi, int), np.array(ai, int)
        return gated_pnp(query, anchor, pq[qi].reshape(-1, 2), pa[ai].reshape(-1, 2),
                         np.array(score, np.float64), c)
