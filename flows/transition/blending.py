"""Volumetric blending (TranSpace section 5.3): a generated frame composited with the scene
rendered at its pose, in depth (aligned estimate inside T, 3D-filtered, Gaussian-feathered) and in
RGB (5-level Laplacian pyramid blending, rejected pixels take the rendered colour)."""

from __future__ import annotations

import cv2
import numpy as np

from engine.artifacts import SPACE_T, Frame
from engine.geometry import backproject_depth
from flows.transition.alignment import align_depth


def laplacian_blend(fg: np.ndarray, bg: np.ndarray, mask: np.ndarray, levels: int = 5) -> np.ndarray:
    """Burt-Adelson multi-band blend: `mask` 1 takes `fg`, 0 takes `bg`. Five levels = four
    downsamplings; each level is blended with the mask's Gaussian level; odd sizes line up because
    every pyrUp gets the exact target size. The mask pyramid is built on one channel and then
    repeated per colour channel, so the arithmetic runs on same-shape arrays (in place, in the
    order of `up(out) + m * lf + (1 - m) * lb`)."""
    fg = np.asarray(fg).astype(np.float32, copy=False)
    bg = np.asarray(bg).astype(np.float32, copy=False)
    m = np.asarray(mask).astype(np.float32)
    if m.ndim == 3 and m.shape[2] == 1:
        m = m[..., 0]
    gf, gb, gm = [fg], [bg], [m]
    for _ in range(levels - 1):
        gf.append(cv2.pyrDown(gf[-1]))
        gb.append(cv2.pyrDown(gb[-1]))
        gm.append(cv2.pyrDown(gm[-1]))
    if fg.ndim == 3 and m.ndim == 2:
        gm = [np.repeat(g[..., None], fg.shape[2], axis=2) for g in gm]

    def up(img, like):
        return cv2.pyrUp(img, dstsize=(like.shape[1], like.shape[0])).reshape(like.shape)

    out = gm[-1] * gf[-1]  # coarsest Gaussian level
    out += (1 - gm[-1]) * gb[-1]
    for k in range(levels - 2, -1, -1):
        lf = up(gf[k + 1], gf[k])
        np.subtract(gf[k], lf, out=lf)
        lb = up(gb[k + 1], gb[k])
        np.subtract(gb[k], lb, out=lb)
        out = up(out, gf[k])
        lf *= gm[k]
        out += lf
        lb *= 1 - gm[k]
        out += lb
    return out


def inside_boxes(points: np.ndarray, boxes: list[np.ndarray], margin: float = 0.0) -> np.ndarray:
    """True for points inside any axis-aligned box (each a 2x3 array [lo, hi]) grown by margin."""
    inside = np.zeros(len(points), bool)
    cols = np.ascontiguousarray(np.asarray(points).reshape(-1, 3).T)  # per-axis rows: 10x faster
    for box in boxes:
        lo, hi = np.asarray(box[0]) - margin, np.asarray(box[1]) + margin
        m = cols[0] >= lo[0]
        for j in range(3):
            if j:
                m &= cols[j] >= lo[j]
            m &= cols[j] <= hi[j]
        inside |= m
    return inside


def volumetric_blend(generated_image: np.ndarray, estimated_depth: np.ndarray, rendered: Frame,
                     boxes: list[np.ndarray], *, levels: int = 5, box_margin: float = 0.05,
                     feather_px: float = 2.0, transition: np.ndarray | None = None) -> Frame:
    """Blend a generated view with the rendered composite (I, D, M) at the same pose.

    1. Align the estimated depth to D over not-M (eq. 4) and stitch: M * D_hat + notM * D (eq. 9).
    2. 3D filter: back-project the stitched T pixels; keep only those inside the transition boxes,
       the rest take the rendered depth (and rendered RGB).
    3. Gaussian-feather the kept mask so depth and colour change smoothly at its border.
    4. RGB: Laplacian pyramid blending of generated over rendered with the kept mask.
    Returns a Frame with the blended image and depth, the rendered labels, and `mask` = kept T."""
    D = rendered.depth.astype(np.float32, copy=False)
    M = (rendered.space == SPACE_T) if transition is None else transition
    alignment = align_depth(estimated_depth, D, M | (D <= 0))
    D_hat = alignment.apply(estimated_depth)
    stitched = np.where(M, D_hat, D).astype(np.float32)
    keep = np.zeros_like(M)
    cand = np.where(M & (stitched > 0), stitched, 0).astype(np.float32)
    if cand.any():
        pts, idx = backproject_depth(rendered.camera.K, cand, rendered.pose)
        flat = keep.reshape(-1)
        flat[idx[inside_boxes(pts, boxes, box_margin)]] = True
        keep = flat.reshape(M.shape)
    weight = keep.astype(np.float32)
    if feather_px > 0:
        weight = cv2.GaussianBlur(weight, (0, 0), float(feather_px)) * keep  # soft inside only
    depth = np.where(keep, weight * stitched + (1 - weight) * np.where(D > 0, D, stitched), D)
    image = laplacian_blend(generated_image, rendered.image, keep, levels)
    rejected = M & ~keep
    image = np.where(rejected[..., None], rendered.image, image)  # rejected pixels: rendered RGB
    return Frame(np.clip(image, 0, 1).astype(np.float32), rendered.camera, rendered.pose.copy(),
                 depth=depth.astype(np.float32), semantic=rendered.semantic, space=rendered.space,
                 mask=keep, name=rendered.name)
