"""`doorway bench panofloor`: density map, denoising and segmentation times of the panofloor flow.

One synthetic home (suite `homes` style, 6 rooms, one 1024x512 panorama per room) is generated,
then each stage is timed on it: the density map from the 6 panoramas (target <= 100 ms), the
`oracle` depth per panorama, the `classical` denoiser and the `classical` segmenter (target <= 1 s
per home). `--quick` uses 3 rooms at 512x256 (smoke runs).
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
    from flows.panofloor.density import density_maps

    rooms, width = (3, 512) if quick else (6, 1024)
    repeats = 2 if quick else opts.repeats
    source = _plugin("scene_source", "synthetic", seed=opts.seed, kind="home", rooms=rooms,
                     sequences={"count": 0}, panoramas={"per_room": 1, "width": width})
    home = source.load()
    panos = home.panoramas
    ranges, poses = [p.depth for p in panos], [p.pose for p in panos]
    res = BenchResult("panofloor")
    note = f"{len(panos)} panoramas {width}x{width // 2}, home seed {opts.seed}"
    t = median_time(lambda: density_maps(ranges, poses), repeats)
    res.add(f"density map (full + below-horizon) from {len(panos)} panoramas", t * 1e3, "ms",
            "<= 100 ms" if len(panos) == 6 and width == 1024 else "", t <= 0.1 if not quick else None,
            note)
    oracle = _plugin("pano_depth", "oracle")
    t = median_time(lambda: oracle.estimate(panos[0]), repeats)
    res.add("oracle depth per panorama", t * 1e3, "ms", "", None, f"{width}x{width // 2}")
    full, _ = density_maps([oracle.estimate(p) for p in panos], poses)
    denoiser = _plugin("denoiser", "classical")
    t = median_time(lambda: denoiser.denoise(full), repeats)
    res.add("classical denoiser", t * 1e3, "ms", "", None, "256x256")
    segmenter = _plugin("segmenter", "classical")
    clean = denoiser.denoise(full)
    t = median_time(lambda: segmenter.segment(clean), repeats)
    res.add("classical segmentation per home", t, "s", "<= 1 s", t <= 1.0, f"{rooms} rooms, oracle depth")
    return res
