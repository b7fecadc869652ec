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
The pair is stored top-bottom, left eye on top. The mono panorama is the node's own panorama
re-synthesised world-aligned (yaw 0), like every frame of the tour.
"""

from __future__ import annotations

import math
from dataclasses import field

import cv2
import numpy as np

from engine import geometry
from engine.artifacts import Panorama, SceneData, artifact
from engine.errors import DoorwayError
from engine.stages import ViewSynthesizer
from flows.panofloor.artifacts import HomeDepth


@artifact
class HomeStereo:
    """JPEG bytes (uint8 arrays) per node: top-bottom stereo pairs and mono panoramas."""

    name: str
    stereo: list[np.ndarray] = field(default_factory=list)
    mono: list[np.ndarray] = field(default_factory=list)
    error: str = ""
    skipped: str = ""


def node_panorama(scene: SceneData, depth: HomeDepth, i: int) -> Panorama:
    """Panorama i with the flow's predicted range (what every synthesis starts from)."""
    p = scene.panoramas[i]
    return Panorama(p.image, np.asarray(depth.poses[i], float), depth=depth.ranges[i],
                    name=p.name, room_id=p.room_id)


def world_pose(position: np.ndarray) -> np.ndarray:
    return geometry.yaw_pose(np.asarray(position, float).reshape(3), 0.0)


def mcop_views(slice_deg: float, head_radius: float, ipd: float) -> tuple[int, float]:
    dtheta = math.atan2(ipd / 2.0, head_radius)
    block = math.radians(slice_deg) - 2 * dtheta
    if block <= 0:
        raise DoorwayError(f"stereo.slice_deg={slice_deg} is narrower than both eyes' offsets "
                           f"({math.degrees(2 * dtheta):.1f} deg); widen it")
    return int(math.ceil(2 * math.pi / block)), dtheta


def mcop_pair(source: Panorama, synth: ViewSynthesizer, head_radius: float = 0.10,
              ipd: float = 0.065, slice_deg: float = 56.0) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) world-aligned equirect images (float32 HxWx3) at the node."""
    n, dtheta = mcop_views(slice_deg, head_radius, ipd)
    centre = np.asarray(source.pose, float)[:3, 3]
    phis = 2 * np.pi * np.arange(n) / n
    views = [synth.synthesize(source, world_pose(centre + head_radius * np.array([np.cos(a), np.sin(a), 0.0])))
             for a in phis]
    h, w = views[0].image.shape[:2]
    lon, _ = geometry.equirect_to_lonlat(np.arange(w), np.zeros(w), w, h)
    eyes = []
    for sign in (+1.0, -1.0):  # left eye at theta + dtheta, right at theta - dtheta
        k = np.rint(np.mod(lon + sign * dtheta, 2 * np.pi) / (2 * np.pi / n)).astype(int) % n
        stack = np.stack([v.image for v in views])  # n x H x W x 3
        eyes.append(stack[k, :, np.arange(w)].transpose(1, 0, 2).astype(np.float32))
    return eyes[0], eyes[1]


def jpeg(image: np.ndarray, quality: int = 90) -> np.ndarray:
    bgr = cv2.cvtColor((np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8), cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    return buf.reshape(-1)


def stereo_home(scene: SceneData, depths: list[HomeDepth], synth: ViewSynthesizer, params: dict,
                ctx) -> HomeStereo:
    depth = depths[ctx.index]
    name = depth.name
    if depth.error:
        return HomeStereo(name, error=depth.error)
    limit = params.get("max_homes")
    if limit is not None and ctx.index >= int(limit):
        return HomeStereo(name, skipped=f"tour media limited to the first {limit} homes (tour.max_homes)")
    stereo, mono = [], []
    try:
        for i in range(len(depth.ranges)):
            src = node_panorama(scene, depth, i)
            mono.append(jpeg(synth.synthesize(src, world_pose(src.pose[:3, 3])).image, params.get("quality", 90)))
            left, right = mcop_pair(src, synth, float(params.get("head_radius", 0.10)),
                                    float(params.get("ipd", 0.065)), float(params.get("slice_deg", 56.0)))
            stereo.append(jpeg(np.concatenate([left, right], axis=0), params.get("quality", 90)))
    except DoorwayError as err:
        return HomeStereo(name, error=str(err))
    return HomeStereo(name, stereo, mono)
