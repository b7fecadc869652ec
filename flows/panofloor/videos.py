"""360-degree transition videos per arc (PanoFloor Sec. 5.2): monoscopic world-aligned equirect
frames along the planned path at `fps`, moving at `speed` m/s, each synthesised from BOTH end
panoramas and blended by position (weight of the target = fraction of the path travelled; a pixel
one view leaves as a hole takes the other's), upsampled to `width` by the upsampler plugin when
that is larger than the synthesis width, encoded H.264 (libx264, yuv420p) in MP4 with PyAV.
A stretch the planner trimmed (a door one end cannot see) is a cut: no frames along it.

Cost: each frame is one `synthesize_blend` of the two end panoramas (forward_warp fills only what
neither sees, once). The end panoramas are downscaled to `synth_width` first (a 2048-wide
capture would otherwise be warped at full size for a 512-wide frame). When an arc's way back
is the same path reversed (paths.py plans each node pair once), its frames are the same frames
in reverse order (the blend weights swap with the ends), so they are synthesised once and
encoded twice.
"""

from __future__ import annotations

import io
import itertools
from dataclasses import field

import av
import numpy as np

from engine.artifacts import CameraPath, Panorama, SceneData, artifact
from engine.errors import ConfigError
from engine.settings import as_settings
from engine.stages import Upsampler, ViewSynthesizer
from flows.panofloor.artifacts import HomeDepth
from flows.panofloor.paths import HomePaths
from flows.panofloor.settings import VideoSettings
from flows.panofloor.stereo import node_panorama, world_pose

CUT_FACTOR = 4.0  # a pose step this many times the median step is a trimmed cut


@artifact
class HomeVideos:
    """MP4 bytes (uint8 arrays) and durations per arc of the home's graph (same order)."""

    name: str
    videos: list[np.ndarray] = field(default_factory=list)
    durations: list[float] = field(default_factory=list)
    frames: list[int] = field(default_factory=list)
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
    """The frame at `position`, `frac` of the way from a to b (weights 1 - frac and frac)."""
    return synth.synthesize_blend([a, b], [1.0 - frac, frac], world_pose(position))


def encode_mp4(frames, fps: float, crf: int = 23, preset: str = "veryfast") -> np.ndarray:
    """H.264 MP4 bytes of RGB frames (float in [0, 1] or uint8; even sizes; any iterable)."""
    if "libx264" not in av.codecs_available:
        raise ConfigError("tour.video: this PyAV build has no libx264 encoder (av.codecs_available); "
                          "install the PyAV wheel, which bundles it")
    buf = io.BytesIO()
    frames = iter(frames)
    first = next(frames)
    with av.open(buf, "w", format="mp4") as container:
        stream = container.add_stream("libx264", rate=int(round(fps)))
        h, w = first.shape[:2]
        stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
        stream.options = {"crf": str(crf), "preset": preset}
        for img in itertools.chain([first], frames):
            rgb = img if img.dtype == np.uint8 else (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
            for packet in stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return np.frombuffer(buf.getvalue(), np.uint8).copy()


def is_reverse(path: np.ndarray | None, other: np.ndarray | None) -> bool:
    """Whether `other` (Kx3 positions) is `path` driven the other way."""
    return path is not None and other is not None and len(path) == len(other) \
        and bool(np.allclose(path, other[::-1], atol=1e-9))


def upsampled(frames, upsampler: Upsampler, width: int):
    """uint8 frames brought to `width` by the upsampler when it is wider (integer factor)."""
    for img in frames:
        if width > img.shape[1]:
            img = upsampler.upsample(img.astype(np.float32) / 255.0, max(1, width // img.shape[1]))
        yield img


def videos_home(home: HomePaths, scenes: list[SceneData], depths: list[HomeDepth], synth: ViewSynthesizer,
                upsampler: Upsampler, params, ctx) -> HomeVideos:
    """Step: the transition videos of one home (`params`: the `panofloor.tour.video` section)."""
    s = as_settings(params, VideoSettings)
    limit = s.max_homes
    if limit is not None and ctx.index >= limit:
        return HomeVideos(home.name, skipped=f"past tour.max_homes: the first {limit} homes get tour media")
    scene, depth = scenes[ctx.index], depths[ctx.index]
    fps, speed, width, synth_width = s.fps, s.speed, s.width, s.synth_width
    if width % 4 or speed <= 0 or fps <= 0:
        raise ConfigError(f"tour.video: width {width} must be a multiple of 4, fps and speed > 0")
    arcs = home.graph.arcs
    n = len(arcs)
    videos, durations, counts = [None] * n, [0.0] * n, [0] * n
    index = {(a.source, a.target): i for i, a in enumerate(arcs)}
    crf = s.crf
    for i, (arc, path) in enumerate(zip(arcs, home.paths, strict=True)):
        if videos[i] is not None:
            continue
        j = index.get((arc.target, arc.source))
        twin = j if j is not None and videos[j] is None and is_reverse(arc.path, arcs[j].path) else None
        a = node_panorama(scene, depth, arc.source, synth_width)
        b = node_panorama(scene, depth, arc.target, synth_width)
        positions, fracs = frame_positions(path, fps, speed)
        frames = [(np.clip(blended_frame(a, b, pos, float(frac), synth), 0, 1) * 255 + 0.5).astype(np.uint8)
                  for pos, frac in zip(positions, fracs, strict=True)]
        for k, order in ((i, frames), (twin, frames[::-1])):
            if k is None:
                continue
            videos[k] = encode_mp4(upsampled(order, upsampler, width), fps, crf)
            durations[k], counts[k] = len(frames) / fps, len(frames)
    return HomeVideos(home.name, videos, durations, counts)
