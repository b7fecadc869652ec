"""`doorway bench panofloor`: density map, denoising and segmentation times of the panofloor flow.

One synthetic home (suite `homes` style, 6 rooms, one 1024x512 panorama per room) is generated,
then each stage is timed on it: the density map from the 6 panoramas (target <= 100 ms), the
`oracle` depth per panorama, the `classical` denoiser, the trained `net` depth per panorama
(target <= 300 ms) and a 100-step `ldm` denoising, and the `classical` segmenter with its
defaults and with the `classical_walls` preset (target <= 1 s per home); then the tour half:
a `forward_warp` of one panorama to a pose 0.25 m away (z-buffer only, target <= 30 ms at
1024x512, and with crack filling + inpainting), `hermite_annealing` per arc on the
ground-truth doors (target <= 2 s), an MCOP stereo pair per node and transition-video frames per
second (two syntheses, blend, 2x bicubic, H.264) at 512x256 synthesis.
`--quick` uses 3 rooms at 512x256 (smoke runs).
"""

from __future__ import annotations

import argparse

from flows.bench import BenchResult, median_time


def _plugin(stage: str, name: str, **overrides):
    from engine.registry import registry

    cls = registry().get(stage, name).load_class()
    return cls(cls.Config(**overrides))


def run(args: list[str], quick: bool = False) -> BenchResult:
    parser = argparse.ArgumentParser(prog="doorway bench panofloor")
    parser.add_argument("--seed", type=int, default=3050, help="synthetic home seed")
    parser.add_argument("--repeats", type=int, default=5)
    opts = parser.parse_args(args)
    rooms, width = (3, 512) if quick else (6, 1024)
    repeats = 2 if quick else opts.repeats
    source = _plugin("scene_source", "synthetic", seed=opts.seed, kind="home", rooms=rooms,
                     sequences={"count": 0}, panoramas={"per_room": 1, "width": width})
    home = source.load()
    panos = home.panoramas
    ranges, poses = [p.depth for p in panos], [p.pose for p in panos]
    res = BenchResult("panofloor")
    note = f"{len(panos)} panoramas {width}x{width // 2}, home seed {opts.seed}"
    # the target row: 0.1 s a call, so a median of 15 (on a noisy machine 5 calls spread 70-110 ms)
    mapper = _plugin("density_map", "roomformer")
    t = median_time(lambda: mapper.maps(ranges, poses), max(repeats, 15))
    res.add(f"density map (full + below-horizon) from {len(panos)} panoramas", t * 1e3, "ms",
            "<= 100 ms" if len(panos) == 6 and width == 1024 else "", t <= 0.1 if not quick else None,
            note)
    oracle = _plugin("pano_depth", "oracle")
    t = median_time(lambda: oracle.estimate(panos[0]), repeats)
    res.add("oracle depth per panorama", t * 1e3, "ms", "", None, f"{width}x{width // 2}")
    full, _ = mapper.maps([oracle.estimate(p) for p in panos], poses)
    denoiser = _plugin("denoiser", "classical")
    t = median_time(lambda: denoiser.denoise(full), repeats)
    res.add("classical denoiser", t * 1e3, "ms", "", None, "256x256")
    learned_rows(res, panos, full, repeats, width)
    segmenter = _plugin("segmenter", "classical")
    clean = denoiser.denoise(full)
    t = median_time(lambda: segmenter.segment(clean), repeats)
    res.add("classical segmentation per home", t, "s", "<= 1 s", t <= 1.0, f"{rooms} rooms, oracle depth")
    from flows.train.segmenter import read_preset

    walls = _plugin("segmenter", "classical", **read_preset("classical_walls"))
    t = median_time(lambda: walls.segment(clean), repeats)
    res.add("segmentation per home, preset `classical_walls` (support snap, corner cuts, "
            "paired slants)", t, "s", "<= 1 s", t <= 1.0, f"{rooms} rooms, oracle depth")
    tour_rows(res, home, width, repeats, quick)
    return res


def learned_rows(res: BenchResult, panos, density, repeats: int, width: int) -> None:
    """The trained defaults on one CPU thread each: `net` depth per panorama (resize, network,
    upsample; target <= 300 ms at 1024x512), also with its wall head, and one `ldm` denoising of the 256x256 map at the
    seed's 100 steps. Without torch (the core install) the rows say so."""
    from engine.models import torch_installed

    if not torch_installed():
        res.add("net depth per panorama / ldm denoising", float("nan"), "ms", "", None,
                "torch not installed: pip install 'doorway[torch]'")
        return
    net = _plugin("pano_depth", "net", device="cpu")
    net.estimate(panos[0])  # load the weights outside the timing
    t = median_time(lambda: net.estimate(panos[0]), repeats)
    res.add("net depth per panorama", t * 1e3, "ms", "<= 300 ms" if width == 1024 else "",
            t <= 0.3 if width == 1024 else None, f"{width}x{width // 2}, 1 thread")
    # as +experiment=panofloor_net runs it: the wall head and the two map clean-ups
    walls = _plugin("pano_depth", "net", device="cpu", wall_head=True, flatten_floor=True,
                    drop_beyond=0.2)
    walls.estimate(panos[0])
    t = median_time(lambda: walls.estimate(panos[0]), repeats)
    res.add("net depth with the wall head per panorama", t * 1e3, "ms",
            "<= 300 ms" if width == 1024 else "", t <= 0.3 if width == 1024 else None,
            f"{width}x{width // 2}, 1 thread")
    labeller = _plugin("pano_semantics", "net", device="cpu")
    labeller.labels(panos[0])
    t = median_time(lambda: labeller.labels(panos[0]), repeats)
    res.add("net door / window labels per panorama", t * 1e3, "ms", "", None, f"{width}x{width // 2}, 1 thread")
    openings_row(res, panos, density, [labeller.labels(p) for p in panos], repeats)
    for steps in (100, 1):  # the seed's sampler length; the shipped weights' default (1)
        ldm = _plugin("denoiser", "ldm", device="cpu", steps=steps, threads=1)
        ldm.denoise(density)
        t = median_time(lambda ldm=ldm: ldm.denoise(density), max(1, min(repeats, 3)))
        res.add(f"ldm denoising, {steps} step{'s' if steps > 1 else ''}", t * 1e3, "ms", "", None,
                "256x256 map, CPU, 1 thread")


def openings_row(res: BenchResult, panos, density, labels, repeats: int) -> None:
    """The flow's `openings` step (the `labelled` placer: windows placed from the labels, doors
    checked) on the classical segmentation of the home, with its defaults."""
    placer = _plugin("openings", "labelled")
    floorplan = _plugin("segmenter", "classical").segment(density)
    ranges, poses = [p.depth for p in panos], [p.pose for p in panos]
    t = median_time(lambda: placer.place(floorplan, labels, ranges, poses), repeats)
    res.add("openings from labelled panoramas per home", t * 1e3, "ms", "", None,
            f"{len(panos)} panoramas, GT range")
    # doors from the labels too, as +experiment=panofloor_net runs it
    t = median_time(lambda: placer.place(floorplan, labels, ranges, poses, place_doors=True), repeats)
    res.add("openings per home, doors from the labels too", t * 1e3, "ms", "", None,
            f"{len(panos)} panoramas, GT range")


def tour_rows(res: BenchResult, home, width: int, repeats: int, quick: bool) -> None:
    import time

    import numpy as np

    from engine import geometry
    from engine.artifacts import GraphNode
    from flows.panofloor.stereo import mcop_pair
    from flows.panofloor.videos import blended_frame, encode_mp4

    panos = home.panoramas
    src = panos[0]
    target = geometry.yaw_pose(src.pose[:3, 3] + np.array([0.25, 0.0, 0.0]), 0.0)
    raw = _plugin("view_synth", "forward_warp", fill="none", crack_passes=0)
    t = median_time(lambda: raw.synthesize(src, target), repeats)
    res.add(f"forward warp {width}x{width // 2} (z-buffer, written flags)", t * 1e3, "ms",
            "<= 30 ms" if width == 1024 else "", t <= 0.03 if width == 1024 else None, "0.25 m move")
    synth = _plugin("view_synth", "forward_warp")
    t = median_time(lambda: synth.synthesize(src, target), repeats)
    res.add(f"view synthesis {width}x{width // 2} (+ cracks, inpainting)", t * 1e3, "ms", "", None,
            "forward_warp defaults")
    fp = home.floorplan
    by_room = {p.room_id: p for p in panos}
    doors = [o for o in fp.openings if o.kind == "door" and len(set(o.rooms)) == 2
             and all(r in by_room for r in o.rooms)][: 2 if quick else 4]
    planner = _plugin("path_planner", "hermite_annealing")
    times = []
    for door in doors:
        a, b = by_room[door.rooms[0]], by_room[door.rooms[1]]
        ctx = {"source_depth": a.depth, "source_pose": a.pose, "target_depth": b.depth, "target_pose": b.pose}
        start = time.perf_counter()
        planner.plan(GraphNode(0, a.pose[:3, 3], a.room_id), GraphNode(1, b.pose[:3, 3], b.room_id),
                     door, fp, ctx)
        times.append(time.perf_counter() - start)
    if times:
        t = float(np.median(times))
        res.add("hermite_annealing path optimisation per arc", t, "s", "<= 2 s", t <= 2.0,
                f"median of {len(times)} arcs, GT doors and depth")
    small = _plugin("view_synth", "forward_warp", width=512)
    t = median_time(lambda: mcop_pair(src, small), 1 if quick else 2)
    res.add("MCOP stereo pair per node (19 views)", t, "s", "", None, "512x256 per eye")
    if len(panos) > 1:
        b = panos[1]
        up = _plugin("upsampler", "bicubic")
        n = 10 if quick else 30
        start = time.perf_counter()
        frames = [up.upsample(blended_frame(src, b, (1 - f) * src.pose[:3, 3] + f * b.pose[:3, 3], f, small), 2)
                  for f in np.linspace(0, 1, n)]
        encode_mp4(frames, 30)
        t = time.perf_counter() - start
        res.add("transition video frames per second", n / t, "frames/s", "", None,
                "512x256 synthesis from both ends, 2x bicubic, H.264 1024x512")
