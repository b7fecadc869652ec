"""Equirect forward warping: back-project the source range, move, reproject, z-buffer.

The z-buffer needs no sort: each point's key packs its range in millimetres above its index and
`np.minimum.at` keeps the smallest key per target pixel (nearest wins, deterministic ties). The written flag is its own
boolean buffer: a pixel nothing landed on is a hole whatever colour it has.

Speed (1024x512 in a few tens of ms on one core): per-resolution ray tables are cached, every
per-point array is computed in place into a few float32 buffers (fresh 2 MB temporaries cost page
faults), rotation terms with an exactly zero coefficient are skipped (world-aligned and yaw-only
poses), only magnified points get footprints, pixel indices are computed in float32 (exact below
2**24) with one cast, an empty target pixel decodes to a sentinel index, and the elementwise
projection and the final gathers run in two halves on two threads (numpy releases the GIL). The
result is the same as the straightforward formulation, bit for bit (tests/tour/legacy_warp.py is
the frozen original, tests/tour/speed_vs_legacy.py times both side by side).
"""

from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from engine import geometry
from engine.artifacts import Frame, InpaintRequest, Panorama, PinholeCamera
from engine.errors import ConfigError, InputError
from engine.stages import ViewSynthesizer
from plugins.viewsynth import ForwardWarpConfig

_LOW32 = np.int64(0xFFFFFFFF)
_POOL: ThreadPoolExecutor | None = None
_POOL_PID = -1


def _pool() -> ThreadPoolExecutor:
    """This process's two warp threads, kept between calls (starting threads per call cost a
    quarter of a 512x256 synthesis on a busy machine); re-created after a fork, whose child
    inherits the executor object but not its threads."""
    global _POOL, _POOL_PID
    if _POOL is None or _POOL_PID != os.getpid():
        _POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="doorway-warp")
        _POOL_PID = os.getpid()
    return _POOL


@functools.lru_cache(maxsize=8)
def _ray_tables(h: int, w: int) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Source ray components and the cosine of their latitude, per resolution (read-only)."""
    rays = geometry.equirect_ray_components(h, w)
    cos_s = np.sqrt(np.maximum(1 - rays[2] * rays[2], 0))
    cos_s.setflags(write=False)
    return rays, cos_s


@functools.lru_cache(maxsize=8)
def _point_index(n: int) -> np.ndarray:
    idx = np.arange(n, dtype=np.int64)
    idx.setflags(write=False)
    return idx


def _rotate_ray(R_row: np.ndarray, rays, r: np.ndarray, t: np.float32, out: np.ndarray, tmp: np.ndarray):
    """out = (R_row . ray) * r + t, summed left to right like the plain expression; exact zero
    coefficients (and t) are skipped: adding a zero product does not change a float."""
    first = True
    for c, comp in zip(R_row, rays, strict=True):
        if c == 0:
            continue
        if first:
            np.multiply(comp, c, out=out)
            first = False
        else:
            np.multiply(comp, c, out=tmp)
            out += tmp
    if first:
        out[:] = 0
    out *= r
    if t != 0:
        out += t
    return out


def project_points(range_map: np.ndarray, T_world_src: np.ndarray, T_world_tgt: np.ndarray,
                   width: int, max_footprint: int = 12) -> dict[str, np.ndarray]:
    """Per valid source pixel: continuous target pixel `u`, `v`, range from the target `dist`
    (these three arrays have one extra trailing element, the empty-pixel sentinel: u = v = dist = 0),
    the source pixel `idx` (None when every pixel is valid: the point index is the pixel), and for
    the magnified points only (`big`, indices) their footprint in target pixels `su`, `sv`
    (distance ratio, times the ratio of latitude cosines along rows, which is what blows up near
    the poles; clipped to `max_footprint`)."""
    h, w = range_map.shape
    rays, cos_s = _ray_tables(h, w)
    flat = range_map.reshape(-1)
    idx = None
    if (flat > 0).all():
        r = flat
    else:
        idx = np.flatnonzero(flat > 0)
        r, rays, cos_s = flat[idx], [a[idx] for a in rays], cos_s[idx]
    n = len(r)
    # source frame -> target frame: one rotation + translation
    R = (T_world_tgt[:3, :3].T @ T_world_src[:3, :3]).astype(np.float32)
    t = (T_world_tgt[:3, :3].T @ (T_world_src[:3, 3] - T_world_tgt[:3, 3])).astype(np.float32)
    bufs = np.empty((3, n + 1), np.float32)  # x -> u, y -> v, dist; last column: the sentinel
    bufs[:, n] = 0
    out = {"idx": idx, "u": bufs[0], "v": bufs[1], "dist": bufs[2]}
    # elementwise work in two halves on two threads (numpy releases the GIL in its loops)
    cuts = [0, n // 2, n] if n >= 2**16 else [0, n]
    args = [(slice(i0, i1), R, t, rays, r, cos_s, bufs, width, w, max_footprint)
            for i0, i1 in zip(cuts[:-1], cuts[1:], strict=True)]
    if len(args) > 1 and (os.cpu_count() or 1) > 1:
        parts = list(_pool().map(lambda a: _project_chunk(*a), args))
    else:
        parts = [_project_chunk(*a) for a in args]
    if max_footprint > 1:
        out["big"] = np.concatenate([p[0] + i0 for p, i0 in zip(parts, cuts, strict=False)])
        out["su"] = np.concatenate([p[1] for p in parts])
        out["sv"] = np.concatenate([p[2] for p in parts])
    return out


def _project_chunk(sel: slice, R, t, rays, r, cos_s, bufs, width: int, w: int, max_footprint: int):
    """project_points on the points `sel` (writes u, v, dist into `bufs`); the chunk's magnified
    points (local indices) and their footprints."""
    height = width // 2
    rays, r, cos_s = [a[sel] for a in rays], r[sel], cos_s[sel]
    x, y, dist = bufs[0, sel], bufs[1, sel], bufs[2, sel]
    n = len(r)
    z, tmp = np.empty(n, np.float32), np.empty(n, np.float32)
    _rotate_ray(R[0], rays, r, t[0], x, tmp)
    _rotate_ray(R[1], rays, r, t[1], y, tmp)
    _rotate_ray(R[2], rays, r, t[2], z, tmp)
    np.multiply(x, x, out=dist)
    np.multiply(y, y, out=tmp)
    dist += tmp
    np.multiply(z, z, out=tmp)
    dist += tmp
    np.sqrt(dist, out=dist)
    sin_t = tmp
    np.maximum(dist, np.float32(1e-9), out=sin_t)
    np.divide(z, sin_t, out=sin_t)
    np.clip(sin_t, -1.0, 1.0, out=sin_t)
    u = np.arctan2(y, x, out=x)
    u += np.float32(np.pi)
    u *= np.float32(width / (2 * np.pi))
    u -= np.float32(0.5)
    v = np.arcsin(sin_t, out=y)
    np.subtract(np.float32(np.pi / 2), v, out=v)
    v *= np.float32(height / np.pi)
    v -= np.float32(0.5)
    if max_footprint <= 1:
        return None
    mag_v = z  # z is no longer needed
    np.maximum(dist, np.float32(1e-6), out=mag_v)
    np.divide(r, mag_v, out=mag_v)
    mag_v *= np.float32(width / w)
    cos_t = sin_t
    np.multiply(sin_t, sin_t, out=cos_t)
    np.subtract(1, cos_t, out=cos_t)
    np.maximum(cos_t, np.float32(1e-4), out=cos_t)
    np.sqrt(cos_t, out=cos_t)
    mag_u = np.multiply(mag_v, cos_s)
    mag_u /= cos_t
    # a footprint floor(mag + 0.6) > 1 is the same test as mag + 0.6 >= 2
    mag_u += np.float32(0.6)
    mag_v += np.float32(0.6)
    big = np.flatnonzero((mag_u >= 2) | (mag_v >= 2))
    return (big, np.clip(np.floor(mag_u[big]), 1, max_footprint).astype(np.int64),
            np.clip(np.floor(mag_v[big]), 1, max_footprint).astype(np.int64))


def zbuffer(pix: list[np.ndarray], keys: list[np.ndarray], size: int, empty: int | None = None) -> np.ndarray:
    """Per target pixel the index of the nearest point landing there (`empty`'s low 32 bits, -1 by
    default, if none). Keys pack millimetre range above the point index, so np.minimum.at keeps the
    nearest point (ties: the lower index) in one unbuffered pass per list entry, no sort."""
    sentinel = np.iinfo(np.int64).max if empty is None else int(empty)
    buf = np.full(size, sentinel, np.int64)
    for p, k in zip(pix, keys, strict=True):
        np.minimum.at(buf, p, k)
    if empty is None:
        return np.where(buf == sentinel, -1, buf & _LOW32)
    buf &= _LOW32
    return buf


def _footprints(col, row, su, sv, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat target pixels of every su x sv footprint (centred on col, row, wrapping in longitude)
    and the point each belongs to; the footprint's first cell (its top-left corner) is left out,
    as the warp always did (the point's own pixel is written by the main pass)."""
    count = su * sv
    owner = np.repeat(np.arange(len(su)), count)
    start = np.cumsum(count) - count
    k = np.arange(int(count.sum())) - start[owner]
    keep = k > 0
    owner, k = owner[keep], k[keep]
    s = sv[owner]
    du, dv = k // s, k % s
    c = col[owner] - (su[owner] - 1) // 2 + du
    r = row[owner] - (s - 1) // 2 + dv
    np.clip(r, 0, height - 1, out=r)
    return r * width + c % width, owner


def warp(image: np.ndarray, range_map: np.ndarray, T_world_src: np.ndarray, T_world_tgt: np.ndarray,
         width: int | None = None, max_footprint: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(image HxWx3, range HxW, written HxW bool) of the source seen from the target pose. Each
    point writes a footprint of up to `max_footprint` x `max_footprint` target pixels sized by its
    magnification (1 = nearest pixel only)."""
    width = int(width or range_map.shape[1])
    height = width // 2
    pts = project_points(range_map, T_world_src, T_world_tgt, width, max_footprint)
    n = len(pts["dist"]) - 1
    dist = pts["dist"][:n]
    mm = np.multiply(dist, np.float32(1000.0))
    np.minimum(mm, np.float32(2**30), out=mm)
    key = mm.astype(np.int64)
    key <<= 32
    key |= _point_index(n)
    # pixel arithmetic in float32 (exact integers below 2**24), one cast at the end
    colf = np.rint(pts["u"][:n])
    colf[colf >= width] -= width  # u lies in [-0.5, width - 0.5] up to rounding: col % width
    colf[colf < 0] += width
    rowf = np.rint(pts["v"][:n])
    big = pts.get("big")
    if big is not None and len(big):  # footprints wrap and clip their own rows and columns
        fp_pix, owner = _footprints(colf[big].astype(np.int64), rowf[big].astype(np.int64),
                                    pts["su"], pts["sv"], width, height)
    if height * width >= 2**24:
        rowf, colf = rowf.astype(np.float64), colf.astype(np.float64)
    np.clip(rowf, 0, height - 1, out=rowf)
    rowf *= width
    rowf += colf
    pix, keys = [rowf.astype(np.int64)], [key]
    if big is not None and len(big):
        pix.append(fp_pix)
        keys.append(key[big[owner]])
    # an empty pixel decodes to point n: the sentinel with range 0 (larger than any real key)
    winner = zbuffer(pix, keys, height * width, empty=(np.int64(2**31 - 1) << 32) | n)
    written = winner != n
    src = winner if pts["idx"] is None else np.append(pts["idx"], 0)[winner]
    out_img = np.empty((height * width, 3), image.dtype)
    out_rng = np.empty(height * width, np.float32)
    flat_img = image.reshape(-1, 3)

    def gather(part: slice) -> None:  # np.take releases the GIL: two halves on two threads
        np.take(pts["dist"], winner[part], mode="clip", out=out_rng[part])
        np.take(flat_img, src[part], axis=0, mode="clip", out=out_img[part])  # holes: blanked next
        out_img[part][np.flatnonzero(~written[part])] = 0.0

    half = (height * width) // 2
    list(_pool().map(gather, [slice(0, half), slice(half, height * width)]))
    return out_img.reshape(height, width, 3), out_rng.reshape(height, width), written.reshape(height, width)


def fill_cracks(image: np.ndarray, range_map: np.ndarray, written: np.ndarray):
    """Unwritten pixels with >= 5 of 8 written neighbours take their neighbours' mean colour and
    nearest range; returns copies and the updated written flags. `image` must be 0 where not
    written (as `warp` leaves it), so its neighbour sums are the written neighbours' sums."""
    wf = written.astype(np.float32)
    kernel = np.ones((3, 3), np.float32)
    count = cv2.filter2D(wf, -1, kernel, borderType=cv2.BORDER_REFLECT) - wf
    crack = ~written & (count >= 5 - 1e-3)
    if not crack.any():
        return image, range_map, written
    summed = cv2.filter2D(image, -1, kernel, borderType=cv2.BORDER_REFLECT)
    img = image.copy()
    img[crack] = summed[crack] / count[crack][:, None]
    big = np.where(written, range_map, np.float32(1e9)).astype(np.float32, copy=False)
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

    def _warped(self, source: Panorama, pose: np.ndarray, cracks: bool = True):
        """(image, range, written) of the source at `pose`: warp, cracks (unless `cracks` is
        False), downsampling; no fill."""
        c = self.config
        if source.depth is None:
            raise InputError(f"view_synth/forward_warp: panorama '{source.name}' has no range depth; "
                             "run a pano_depth step first")
        geometry.check_depth(source.depth, f"panorama '{source.name}' depth")
        width = int(c.width or source.depth.shape[1])
        ss = max(1, int(c.supersample))
        image, rng, written = warp(source.image, source.depth, np.asarray(source.pose, float),
                                   np.asarray(pose, float), width * ss, c.max_footprint)
        for _ in range(int(c.crack_passes) if cracks else 0):
            image, rng, written = fill_cracks(image, rng, written)
        if ss > 1:
            image, rng, written = area_downsample(image, rng, written, width)
        return image, rng, written

    def synthesize(self, source: Panorama, pose: np.ndarray) -> Panorama:
        image, rng, written = self._warped(source, pose)
        holes = ~written
        image = self._fill(image, holes, pose, source.name)
        return Panorama(np.clip(image, 0, 1).astype(np.float32, copy=False), np.asarray(pose, float).copy(),
                        depth=rng.astype(np.float32, copy=False), mask=holes, name=f"{source.name}/warped",
                        room_id=source.room_id)

    def synthesize_blend(self, sources: list[Panorama], weights: list[float], pose: np.ndarray) -> np.ndarray:
        """Each source warped (no fill); per pixel the mean of the sources that wrote it, weighted
        by `weights` (+ 1/1000, so a source of weight 0 still counts where it alone sees); the
        pixels no source wrote are filled once, on the blend (one inpainting per frame, not one
        per source). Without supersampling the cracks are filled on the blend too: a gap one
        source leaves is mostly written by the other."""
        joint = max(1, int(self.config.supersample)) == 1
        acc, total = None, None
        for src, w in zip(sources, weights, strict=True):
            image, _, written = self._warped(src, pose, cracks=not joint)
            wv = np.where(written, np.float32(float(w) + 1e-3), np.float32(0.0))
            if acc is None:
                acc, total = image * wv[..., None], wv
            else:
                acc += image * wv[..., None]
                total += wv
        holes = total <= 0
        blend = (acc / np.maximum(total, 1e-6)[..., None]).astype(np.float32)
        blend[holes] = 0.0
        if joint:
            rng, written = np.zeros(holes.shape, np.float32), ~holes
            for _ in range(int(self.config.crack_passes)):
                blend, rng, written = fill_cracks(blend, rng, written)
            holes = ~written
        name = "+".join(s.name or "panorama" for s in sources)
        return np.clip(self._fill(blend, holes, pose, name), 0, 1).astype(np.float32, copy=False)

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
