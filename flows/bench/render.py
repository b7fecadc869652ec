"""`doorway bench render`: CPU renderer and TSDF integration speed on a built-in synthetic room.

Rows: end-to-end Mrays/s (rays generated, cast, shaded, labels gathered) for a 640x480 pinhole
and a 1024x512 panorama, the raw Embree cast of the same rays, the shaded frame's speed as a share
of that cast (frames and casts alternate, so both see the same load; the share is the median of
the per-pair ratios), the cast on one thread (how far threads scale on this machine), and TSDF
integration ms/frame at 320x240 with the `tsdf` reconstructor (skipped with a note when none is
installed). Notes give the CPU time per frame (both threads),
which a busy machine inflates less than the wall time. Plugins are reached through the registry,
as flows do.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from engine.artifacts import PinholeCamera
from engine.errors import UnknownPluginError
from engine.geometry import intrinsics_from_fov, look_at
from engine.registry import registry
from flows.bench import BenchResult, median_time

TARGET_MRAYS = 10.0
TARGET_SHARE = 0.75  # shaded frame speed / raw cast speed


def _timed(fn) -> tuple[float, float]:
    """(wall, CPU) seconds of one call."""
    c0, t0 = time.process_time(), time.perf_counter()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def side_by_side(frame, cast, repeats: int) -> tuple[list, list]:
    """Alternate `frame()` and `cast()` (order flipped every pair); their (wall, CPU) times."""
    frame(), cast()
    frames, casts = [], []
    for i in range(repeats):
        if i % 2:
            casts.append(_timed(cast))
            frames.append(_timed(frame))
        else:
            frames.append(_timed(frame))
            casts.append(_timed(cast))
    return frames, casts


def _cast_tensor(renderer, rays_cam: np.ndarray, pose: np.ndarray):
    import open3d as o3d

    R, o = pose[:3, :3].astype(np.float32), pose[:3, 3].astype(np.float32)
    rays = np.empty((rays_cam.shape[1], 6), np.float32)
    rays[:, :3], rays[:, 3:] = o, (R @ rays_cam).T
    return o3d.core.Tensor.from_numpy(rays)


def _plugin(stage: str, name: str, **values):
    cls = registry().get(stage, name).load_class()
    return cls(cls.Config(**values))


def _views(scene, n: int):
    """Eye-height views from the room's middle turning around it."""
    poly = np.asarray(scene.floorplan.rooms[0].polygon)
    c = poly.mean(axis=0)
    poses = []
    for k in range(n):
        a = 2 * np.pi * k / n
        eye = np.array([c[0], c[1], 1.5])
        poses.append(look_at(eye, eye + np.array([np.cos(a), np.sin(a), -0.1])))
    return poses


def run(args: list[str], quick: bool = False) -> BenchResult:
    parser = argparse.ArgumentParser(prog="doorway bench render")
    parser.add_argument("--seed", type=int, default=0, help="synthetic scene seed")
    parser.add_argument("--threads", type=int, default=0, help="ray-casting threads (0: all)")
    opts = parser.parse_args(args)
    repeats = 2 if quick else 9
    source = _plugin("scene_source", "synthetic", seed=opts.seed, sequences={"count": 0},
                     panoramas={"per_room": 0})
    scene = source.build_scene()[0]
    renderer = _plugin("renderer", "raycast", threads=opts.threads)
    result = BenchResult("render")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    note_scene = f"seed {opts.seed} room, {len(scene.mesh.faces)} triangles, load avg {load:.1f}"

    cam = PinholeCamera(intrinsics_from_fov(640, 480, np.radians(60)), 640, 480)
    poses = _views(scene, 4)
    renderer.render(scene, cam, poses[0])  # builds the Embree scene and bakes the textures
    prep = renderer.prepared(scene)
    pin_rays = _cast_tensor(renderer, renderer._pinhole_rays(cam), poses[0])
    frames, casts = side_by_side(lambda: renderer.render(scene, cam, poses[0]),
                                 lambda: prep.raycaster.cast_rays(pin_rays, nthreads=opts.threads),
                                 repeats)
    t = statistics.median(w for w, _ in frames)
    t_raw = statistics.median(w for w, _ in casts)
    share = statistics.median(c[0] / f[0] for f, c in zip(frames, casts, strict=True))
    mrays = 640 * 480 / t / 1e6
    cpu = statistics.median(c for _, c in frames) * 1e3
    cpu_raw = statistics.median(c for _, c in casts) * 1e3
    result.add("pinhole 640x480, shaded, end to end", mrays, "Mrays/s", f">= {TARGET_MRAYS:g}",
               mrays >= TARGET_MRAYS, note_scene + f"; CPU {cpu:.1f} ms per frame")
    result.add("pinhole 640x480 frame time", t * 1e3, "ms")
    result.add("pinhole 640x480, Embree cast only", 640 * 480 / t_raw / 1e6, "Mrays/s",
               note=f"the same rays; CPU {cpu_raw:.1f} ms per cast")
    result.add("pinhole shaded speed / cast speed", share, "x", f">= {TARGET_SHARE:g}",
               share >= TARGET_SHARE,
               note=f"median of {repeats} alternating pairs, range "
                    f"{min(c[0] / f[0] for f, c in zip(frames, casts, strict=True)):.2f}-"
                    f"{max(c[0] / f[0] for f, c in zip(frames, casts, strict=True)):.2f}; "
                    f"CPU ratio {cpu_raw / cpu:.2f}")

    if opts.threads != 1:  # how far Embree's threads scale here (the shaded frame's are the same)
        t_one = median_time(lambda: prep.raycaster.cast_rays(pin_rays, nthreads=1), repeats=repeats)
        result.add("pinhole 640x480, Embree cast only, one thread", 640 * 480 / t_one / 1e6, "Mrays/s",
                   note=f"the threaded cast is {t_one / t_raw:.2f}x as fast")

    renderer.render_panorama(scene, 1024, poses[0])
    pano_rays = _cast_tensor(renderer, renderer._rays[("equirect", 1024)], poses[0])
    frames, casts = side_by_side(lambda: renderer.render_panorama(scene, 1024, poses[0]),
                                 lambda: prep.raycaster.cast_rays(pano_rays, nthreads=opts.threads),
                                 repeats)
    t_pano = statistics.median(w for w, _ in frames)
    mrays_pano = 1024 * 512 / t_pano / 1e6
    cpu = statistics.median(c for _, c in frames) * 1e3
    cpu_raw = statistics.median(c for _, c in casts) * 1e3
    result.add("equirect 1024x512, shaded, end to end", mrays_pano, "Mrays/s",
               f">= {TARGET_MRAYS:g}", mrays_pano >= TARGET_MRAYS, f"CPU {cpu:.1f} ms per frame")
    result.add("equirect 1024x512, Embree cast only",
               1024 * 512 / statistics.median(w for w, _ in casts) / 1e6, "Mrays/s",
               note=f"CPU {cpu_raw:.1f} ms per cast; shaded / cast "
                    f"{statistics.median(c[0] / f[0] for f, c in zip(frames, casts, strict=True)):.2f}")

    try:
        recon = _plugin("reconstructor", "tsdf")
    except UnknownPluginError:
        result.add("TSDF integration 320x240", float("nan"), "ms/frame",
                   note="skipped: no 'tsdf' reconstructor plugin installed")
        return result
    small = PinholeCamera(intrinsics_from_fov(320, 240, np.radians(60)), 320, 240)
    frames = [renderer.render(scene, small, p) for p in _views(scene, 8 if not quick else 4)]
    recon.reconstruct(frames[:1])  # warm-up (imports, allocation)
    t_fuse = median_time(lambda: recon.reconstruct(frames), repeats=max(1, repeats // 2), warmup=0)
    result.add("TSDF integration 320x240", t_fuse / len(frames) * 1e3, "ms/frame",
               note=f"{len(frames)} frames per run, reconstructor defaults (incl. mesh extraction)")
    return result
