"""MCOP omnidirectional stereo per node (PanoFloor Sec. 5.2) and the media encodings.

Eyes sit on a head circle (radius 0.10 m) around the node. `views` panoramas are synthesised by
the view_synth plugin from the node's panorama (its predicted range) at eye positions
c + r (cos phi_k, sin phi_k, 0), phi_k = 2 pi k / views, all world-aligned (yaw 0). For an output
column looking at longitude theta, each eye takes that column from the view nearest its eye angle:
left theta + dtheta, right theta - dtheta, dtheta = atan2(IPD / 2, r) (~18 deg for 65 mm). Our
longitude turns counter-clockwise seen from above (engine.geometry), so the left eye is at
+dtheta; the seed's tool indexes columns the other way and writes it theta - dtheta. View k thus
serves a block of 360/views degrees to each eye, centred 2 dtheta apart: the slice it must cover is
2 dtheta + 360/views, so `slice_deg` (56) fixes views = ceil(360 / (slice_deg - 2 dtheta)) = 19.
Neighbouring slices are feathered: within `blend_deg` (6 deg) of longitude around the border
between two blocks the two views are cross-faded linearly, so the seams are ramps, not steps.
The pair is stored top-bottom, left eye on top. The mono panorama is the node's own photograph
turned world-aligned (yaw 0, like every frame of the tour) by resampling it along the pose's
rotation (bilinear, wrapping in longitude): no synthesis, so the viewer shows the real capture.

Resolution: `width` (default 512) caps the width the stereo pair is made at; a wider capture
is downscaled first (image by area, range by nearest pixel, so no depth is invented across an
edge), so that stereo costs what its output needs, not what the camera recorded: 19 views per
node, about 1.2 s of CPU per node at 512 and 6 s at 1024 (supersample 2; docs/tour.md). The mono
panorama needs no synthesis and keeps up to `mono_width` (default 2048) columns of the photo.
"""

from __future__ import annotations

import math
from dataclasses import field

import cv2
import numpy as np

from engine import geometry
from engine.artifacts import Panorama, SceneData, artifact
from engine.errors import DoorwayError
from engine.settings import as_settings
from engine.stages import ViewSynthesizer
from flows.panofloor.artifacts import HomeDepth
from flows.panofloor.settings import StereoSettings


@artifact
class HomeStereo:
    """JPEG bytes (uint8 arrays) per node: top-bottom stereo pairs and mono panoramas."""

    name: str
    stereo: list[np.ndarray] = field(default_factory=list)
    mono: list[np.ndarray] = field(default_factory=list)
    skipped: str = ""


def node_panorama(scene: SceneData, depth: HomeDepth, i: int, width: int | None = None) -> Panorama:
    """Panorama i with the flow's predicted range (what every synthesis starts from), downscaled
    to `width` when it is wider (image by area, range by nearest pixel)."""
    p = scene.panoramas[i]
    image, rng = p.image, depth.ranges[i]
    if width and int(width) < image.shape[1]:
        size = (int(width), int(width) // 2)
        image = cv2.resize(np.asarray(image, np.float32), size, interpolation=cv2.INTER_AREA)
        rng = cv2.resize(np.asarray(rng, np.float32), size, interpolation=cv2.INTER_NEAREST)
    return Panorama(image, np.asarray(depth.poses[i], float), depth=rng, name=p.name, room_id=p.room_id)


def world_aligned(image: np.ndarray, pose: np.ndarray, width: int | None = None) -> np.ndarray:
    """The panorama seen world-aligned (yaw 0) from its own position, `width` wide (default:
    its own): each output pixel's world direction, turned into the panorama's frame, samples
    the image bilinearly (wrapping in longitude). A pure rotation: nothing is synthesised. A
    yaw-only pose (gravity-aligned captures) is a shift of the columns by the yaw."""
    h, w = image.shape[:2]
    width = int(width or w)
    R = np.asarray(pose, float)[:3, :3]
    if width == w and abs(R[2, 2] - 1.0) < 1e-9:
        # output column u looks along world longitude L; the panorama sees L at L - yaw
        shift = np.arctan2(R[1, 0], R[0, 0]) / (2 * np.pi) * w  # columns
        k = int(np.floor(shift))
        f = np.float32(shift - k)
        a = np.roll(image, k, axis=1)
        b = np.roll(image, k + 1, axis=1)
        return np.clip(a + f * (b - a), 0, 1).astype(np.float32)
    rays = np.stack(geometry.equirect_ray_components(width // 2, width), axis=-1)
    local = rays.reshape(-1, 3) @ R  # R^T d for every ray d (rows)
    uv = geometry.dir_to_equirect(local, w, h).reshape(width // 2, width, 2).astype(np.float32)
    pad = 2
    padded = np.concatenate([image[:, -pad:], image, image[:, :pad]], axis=1).astype(np.float32)
    out = cv2.remap(padded, uv[..., 0] + pad, uv[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.clip(out, 0, 1).astype(np.float32)


def world_pose(position: np.ndarray) -> np.ndarray:
    return geometry.yaw_pose(np.asarray(position, float).reshape(3), 0.0)


def mcop_views(slice_deg: float, head_radius: float, ipd: float) -> tuple[int, float]:
    dtheta = math.atan2(ipd / 2.0, head_radius)
    block = math.radians(slice_deg) - 2 * dtheta
    if block <= 0:
        raise DoorwayError(f"stereo.slice_deg={slice_deg} is narrower than both eyes' offsets "
                           f"({math.degrees(2 * dtheta):.1f} deg); widen it")
    return int(math.ceil(2 * math.pi / block)), dtheta


def mcop_weights(width: int, n: int, dtheta: float, sign: float, blend_deg: float):
    """Per output column of one eye: the two views around its eye angle (k0, k1) and the weight of
    k1. A column takes the nearest view; within `blend_deg` of the border between two views'
    blocks the two are cross-faded linearly in longitude (feathering), so the seams between slices
    are ramps rather than steps (0: hard seams)."""
    lon, _ = geometry.equirect_to_lonlat(np.arange(width), np.zeros(width), width, width // 2)
    f = np.mod(lon + sign * dtheta, 2 * np.pi) / (2 * np.pi / n)  # eye angle in view steps
    base = np.floor(f)
    frac = f - base
    k0 = base.astype(int) % n
    band = math.radians(max(float(blend_deg), 0.0)) / (2 * np.pi / n)  # in view steps
    if band > 0:
        w1 = np.clip((frac - 0.5) / min(band, 1.0) + 0.5, 0.0, 1.0)
    else:
        w1 = (frac >= 0.5).astype(float)  # nearest view: np.rint's half-to-even aside
    return k0, (k0 + 1) % n, w1.astype(np.float32)


def mcop_pair(source: Panorama, synth: ViewSynthesizer, head_radius: float = 0.10,
              ipd: float = 0.065, slice_deg: float = 56.0,
              blend_deg: float = 6.0) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) world-aligned equirect images (float32 HxWx3) at the node; neighbouring
    slices cross-faded over `blend_deg` of longitude (see mcop_weights)."""
    n, dtheta = mcop_views(slice_deg, head_radius, ipd)
    centre = np.asarray(source.pose, float)[:3, 3]
    phis = 2 * np.pi * np.arange(n) / n
    views = [synth.synthesize(source, world_pose(centre + head_radius * np.array([np.cos(a), np.sin(a), 0.0])))
             for a in phis]
    h, w = views[0].image.shape[:2]
    stack = np.stack([v.image for v in views]).astype(np.float32)  # n x H x W x 3
    cols = np.arange(w)
    eyes = []
    for sign in (+1.0, -1.0):  # left eye at theta + dtheta, right at theta - dtheta
        k0, k1, w1 = mcop_weights(w, n, dtheta, sign, blend_deg)
        a, b = stack[k0, :, cols], stack[k1, :, cols]  # W x H x 3
        eye = a + w1[:, None, None] * (b - a)
        eyes.append(np.ascontiguousarray(eye.transpose(1, 0, 2)))
    return eyes[0], eyes[1]


def jpeg(image: np.ndarray, quality: int = 90) -> np.ndarray:
    bgr = cv2.cvtColor((np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8), cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    return buf.reshape(-1)


def stereo_home(scene: SceneData, depths: list[HomeDepth], synth: ViewSynthesizer, params,
                ctx) -> HomeStereo:
    """Step: the mono and MCOP stereo panoramas of one home (`params`: the
    `panofloor.tour.stereo` section)."""
    s = as_settings(params, StereoSettings)
    depth = depths[ctx.index]
    name = depth.name
    limit = s.max_homes
    if limit is not None and ctx.index >= limit:
        return HomeStereo(name, skipped=f"past tour.max_homes: the first {limit} homes get tour media")
    stereo, mono = [], []
    width, mono_width = s.width, s.mono_width
    for i in range(len(depth.ranges)):
        src = node_panorama(scene, depth, i, width)
        photo = scene.panoramas[i].image
        if mono_width and mono_width < photo.shape[1]:
            photo = cv2.resize(np.asarray(photo, np.float32), (mono_width, mono_width // 2),
                               interpolation=cv2.INTER_AREA)
        mono.append(jpeg(world_aligned(photo, src.pose), s.quality))
        left, right = mcop_pair(src, synth, s.head_radius, s.ipd, s.slice_deg, s.blend_deg)
        stereo.append(jpeg(np.concatenate([left, right], axis=0), s.quality))
    return HomeStereo(name, stereo, mono)
