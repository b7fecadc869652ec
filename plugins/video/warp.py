"""Warp video generator: depth-based view interpolation between two RGB-D keyframes."""

from __future__ import annotations

import cv2
import numpy as np

from engine.artifacts import Frame, FrameSequence, VideoRequest
from engine.errors import InputError
from engine.geometry import backproject_depth, interpolate_poses, invert_pose, project, transform_points
from engine.stages import VideoGenerator
from plugins.video import WarpVideoConfig


def forward_warp(frame: Frame, pose: np.ndarray):
    """Z-buffered forward warp of an RGB-D frame into `pose` (same intrinsics): nearest point wins;
    returns (image, depth, written) where `written` marks pixels some point reached (a black pixel
    is not a hole)."""
    h, w = frame.depth.shape
    pts, idx = backproject_depth(frame.camera.K, frame.depth, frame.pose)
    cam = transform_points(invert_pose(pose), pts)
    uv, z = project(frame.camera.K, cam)
    ok = np.isfinite(uv).all(axis=1) & (z > 0)
    u = np.rint(uv[ok, 0]).astype(np.int64)
    v = np.rint(uv[ok, 1]).astype(np.int64)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    u, v, zz, src = u[inside], v[inside], z[ok][inside], idx[ok][inside]
    order = np.argsort(-zz)  # far first, so nearer points overwrite
    flat = v[order] * w + u[order]
    depth = np.zeros(h * w, np.float32)
    image = np.zeros((h * w, 3), np.float32)
    written = np.zeros(h * w, bool)
    depth[flat] = zz[order]
    image[flat] = frame.image.reshape(-1, 3)[src[order]]
    written[flat] = True
    d2, i2, w2 = depth.reshape(h, w), image.reshape(h, w, 3), written.reshape(h, w)
    return i2, d2, w2


class WarpVideo(VideoGenerator):
    """See plugins.video.WarpVideoConfig."""

    Config = WarpVideoConfig

    def generate(self, request: VideoRequest) -> FrameSequence:
        c = self.config
        a, b = request.start, request.end
        if a.depth is None or b.depth is None:
            raise InputError("video/warp needs RGB-D keyframes (start and end with depth)")
        n = max(2, int(request.frames))
        poses = list(request.trajectory) if len(request.trajectory) == n else \
            interpolate_poses(a.pose, b.pose, np.linspace(0, 1, n))
        frames = []
        for i, pose in enumerate(poses):
            t = i / (n - 1)
            if i == 0 or i == n - 1:
                src = a if i == 0 else b
                frames.append(Frame(src.image.copy(), src.camera, src.pose.copy(),
                                    depth=src.depth.copy(), name=f"warp{i}", timestamp=t))
                continue
            ia, da, wa = forward_warp(a, pose)
            ib, db, wb = forward_warp(b, pose)
            both = wa & wb
            same = both & (np.abs(da - db) <= c.depth_tolerance * np.maximum(da, db))
            wt_a = np.where(same, 1 - t, np.where(both, (da < db).astype(np.float32), wa.astype(np.float32)))
            wt_b = np.where(same, t, np.where(both, (db <= da).astype(np.float32), wb.astype(np.float32)))
            norm = np.maximum(wt_a + wt_b, 1e-6)
            image = (ia * wt_a[..., None] + ib * wt_b[..., None]) / norm[..., None]
            depth = ((da * wt_a + db * wt_b) / norm).astype(np.float32)
            hole = ~(wa | wb)
            if hole.any():
                u8 = (np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8)
                image = cv2.inpaint(u8, hole.astype(np.uint8) * 255, c.hole_radius,
                                    cv2.INPAINT_TELEA).astype(np.float32) / 255.0
                depth = cv2.inpaint(depth, hole.astype(np.uint8) * 255, c.hole_radius, cv2.INPAINT_TELEA)
            frames.append(Frame(np.clip(image, 0, 1).astype(np.float32), a.camera, np.asarray(pose).copy(),
                                depth=depth.astype(np.float32), name=f"warp{i}", timestamp=t))
        return FrameSequence(frames, fps=10.0, poses_known=False, name="warp")
