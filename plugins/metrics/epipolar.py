"""Geometric consistency of estimated poses with the images (TranSpace Table 2 "Inliers" and
"Reproj"), the same for every method.

For each generated frame, at the pose a method estimated for it, and each keyframe (RGB-D, known
pose, space labels): SIFT on both, brute-force L2 kNN with Lowe's ratio test; keep the matches
whose keyframe pixel is anchor geometry (label A or B, outside the keyframe's inpaint mask, depth
valid and not on a depth edge). The relative pose gives the fundamental matrix
F = K_f^-T [t]x R K_k^-1; a match is an *inlier* when its Sampson distance is below
`epipolar_px` and the keyframe point (back-projected with its depth) lies in front of the
frame's camera and projects inside its image. *Reproj* = the mean over the inliers of
|project(T_frame^-1 T_key X_key) - x_frame| (pixels). A frame's inliers are summed over the
keyframes; Inliers is the mean over frames, Reproj the mean over all inliers of all frames
(pooled: a per-frame mean would let a frame with one chance inlier weigh as much as one with two
hundred). Exact definition: docs/metrics.md.

SIFT depends on the image only, never on the method or the pose, so extractions are cached by
image content: a keyframe is extracted once however many frames (and methods, in one process)
are scored against it."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from engine.artifacts import SPACE_A, SPACE_B, Frame, FrameSequence, Metrics
from engine.errors import InputError
from engine.geometry import invert_pose, pixels_to_rays, project
from engine.matching import FeatureCache, ratio_test_matches, to_gray_u8
from engine.stages import Metric
from plugins.metrics import EpipolarConfig


@dataclass
class FrameScore:
    """One frame against all keyframes: anchor-space matches, epipolar inliers, their
    reprojection errors (pixels)."""

    matches: int
    errors: np.ndarray

    @property
    def inliers(self) -> int:
        return int(len(self.errors))

    @property
    def reproj_px(self) -> float:
        """Mean reprojection error of the inliers (NaN without inliers)."""
        return float(self.errors.mean()) if len(self.errors) else float("nan")


def _check_pose(pose, what: str) -> np.ndarray:
    p = np.asarray(pose, dtype=np.float64)
    if p.shape != (4, 4):
        raise InputError(f"epipolar: {what} has a pose of shape {p.shape}; expected a 4x4 "
                         "T_world_cam matrix")
    if not np.all(np.isfinite(p)):
        raise InputError(f"epipolar: {what} has a non-finite pose; leave unregistered frames out "
                         "with the mask")
    return p


def _frames_of(x, what: str) -> list[Frame]:
    if isinstance(x, FrameSequence):
        x = x.frames
    if isinstance(x, Frame):
        x = [x]
    if not isinstance(x, (list, tuple)) or not all(isinstance(f, Frame) for f in x):
        raise InputError(f"epipolar: {what} must be a Frame, a list of Frames or a FrameSequence, "
                         f"got {type(x).__name__}")
    return list(x)


def sampson_distance(F: np.ndarray, x_key: np.ndarray, x_frame: np.ndarray) -> np.ndarray:
    """First-order geometric distance (pixels) of correspondences x_key <-> x_frame (Nx2) to
    the epipolar geometry x_frame^T F x_key = 0 (Hartley and Zisserman eq. 11.9)."""
    a = np.column_stack([x_key, np.ones(len(x_key))])
    b = np.column_stack([x_frame, np.ones(len(x_frame))])
    Fa = a @ F.T  # epipolar lines in the frame
    Ftb = b @ F  # epipolar lines in the keyframe
    num = np.einsum("ij,ij->i", b, Fa) ** 2
    den = Fa[:, 0] ** 2 + Fa[:, 1] ** 2 + Ftb[:, 0] ** 2 + Ftb[:, 1] ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(num / den)


def fundamental(K_key: np.ndarray, K_frame: np.ndarray, T_frame_key: np.ndarray) -> np.ndarray:
    """F with x_frame^T F x_key = 0 for the keyframe-to-frame motion T_frame_key."""
    R, t = T_frame_key[:3, :3], T_frame_key[:3, 3]
    tx = np.array([[0.0, -t[2], t[1]], [t[2], 0.0, -t[0]], [-t[1], t[0], 0.0]])
    return np.linalg.inv(K_frame).T @ tx @ R @ np.linalg.inv(K_key)


def sample_depth(depth: np.ndarray, uv: np.ndarray, max_rel: float) -> np.ndarray:
    """Bilinear z-depth at sub-pixel keypoints; 0 where a neighbour is invalid or the four
    neighbours spread by more than `max_rel` (a depth edge: interpolation would invent a surface)."""
    h, w = depth.shape
    u0 = np.clip(np.floor(uv[:, 0]).astype(int), 0, w - 2)
    v0 = np.clip(np.floor(uv[:, 1]).astype(int), 0, h - 2)
    du = np.clip(uv[:, 0] - u0, 0.0, 1.0)
    dv = np.clip(uv[:, 1] - v0, 0.0, 1.0)
    q = np.stack([depth[v0, u0], depth[v0, u0 + 1], depth[v0 + 1, u0], depth[v0 + 1, u0 + 1]], 1)
    q = q.astype(np.float64)
    z = ((1 - du) * (1 - dv) * q[:, 0] + du * (1 - dv) * q[:, 1] + (1 - du) * dv * q[:, 2]
         + du * dv * q[:, 3])
    lo, hi = q.min(axis=1), q.max(axis=1)
    ok = (lo > 0) & np.isfinite(hi) & (hi <= lo * (1.0 + max_rel))
    return np.where(ok, z, 0.0)


class EpipolarConsistency(Metric):
    """prediction: the generated frames (Frame, list of Frames or FrameSequence), each carrying the
    pose the method ESTIMATED for it; reference: the keyframes (Frame or list), each with image,
    depth, space labels, known pose and optionally its inpaint mask (True = generated); mask:
    optional bool per frame, True = scored (leave out frames the method did not register).
    Values: `geo_inliers` (mean per scored frame of its epipolar inliers summed over keyframes),
    `geo_reproj_px` (mean reprojection error over all those inliers, pooled over frames;
    `geo_reproj_median_px` their median: a few chance matches along an epipolar line, far in 2D,
    move the mean a lot),
    `geo_matches` (mean anchor-space matches per frame, before the epipolar test), `geo_frames`
    (frames scored), `geo_inlier_total` (inliers over all scored frames)."""

    Config = EpipolarConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        self.cache = FeatureCache(int(self.config.feature_cache))

    # -- features -------------------------------------------------------------------------------
    def features(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(Nx2 keypoints, NxD descriptors or None), cached by image content."""
        return self.cache.get(to_gray_u8(image), self._extract)

    def _extract(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        sift = cv2.SIFT_create(nfeatures=int(self.config.max_features),
                               contrastThreshold=float(self.config.contrast_threshold))
        kps, desc = sift.detectAndCompute(gray, None)
        return np.array([k.pt for k in kps], np.float64).reshape(-1, 2), desc

    # -- one frame ------------------------------------------------------------------------------
    def pair(self, frame: Frame, pose: np.ndarray, key: Frame) -> tuple[int, np.ndarray]:
        """(anchor-space matches, reprojection errors of the epipolar inliers) of one frame at
        `pose` against one keyframe."""
        c = self.config
        pf, df = self.features(frame.image)
        pk, dk = self.features(key.image)
        if df is None or dk is None or len(pf) < 1 or len(pk) < 2:
            return 0, np.zeros(0)
        qi, ki, _ = ratio_test_matches(df, dk, c.ratio)
        if not len(qi):
            return 0, np.zeros(0)
        uv_f, uv_k = pf[qi], pk[ki]
        # anchor geometry only: the keyframe pixel's space label, outside its inpaint mask
        h, w = key.depth.shape
        col = np.clip(np.rint(uv_k[:, 0]).astype(int), 0, w - 1)
        row = np.clip(np.rint(uv_k[:, 1]).astype(int), 0, h - 1)
        anchor = np.isin(key.space[row, col], (SPACE_A, SPACE_B))
        if key.mask is not None:
            anchor &= ~np.asarray(key.mask, bool)[row, col]
        z = sample_depth(key.depth, uv_k, float(c.depth_edge))
        keep = anchor & (z > 0)
        uv_f, uv_k, z = uv_f[keep], uv_k[keep], z[keep]
        if not len(z):
            return 0, np.zeros(0)
        K_k, K_f = np.asarray(key.camera.K, np.float64), np.asarray(frame.camera.K, np.float64)
        T_fk = invert_pose(pose) @ key.pose
        X_f = pixels_to_rays(K_k, uv_k) * z[:, None] @ T_fk[:3, :3].T + T_fk[:3, 3]
        proj, depth_f = project(K_f, X_f)
        reproj = np.linalg.norm(proj - uv_f, axis=1)
        if np.linalg.norm(T_fk[:3, 3]) >= float(c.min_baseline_m):
            dist = sampson_distance(fundamental(K_k, K_f, T_fk), uv_k, uv_f)
        else:  # (almost) no baseline: F is undefined, the transfer error is the test
            dist = reproj
        fh, fw = frame.image.shape[:2]
        inside = ((proj[:, 0] >= -0.5) & (proj[:, 0] <= fw - 0.5) & (proj[:, 1] >= -0.5)
                  & (proj[:, 1] <= fh - 0.5))
        # a keyframe point behind the frame's camera or outside its image cannot be what the
        # frame's pixel shows under this pose, however close the match lies to its epipolar line
        # (near the epipole every line passes close by)
        inlier = (dist < float(c.epipolar_px)) & (depth_f > 0) & inside
        return int(keep.sum()), reproj[inlier]

    def score(self, frame: Frame, keyframes: list[Frame]) -> FrameScore:
        """One frame at its own (estimated) pose against every keyframe."""
        pose = _check_pose(frame.pose, f"frame '{frame.name}'")
        matches, errors = 0, []
        for key in keyframes:
            m, e = self.pair(frame, pose, key)
            matches += m
            errors.append(e)
        return FrameScore(matches, np.concatenate(errors) if errors else np.zeros(0))

    # -- the metric -----------------------------------------------------------------------------
    def compute(self, prediction, reference, mask=None) -> Metrics:
        frames = _frames_of(prediction, "prediction (the generated frames at estimated poses)")
        keys = _frames_of(reference, "reference (the keyframes)")
        if not keys:
            raise InputError("epipolar: no keyframe given as the reference")
        for k in keys:
            name = f"keyframe '{k.name}'"
            _check_pose(k.pose, name)
            if k.depth is None or k.space is None:
                raise InputError(f"epipolar: {name} needs depth and space labels (a rendered or "
                                 "blended keyframe)")
            if k.depth.shape != k.image.shape[:2] or k.space.shape != k.image.shape[:2]:
                raise InputError(f"epipolar: {name} has image {k.image.shape[:2]}, depth "
                                 f"{k.depth.shape} and labels {k.space.shape}; they must match")
        keep = np.ones(len(frames), bool) if mask is None else np.asarray(mask, bool).reshape(-1)
        if len(keep) != len(frames):
            raise InputError(f"epipolar: mask has {len(keep)} entries for {len(frames)} frames")
        size = keys[0].image.shape[:2]
        for f in [f for f, k in zip(frames, keep, strict=True) if k] + keys:
            if f.image.shape[:2] != size:
                raise InputError(f"epipolar: '{f.name}' is {f.image.shape[:2]} but the first "
                                 f"keyframe is {size}; frames and keyframes share intrinsics")
        scores = [self.score(f, keys) for f, k in zip(frames, keep, strict=True) if k]
        if not scores:
            why = "no frame to score (none registered)"
            return Metrics(unavailable={k: why for k in ("geo_inliers", "geo_reproj_px")})
        errors = np.concatenate([s.errors for s in scores])
        values = {"geo_inliers": float(np.mean([s.inliers for s in scores])),
                  "geo_matches": float(np.mean([s.matches for s in scores])),
                  "geo_frames": float(len(scores)), "geo_inlier_total": float(len(errors))}
        if len(errors):
            values["geo_reproj_px"] = float(errors.mean())
            values["geo_reproj_median_px"] = float(np.median(errors))
            return Metrics(values)
        why = "no epipolar inlier in any scored frame"
        return Metrics(values, {"geo_reproj_px": why, "geo_reproj_median_px": why})

    def example_inputs(self) -> tuple:
        return example_plane()

    sampson_distance = staticmethod(sampson_distance)
    fundamental = staticmethod(fundamental)


def example_plane(h: int = 96, w: int = 128, shift_m: float = 0.08, seed: int = 0) -> tuple:
    """(frames, keyframe, None): a textured fronto-parallel plane 2 m in front of the keyframe
    (left half A, right half B), seen by two frames moved sideways, warped by the exact
    plane-induced homography; the first frame carries its true pose, the second a 2 degree pitch
    error (across the horizontal epipolar lines: a yaw error would slide along them)."""
    from engine.geometry import intrinsics_from_fov, make_pose
    from engine.artifacts import PinholeCamera
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    tex = cv2.GaussianBlur(rng.random((h, w, 3)).astype(np.float32), (0, 0), 1.2)
    tex = (tex - tex.min()) / (tex.max() - tex.min())
    K = intrinsics_from_fov(w, h, np.radians(60.0))
    cam = PinholeCamera(K, w, h)
    d = 2.0
    space = np.where(np.arange(w)[None, :] < w // 2, SPACE_A, SPACE_B).repeat(h, 0).astype(np.uint8)
    key = Frame(tex, cam, np.eye(4), depth=np.full((h, w), d, np.float32), space=space, name="key")
    frames = []
    for i, pitch_err in enumerate((0.0, 2.0)):
        T_wf = make_pose(np.eye(3), np.array([shift_m * (i + 1), 0.0, 0.0]))
        T_fk = invert_pose(T_wf)  # keyframe at the world origin
        H = K @ (T_fk[:3, :3] + np.outer(T_fk[:3, 3], [0.0, 0.0, 1.0]) / d) @ np.linalg.inv(K)
        img = cv2.warpPerspective(tex, H, (w, h), flags=cv2.INTER_LINEAR,
                                  borderMode=cv2.BORDER_REFLECT)
        err = make_pose(Rotation.from_euler("x", pitch_err, degrees=True).as_matrix(), np.zeros(3))
        frames.append(Frame(np.clip(img, 0, 1).astype(np.float32), cam, T_wf @ err, name=f"f{i}"))
    return frames, key, None
