"""Space-balanced PnP with the TranSpace quality gates (seed section 5.2), shared by every
matcher-based frame localizer: the matcher (SIFT + ratio test, or a learned matcher) hands over
2D-2D correspondences between query and anchor; this module labels them by the anchor's space
map, caps the dominant anchor space, back-projects with the anchor depth, runs PnP-RANSAC then
Levenberg-Marquardt and applies the three gates. Every decision is returned in the
`Localization` (matches, inliers, mean reprojection error, balance, per-space counts, reason)."""

from __future__ import annotations

import cv2
import numpy as np

from engine.artifacts import SPACE_A, SPACE_B, SPACE_T, Frame, Localization
from engine.errors import InputError
from engine.geometry import invert_pose, make_pose, pixels_to_rays, transform_points

SPACE_NAMES = {SPACE_A: "A", SPACE_B: "B", SPACE_T: "T"}


def depth_edge_free(depth: np.ndarray, rel: float) -> np.ndarray:
    """True where the depth is valid and no 3x3 neighbour differs by more than `rel` (relative):
    keypoints on occlusion boundaries get no trustworthy 3D point."""
    d = depth.astype(np.float32)
    kernel = np.ones((3, 3), np.uint8)
    hi = cv2.dilate(d, kernel)
    big = np.where(d > 0, d, np.float32(1e9))
    lo = cv2.erode(big, kernel)
    return (d > 0) & (lo < 1e8) & (hi <= lo * (1.0 + rel))


def bilinear(values: np.ndarray, uv: np.ndarray) -> np.ndarray:
    m = cv2.remap(values.astype(np.float32), uv[:, 0:1].astype(np.float32),
                  uv[:, 1:2].astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return m.reshape(-1)


def cap_dominant(labels: np.ndarray, scores: np.ndarray, cap_ratio: float, cap_floor: int) -> np.ndarray:
    """Indices kept after capping the dominant anchor space (A or B) at
    max(cap_ratio x minority count, cap_floor) matches, best `scores` (lower is better) first.
    Matches of other spaces (T) are all kept."""
    idx_a = np.flatnonzero(labels == SPACE_A)
    idx_b = np.flatnonzero(labels == SPACE_B)
    major, minor = (idx_a, idx_b) if len(idx_a) >= len(idx_b) else (idx_b, idx_a)
    cap = max(int(np.ceil(cap_ratio * len(minor))), int(cap_floor))
    if len(major) > cap:
        major = major[np.argsort(scores[major], kind="stable")[:cap]]
    rest = np.flatnonzero((labels != SPACE_A) & (labels != SPACE_B))
    return np.sort(np.concatenate([major, minor, rest]))


def balance_ratio(labels: np.ndarray) -> float:
    """minority / majority count between spaces A and B (0 when one of them is absent)."""
    na, nb = int(np.sum(labels == SPACE_A)), int(np.sum(labels == SPACE_B))
    return 0.0 if max(na, nb) == 0 else min(na, nb) / max(na, nb)


def check_pair(name: str, query: Frame, anchor: Frame) -> None:
    if anchor.depth is None:
        raise InputError(f"{name}: the anchor frame has no depth; anchors are RGB-D "
                         "(rendered or blended) frames")
    if query.image.shape[:2] != anchor.image.shape[:2]:
        raise InputError(f"{name}: query {query.image.shape[:2]} and anchor "
                         f"{anchor.image.shape[:2]} differ in size; use shared intrinsics")


def gated_pnp(query: Frame, anchor: Frame, uv_q: np.ndarray, uv_a: np.ndarray, score: np.ndarray,
              c, raw_matches: int | None = None) -> Localization:
    """Pose of `query` from correspondences uv_q (query pixels) <-> uv_a (anchor pixels), with
    `score` per match (lower is better; used to cap the dominant space). `c` carries the gate
    settings of plugins.pose.PnPGatesConfig. `raw_matches` is the matcher's count before
    depth and balance filtering (recorded as `ratio_matches`)."""
    K = np.asarray(query.camera.K, np.float64)
    uv_q = np.asarray(uv_q, np.float64).reshape(-1, 2)
    uv_a = np.asarray(uv_a, np.float64).reshape(-1, 2)
    score = np.asarray(score, np.float64).reshape(-1)
    ratio_matches = len(uv_q) if raw_matches is None else int(raw_matches)
    # 3D from the anchor depth; drop keypoints without valid, edge-free depth
    h, w = anchor.depth.shape
    r = np.clip(np.rint(uv_a).astype(int), [0, 0], [w - 1, h - 1])
    ok = depth_edge_free(anchor.depth, c.depth_edge)[r[:, 1], r[:, 0]] if len(r) else np.zeros(0, bool)
    space = anchor.space if anchor.space is not None else np.full((h, w), SPACE_A, np.uint8)
    labels = space[r[:, 1], r[:, 0]] if len(r) else np.zeros(0, np.uint8)
    ok &= np.isin(labels, [SPACE_A, SPACE_B, SPACE_T] if c.transition_matches else [SPACE_A, SPACE_B])
    uv_a, uv_q, labels, score = uv_a[ok], uv_q[ok], labels[ok], score[ok]
    keep = cap_dominant(labels, score, c.cap_ratio, c.cap_floor)
    uv_a, uv_q, labels = uv_a[keep], uv_q[keep], labels[keep]
    n = len(keep)
    counts = {SPACE_NAMES[s]: int(np.sum(labels == s)) for s in SPACE_NAMES}
    base = dict(matches=n, space_counts={**{f"matched_{k}": v for k, v in counts.items()},
                                         "ratio_matches": ratio_matches})
    if n < 6:
        return Localization(None, False, f"too few usable matches ({n} after matching, depth "
                                         "and balance)", **base)
    z = bilinear(anchor.depth, uv_a)
    X = transform_points(anchor.pose, pixels_to_rays(K, uv_a) * z[:, None])
    ok_pnp, rvec, tvec, inl = cv2.solvePnPRansac(
        X, uv_q, K, None, iterationsCount=int(c.ransac_iterations),
        reprojectionError=float(c.ransac_px), confidence=float(c.ransac_confidence),
        flags=cv2.SOLVEPNP_SQPNP)
    if not ok_pnp or inl is None or len(inl) < 4:
        return Localization(None, False, "PnP-RANSAC found no pose", **base)
    inliers = inl.reshape(-1)
    for _ in range(2):  # LM on the inliers, then re-select them with the refined pose
        rvec, tvec = cv2.solvePnPRefineLM(X[inliers], uv_q[inliers], K, None, rvec, tvec)
        proj, _ = cv2.projectPoints(X, rvec, tvec, K, None)
        err = np.linalg.norm(proj.reshape(-1, 2) - uv_q, axis=1)
        new = np.flatnonzero(err < c.refine_px)
        if len(new) < 4 or np.array_equal(new, inliers):
            break
        inliers = new
    reproj = float(err[inliers].mean())
    R, _ = cv2.Rodrigues(rvec)
    pose = invert_pose(make_pose(R, tvec.reshape(3)))
    in_labels = labels[inliers]
    balance = balance_ratio(in_labels)
    space_counts = {**base["space_counts"],
                    **{f"inliers_{k}": int(np.sum(in_labels == s)) for s, k in SPACE_NAMES.items()}}
    threshold = max(int(c.min_inliers), int(np.ceil(c.inlier_fraction * n)))
    reason = "ok"
    if len(inliers) < threshold:
        reason = f"inliers {len(inliers)} < adaptive threshold {threshold}"
    elif not reproj < c.max_reprojection_px:
        reason = f"mean reprojection {reproj:.3f} px >= {c.max_reprojection_px} px"
    elif balance < c.min_balance:
        reason = f"balance {balance:.3f} < {c.min_balance} (A {space_counts['inliers_A']}, " \
                 f"B {space_counts['inliers_B']})"
    return Localization(pose, reason == "ok", reason, matches=n, inliers=int(len(inliers)),
                        reprojection_error=reproj, balance=float(balance),
                        space_counts=space_counts)
