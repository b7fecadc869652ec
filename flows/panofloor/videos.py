"""360-degree transition videos per arc (PanoFloor Sec. 5.2): monoscopic world-aligned equirect
frames along the planned path at `fps`, moving at `speed` m/s, each synthesised from BOTH end
panoramas and blended by position (weight of the target = fraction of the path travelled; a pixel
one view leaves as a hole takes the other's), upsampled to `width` by the upsampler plugin when
that is larger than the synthesis width, encoded H.264 (libx264, yuv420p) in MP4 with PyAV.
A stretch the planner trimmed (a door one end cannot see) is a cut: no frames along it.
"""

from __future__ import annotations

import io
from dataclasses import field

import av
import numpy as np

from engine.artifacts import CameraPath, Panorama, SceneData, artifact
from engine.errors import ConfigError, DoorwayError
from engine.stages import Upsampler, ViewSynthesizer
from flows.panofloor.artifacts import HomeDepth
from flows.panofloor.paths import HomePaths
from flows.panofloor.stereo import node_panorama, world_pose

CUT_FACTOR = 4.0  # a pose step this many times the median step is a trimmed cut


@artifact
class HomeVideos:
    """MP4 bytes (uint8 arrays) and durations per arc of the home's graph (same order)."""

    name: str
    videos: list[np.ndarray] = field(default_factory=list)
    durations: list[float] = field(default_factory=list)
    frames: list[int] = field(default_factory=list)
    error: str = ""
    skipped: str = ""


def frame_positions(path: CameraPath, fps: float, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """(Fx3 positions, F fractions travelled) evenly spaced in time; cuts take no time."""
    xyz = np.stack([T[:3, 3] for T in path.poses])
    step = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    if len(step) == 0:
        return xyz, np.zeros(1)
    cut = step > CUT_FACTOR * max(float(np.median(step)), 1e-6)
    travel = np.concatenate([[0.0], np.cumsum(np.where(cut, 0.0, step))])
    total = travel[-1]
    n = max(2, int(round(total / speed * fps)) + 1)
    s = np.linspace(0.0, total, n)
    # positions: interpolate the sample index by travelled length, then the position by index
    idx = np.interp(s, travel, np.arange(len(xyz)), )
    lo = np.floor(idx).astype(int)
    hi = np.minimum(lo + 1, len(xyz) - 1)
    f = (idx - lo)[:, None]
    pos = np.where(cut[np.minimum(lo, len(cut) - 1)][:, None], xyz[lo], (1 - f) * xyz[lo] + f * xyz[hi])
    pos[0], pos[-1] = xyz[0], xyz[-1]
    return pos, s / total if total > 0 else np.zeros(n)


def blended_frame(a: Panorama, b: Panorama, position: np.ndarray, frac: float,
                  synth: ViewSynthesizer) -> np.ndarray:
    pose = world_pose(position)
    va, vb = synth.synthesize(a, pose), synth.synthesize(b, pose)
    wa = (1.0 - frac) * (1.0 - 0.999 * (va.mask if va.mask is not None else 0))
    wb = frac * (1.0 - 0.999 * (vb.mask if vb.mask is not None else 0))
    wa, wb = np.asarray(wa, np.float32)[..., None], np.asarray(wb, np.float32)[..., None]
    total = np.maximum(wa + wb, 1e-6)
    return ((wa * va.image + wb * vb.image) / total).astype(np.float32)


def encode_mp4(frames: list[np.ndarray], fps: float, crf: int = 23, preset: str = "veryfast") -> np.ndarray:
    """H.264 MP4 bytes of float RGB frames (even sizes)."""
    if "libx264" not in av.codecs_available:
        raise ConfigError("tour.video: this PyAV build has no libx264 encoder (av.codecs_available); "
                          "install the PyAV wheel, which bundles it")
    buf = io.BytesIO()
    with av.open(buf, "w", format="mp4") as container:
        stream = container.add_stream("libx264", rate=int(round(fps)))
        h, w = frames[0].shape[:2]
        stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
        stream.options = {"crf": str(crf), "preset": preset}
        for img in frames:
            rgb = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return np.frombuffer(buf.getvalue(), np.uint8).copy()


def videos_home(home: HomePaths, scenes: list[SceneData], depths: list[HomeDepth], synth: ViewSynthesizer,
                upsampler: Upsampler, params: dict, ctx) -> HomeVideos:
    if home.error:
        return HomeVideos(home.name, error=home.error)
    limit = params.get("max_homes")
    if limit is not None and ctx.index >= int(limit):
        return HomeVideos(home.name, skipped=f"tour media limited to the first {limit} homes (tour.max_homes)")
    scene, depth = scenes[ctx.index], depths[ctx.index]
    fps, speed = float(params.get("fps", 30)), float(params.get("speed", 1.0))
    width = int(params.get("width", 1024))
    if width % 4 or speed <= 0 or fps <= 0:
        raise ConfigError(f"tour.video: width {width} must be a multiple of 4, fps and speed > 0")
    videos, durations, counts = [], [], []
    try:
        for arc, path in zip(home.graph.arcs, home.paths):
            a, b = node_panorama(scene, depth, arc.source), node_panorama(scene, depth, arc.target)
            positions, fracs = frame_positions(path, fps, speed)
            frames = []
            for pos, frac in zip(positions, fracs):
                img = blended_frame(a, b, pos, float(frac), synth)
                factor = width // img.shape[1]
                if width > img.shape[1]:
                    img = upsampler.upsample(img, max(1, factor))
                frames.append(img)
            videos.append(encode_mp4(frames, fps, int(params.get("crf", 23))))
            durations.append(len(frames) / fps)
            counts.append(len(frames))
    except DoorwayError as err:
        return HomeVideos(home.name, error=str(err))
    return HomeVideos(home.name, videos, durations, counts)
