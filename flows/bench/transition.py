"""`doorway bench transition`: Progressive Anchoring speed at 320x240 on the built-in pair.

Measured: video generation per frame; localization (SIFT on anchor and target, BF matching,
balanced PnP-RANSAC + LM) and volumetric blending (render at the estimated pose, depth estimate,
eq. 4 alignment, 3D filter, Laplacian blending) per generated frame, in three patterns:

* one anchor for several frames (frames 1-4 against the front keyframe; the anchor's SIFT comes
  from the localizer's feature cache after the first frame);
* one pass as the loop runs it on one thread: each localized frame is blended and becomes the
  next anchor, so every localization extracts SIFT on two new images;
* both passes of the first video as the loop runs them (forward and backward on two threads):
  the loop's localization + blending throughput, which the >= 10 frames/s target applies to;

and the wall time of the whole anchoring loop per sub-region (videos, passes, densification,
closing). Everything runs under the run's BLAS thread limit (`blas_threads`, engine.runner), as
`doorway run` does; the both-passes figure is also measured with the BLAS library's default
threads, interleaved with the limited repeats, to show what the limit is worth. Also the ratio-test matcher (engine.matching) against OpenCV's BFMatcher on 1000 x 1000
SIFT-like descriptors, side by side (their matches are identical: tests/engine/test_matching.py)."""

from __future__ import annotations

import argparse
import time

from flows.bench import BenchResult, median_time


def _setup(overrides: list[str]):
    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    from engine.registry import instantiate, registry
    from flows.transition.anchoring import pair_keyframes
    from flows.transition.base import update_with_base
    from flows.transition.composition import compose_scene, load_scene
    from flows.transition.keyframes import plan_base_view, plan_side_views, render_view
    from flows.transition.selection import select_keyframe

    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        cfg = compose("config", overrides=overrides)

    def plugin(slot):
        return instantiate(OmegaConf.select(cfg, slot), slot=slot)

    def section(key):
        return OmegaConf.to_object(cfg[key])

    renderer, inpainter, depth = plugin("renderer"), plugin("inpainter"), plugin("depth")
    comp = compose_scene(load_scene(plugin("scene_a")), load_scene(plugin("scene_b")),
                         {"structure": section("structure"), "layout": section("layout")})
    base = select_keyframe(render_view(plan_base_view(comp, section("keyframes")), comp, renderer),
                           comp, inpainter, depth, section("selection"))
    comp = update_with_base(comp, base, section("base"))
    views = plan_side_views(comp, renderer, section("keyframes"))
    selected = [select_keyframe(render_view(v, comp, renderer), comp, inpainter, depth, section("selection"))
                for v in views]
    tasks = pair_keyframes(selected, views, comp, section("keyframes"))
    return cfg, comp, tasks, renderer, depth, plugin("video"), plugin("localizer"), section("anchoring")


def _cpu_seconds() -> float:
    """User + system CPU time of this process (all threads); unlike wall time it does not grow
    when other processes or the hypervisor take the cores."""
    import os

    t = os.times()
    return t.user + t.system


def _cores() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def fresh(localizer):
    """The same localizer with nothing cached (each timed repeat starts cold)."""
    return type(localizer)(localizer.config)


def chained_pass(loop, localizer, frames, gt, anchor, order):
    """One pass on this thread, timing localization and blending apart. Returns (seconds
    localizing, seconds blending, frames attempted)."""
    t_loc = t_blend = 0.0
    n = 0
    for i in order:
        t0 = time.perf_counter()
        loc = localizer.localize(frames[i], anchor)
        t1 = time.perf_counter()
        t_loc += t1 - t0
        n += 1
        if not loc.success:
            break
        anchor = loop.make_anchor(frames[i], loc.pose)
        t_blend += time.perf_counter() - t1
    return t_loc, t_blend, n


def matching_rows(out: BenchResult, repeats: int) -> None:
    """engine.matching vs BFMatcher.knnMatch + Lowe's test, one thousand descriptors each side
    (integer-valued float32, as OpenCV's SIFT writes them)."""
    import cv2
    import numpy as np

    from engine.matching import ratio_test_matches

    rng = np.random.default_rng(0)
    q, t = (np.round(rng.random((1000, 128)) * 60).astype(np.float32) for _ in range(2))

    def opencv():
        return [p for p in cv2.BFMatcher(cv2.NORM_L2).knnMatch(q, t, k=2)
                if len(p) == 2 and p[0].distance < 0.75 * p[1].distance]

    ours = median_time(lambda: ratio_test_matches(q, t, 0.75), repeats=repeats * 5)
    theirs = median_time(opencv, repeats=repeats * 5)
    out.add("ratio-test matching, 1000 x 1000 descriptors, engine.matching", ours * 1e3, "ms")
    out.add("ratio-test matching, 1000 x 1000 descriptors, OpenCV BFMatcher", theirs * 1e3, "ms",
            note=f"{theirs / ours:.1f}x the time of engine.matching (same matches)")


def run(args: list[str], quick: bool = False) -> BenchResult:
    from engine.runner import blas_thread_limit

    ap = argparse.ArgumentParser(prog="doorway bench transition")
    ap.add_argument("overrides", nargs="*", help="config overrides (e.g. keyframes.width=640)")
    opts = ap.parse_args(args)
    from threadpoolctl import threadpool_info

    setup = _setup(opts.overrides)
    threads = int(setup[0].get("blas_threads", 0))
    library_default = max((i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"),
                          default=1)
    with blas_thread_limit(threads):
        return _measure(*setup, quick=quick, blas_threads=threads, library_default=library_default)


def _measure(cfg, comp, tasks, renderer, depth, video, localizer, params, *, quick: bool,
             blas_threads: int, library_default: int) -> BenchResult:
    from threadpoolctl import threadpool_limits

    from flows.transition.anchoring import _Loop, anchor_region

    w, h = int(cfg.keyframes.width), int(cfg.keyframes.height)
    out = BenchResult("transition")
    task = tasks[0]
    loop = _Loop(task, comp, video, localizer, depth, renderer, params, None)
    n = int(params["frames"])
    t0 = time.perf_counter()
    frames, gt = loop.generate(task.front.blended, task.rear.blended, n)
    out.add(f"video generation (blueprint), {w}x{h}", (time.perf_counter() - t0) / (n - 2) * 1e3,
            "ms/frame", note=f"{n - 2} inner frames")
    loop.make_anchor(frames[1], gt[1])  # warm caches (scene preparation) before timing
    front, rear = task.front.blended, task.rear.blended
    pairs = [(frames[i], front) for i in range(1, min(n - 1, 5))]
    repeats = 1 if quick else 3
    matching_rows(out, repeats)

    def one_anchor():
        loc = fresh(localizer)
        for q, a in pairs:
            loc.localize(q, a)

    def blend_all():
        for i, (q, _) in enumerate(pairs, start=1):
            loop.make_anchor(q, gt[i])

    t_one = median_time(one_anchor, repeats=repeats, warmup=0) / len(pairs)
    t_blend = median_time(blend_all, repeats=repeats, warmup=0) / len(pairs)
    out.add(f"localization (sift_pnp), {len(pairs)} frames against one anchor, {w}x{h}", t_one * 1e3,
            "ms/frame", note="the anchor's SIFT is cached after the first frame")
    out.add(f"volumetric blending (render + depth + align + filter + pyramid), {w}x{h}", t_blend * 1e3,
            "ms/frame")
    out.add(f"localization + blending, one anchor for {len(pairs)} frames, {w}x{h}", 1.0 / (t_one + t_blend),
            "frames/s", note="not the loop's pattern: there each anchor is a new blended frame")

    mid = (n - 1) // 2
    runs = [chained_pass(loop, fresh(localizer), frames, gt, front, range(1, mid + 1))
            for _ in range(repeats)]
    t_loc, t_bl, count = sorted(runs, key=lambda r: (r[0] + r[1]) / r[2])[len(runs) // 2]
    out.add(f"localization (sift_pnp), one pass, chained anchors, {w}x{h}", t_loc / count * 1e3, "ms/frame",
            note=f"{count} frames; two SIFT extractions per frame")
    out.add(f"localization + blending, one pass on one thread, {w}x{h}", count / (t_loc + t_bl), "frames/s")

    def both_passes():
        """(frames/s, CPU seconds of this process per frame)."""
        lp = _Loop(task, comp, video, fresh(localizer), depth, renderer, params, None)
        c0, t0 = _cpu_seconds(), time.perf_counter()
        lp.bidirectional(frames, gt, front, rear, 0)
        wall, cpu = time.perf_counter() - t0, _cpu_seconds() - c0
        return lp.attempted / wall, cpu / lp.attempted

    limited, default = [], []
    for _ in range(repeats):  # interleaved: both see the same machine load
        limited.append(both_passes())
        with threadpool_limits(limits=library_default, user_api="blas"):
            default.append(both_passes())
    fps, cpu = (sorted(r[k] for r in limited)[repeats // 2] for k in (0, 1))
    fps_default, cpu_default = (sorted(r[k] for r in default)[repeats // 2] for k in (0, 1))
    threads = "two threads" if params.get("concurrent_passes", True) else "one thread"
    out.add(f"localization + blending, forward + backward passes ({threads}), {w}x{h}", fps, "frames/s",
            ">= 10", fps >= 10, note=f"{n - 2} frames of the first video; blas_threads={blas_threads}")
    out.add(f"the same with the BLAS library's default ({library_default} threads), {w}x{h}",
            fps_default, "frames/s", note=f"blas_threads={blas_threads} is {fps / fps_default:.2f}x this")
    out.add(f"CPU time per frame, both passes, blas_threads={blas_threads}", cpu * 1e3, "ms",
            note=f"{_cores()} cores give at most {_cores() / cpu:.1f} frames/s at this CPU cost")
    out.add(f"CPU time per frame, both passes, BLAS default ({library_default} threads)",
            cpu_default * 1e3, "ms", note=f"{cpu_default / cpu:.2f}x the limited run's; idle "
            "OpenBLAS threads spin")
    for t in tasks[: 1 if quick else len(tasks)]:
        t0 = time.perf_counter()
        res = anchor_region(t, comp, video, fresh(localizer), depth, renderer, params)
        out.add(f"anchoring loop, sub-region {t.region}", time.perf_counter() - t0, "s",
                note=f"{len(res.localized)} frames localized, {res.videos} video(s)")
    return out
