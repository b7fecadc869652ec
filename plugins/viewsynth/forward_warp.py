"""Equirect forward warping: back-project the source range, move, reproject, z-buffer.

The z-buffer needs no sort: each point's key packs its range in millimetres above its index and
`np.minimum.at` keeps the smallest key per target pixel (nearest wins, deterministic ties). The written flag is its own
boolean buffer: a pixel nothing landed on is a hole whatever colour it has.
"""

from __future__ import annotations

import cv2
import numpy as np

from engine import geometry
from engine.artifacts import Frame, InpaintRequest, Panorama, PinholeCamera
from engine.errors import ConfigError, InputError
from engine.stages import ViewSynthesizer
from plugins.viewsynth import ForwardWarpConfig


def project_points(range_map: np.ndarray, T_world_src: np.ndarray, T_world_tgt: np.ndarray,
                   width: int) -> dict[str, np.ndarray]:
    """Per valid source pixel: its flat index `idx`, continuous target pixel `u`, `v`, range from
    the target `dist` and footprint `mag_u`, `mag_v` (target pixels one source pixel spans:
    distance ratio, times the ratio of latitude cosines along rows, which is what blows up near
    the poles). Flat float32 arrays per axis: no Nx3 copies in the hot loop."""
    h, w = range_map.shape
    height = width // 2
    flat = range_map.reshape(-1)
    valid = flat > 0
    if valid.all():
        idx, r, rays = np.arange(len(flat)), flat, geometry.equirect_ray_components(h, w)
    else:
        idx = np.flatnonzero(valid)
        r, rays = flat[idx], [a[idx] for a in geometry.equirect_ray_components(h, w)]
    # source frame -> target frame: one rotation + translation
    R = (T_world_tgt[:3, :3].T @ T_world_src[:3, :3]).astype(np.float32)
    t = (T_world_tgt[:3, :3].T @ (T_world_src[:3, 3] - T_world_tgt[:3, 3])).astype(np.float32)
    x, y, z = ((R[i, 0] * rays[0] + R[i, 1] * rays[1] + R[i, 2] * rays[2]) * r + t[i] for i in range(3))
    dist = np.sqrt(x * x + y * y + z * z)
    sin_t = np.clip(z / np.maximum(dist, np.float32(1e-9)), -1.0, 1.0)
    u = (np.arctan2(y, x) + np.float32(np.pi)) * np.float32(width / (2 * np.pi)) - np.float32(0.5)
    v = (np.float32(np.pi / 2) - np.arcsin(sin_t)) * np.float32(height / np.pi) - np.float32(0.5)
    mag_v = r / np.maximum(dist, np.float32(1e-6)) * np.float32(width / w)
    cos_s = np.sqrt(np.maximum(1 - rays[2] * rays[2], 0))
    cos_t = np.sqrt(np.maximum(1 - sin_t * sin_t, np.float32(1e-4)))
    return {"idx": idx, "u": u, "v": v, "dist": dist, "mag_u": mag_v * cos_s / cos_t, "mag_v": mag_v}


def zbuffer(pix: list[np.ndarray], keys: list[np.ndarray], size: int) -> np.ndarray:
    """Per target pixel the index of the nearest point landing there, -1 if none. Keys pack
    millimetre range above the point index, so np.minimum.at keeps the nearest point (ties: the
    lower index) in one unbuffered pass per footprint offset, no sort."""
    empty = np.iinfo(np.int64).max
    buf = np.full(size, empty, np.int64)
    for p, k in zip(pix, keys):
        np.minimum.at(buf, p, k)
    return np.where(buf == empty, -1, buf & 0xFFFFFFFF)


def warp(image: np.ndarray, range_map: np.ndarray, T_world_src: np.ndarray, T_world_tgt: np.ndarray,
         width: int | None = None, max_footprint: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(image HxWx3, range HxW, written HxW bool) of the source seen from the target pose. Each
    point writes a footprint of up to `max_footprint` x 3 target pixels sized by its
    magnification (1 = nearest pixel only)."""
    width = int(width or range_map.shape[1])
    height = width // 2
    pts = project_points(range_map, T_world_src, T_world_tgt, width)
    dist = pts["dist"]
    mm = np.minimum(dist * np.float32(1000.0), np.float32(2**30)).astype(np.int64)
    key = (mm << 32) | np.arange(len(dist), dtype=np.int64)
    col = np.rint(pts["u"]).astype(np.int64)
    row = np.rint(pts["v"]).astype(np.int64)
    pix, keys = [np.clip(row, 0, height - 1) * width + col % width], [key]
    if max_footprint > 1:
        # magnified points (near the poles, close surfaces) also cover their neighbours
        su = np.clip(np.floor(pts["mag_u"] + 0.6), 1, max_footprint).astype(np.int64)
        sv = np.clip(np.floor(pts["mag_v"] + 0.6), 1, max_footprint).astype(np.int64)
        big = np.flatnonzero((su > 1) | (sv > 1))
        su, sv = su[big], sv[big]
        c0, r0 = col[big] - (su - 1) // 2, row[big] - (sv - 1) // 2
        for du in range(int(su.max(initial=1))):
            for dv in range(int(sv.max(initial=1))):
                sel = np.flatnonzero((su > du) & (sv > dv) & ((du > 0) | (dv > 0)))
                if len(sel):
                    pix.append(np.clip(r0[sel] + dv, 0, height - 1) * width + (c0[sel] + du) % width)
                    keys.append(key[big[sel]])
    winner = zbuffer(pix, keys, height * width)
    written = winner >= 0
    holes = ~written
    safe = np.maximum(winner, 0)  # full-size gathers, then blank the holes (faster than masking)
    out_img = np.take(image.reshape(-1, 3), pts["idx"][safe], axis=0)
    out_img[holes] = 0.0
    out_rng = dist[safe]
    out_rng[holes] = 0.0
    return out_img.reshape(height, width, 3), out_rng.reshape(height, width), written.reshape(height, width)


def fill_cracks(image: np.ndarray, range_map: np.ndarray, written: np.ndarray):
    """Unwritten pixels with >= 5 of 8 written neighbours take their neighbours' mean colour and
    nearest range; returns copies and the updated written flags."""
    wf = written.astype(np.float32)
    kernel = np.ones((3, 3), np.float32)
    count = cv2.filter2D(wf, -1, kernel, borderType=cv2.BORDER_REFLECT) - wf
    crack = ~written & (count >= 5 - 1e-3)
    if not crack.any():
        return image, range_map, written
    summed = cv2.filter2D(image * wf[..., None], -1, kernel, borderType=cv2.BORDER_REFLECT)
    img = image.copy()
    img[crack] = summed[crack] / count[crack][:, None]
    big = np.where(written, range_map, np.float32(1e9)).astype(np.float32)
    nearest = cv2.erode(big, np.ones((3, 3), np.uint8))
    rng = range_map.copy()
    rng[crack] = nearest[crack]
    return img, rng, written | crack


def area_downsample(image: np.ndarray, range_map: np.ndarray, written: np.ndarray, width: int):
    """Average the written pixels of a supersampled warp into `width` x width/2 (anti-aliasing);
    a pixel is written when at least half its area was."""
    size = (width, width // 2)
    wf = written.astype(np.float32)
    cover = cv2.resize(wf, size, interpolation=cv2.INTER_AREA)
    denom = np.maximum(cover, 1e-6)
    img = cv2.resize(image * wf[..., None], size, interpolation=cv2.INTER_AREA) / denom[..., None]
    rng = cv2.resize(range_map * wf, size, interpolation=cv2.INTER_AREA) / denom
    keep = cover >= 0.5
    return np.where(keep[..., None], img, 0).astype(np.float32), np.where(keep, rng, 0).astype(np.float32), keep


def inpaint_equirect(image: np.ndarray, holes: np.ndarray, radius: float, method: int,
                     downscale: int = 1) -> np.ndarray:
    """cv2.inpaint with a horizontal wrap-around margin (the panorama's seam is not an edge).
    `downscale` > 1 inpaints a smaller copy (a low-res pixel is a hole if any of its pixels is)
    and upsamples the fill: cv2.inpaint's cost grows with the hole area, the fill is smooth."""
    if not holes.any():
        return image
    pad = max(4, int(4 * radius)) * max(1, downscale)
    img = np.concatenate([image[:, -pad:], image, image[:, :pad]], axis=1)
    m = np.concatenate([holes[:, -pad:], holes, holes[:, :pad]], axis=1)
    h, w = m.shape
    if downscale > 1:
        size = (w // downscale, h // downscale)
        small = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        small_m = cv2.resize(m.astype(np.float32), size, interpolation=cv2.INTER_AREA) > 0
        known = cv2.resize(img * ~m[..., None], size, interpolation=cv2.INTER_AREA)
        cover = cv2.resize((~m).astype(np.float32), size, interpolation=cv2.INTER_AREA)
        small = np.where(cover[..., None] > 0, known / np.maximum(cover[..., None], 1e-6), small)
        img8, m8 = (np.clip(small, 0, 1) * 255 + 0.5).astype(np.uint8), small_m.astype(np.uint8) * 255
        fill = cv2.inpaint(img8, m8, radius, method).astype(np.float32) / 255.0
        fill = cv2.resize(fill, (w, h), interpolation=cv2.INTER_LINEAR)
    else:
        img8, m8 = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8), m.astype(np.uint8) * 255
        fill = cv2.inpaint(img8, m8, radius, method).astype(np.float32) / 255.0
    fill = fill[:, pad:-pad]
    return np.where(holes[..., None], fill, image).astype(np.float32)


class ForwardWarp(ViewSynthesizer):
    """See plugins.viewsynth.ForwardWarpConfig."""

    Config = ForwardWarpConfig

    def synthesize(self, source: Panorama, pose: np.ndarray) -> Panorama:
        c = self.config
        if source.depth is None:
            raise InputError(f"view_synth/forward_warp: panorama '{source.name}' has no range depth; "
                             "run a pano_depth step first")
        geometry.check_depth(source.depth, f"panorama '{source.name}' depth")
        width = int(c.width or source.depth.shape[1])
        ss = max(1, int(c.supersample))
        image, rng, written = warp(source.image, source.depth, np.asarray(source.pose, float),
                                   np.asarray(pose, float), width * ss, c.max_footprint)
        for _ in range(int(c.crack_passes)):
            image, rng, written = fill_cracks(image, rng, written)
        if ss > 1:
            image, rng, written = area_downsample(image, rng, written, width)
        holes = ~written
        image = self._fill(image, holes, pose, source.name)
        return Panorama(np.clip(image, 0, 1).astype(np.float32), np.asarray(pose, float).copy(),
                        depth=rng.astype(np.float32), mask=holes, name=f"{source.name}/warped",
                        room_id=source.room_id)

    def _fill(self, image, holes, pose, name):
        c = self.config
        if c.inpainter:
            from engine.registry import registry

            cls = registry().get("inpainter", c.inpainter).load_class()
            h, w = holes.shape
            frame = Frame(image, PinholeCamera(np.eye(3), w, h), np.asarray(pose, float), mask=holes,
                          name=name)
            return cls().inpaint(InpaintRequest(frame, seed=c.seed))[0].image
        if c.fill == "none":
            return image
        methods = {"telea": cv2.INPAINT_TELEA, "ns": cv2.INPAINT_NS}
        if c.fill not in methods:
            raise ConfigError(f"view_synth.fill={c.fill!r}; use telea, ns or none")
        return inpaint_equirect(image, holes, c.radius, methods[c.fill], int(c.inpaint_downscale))
