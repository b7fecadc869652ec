"""`doorway bench transition`: Progressive Anchoring speed at 320x240 on the built-in pair.

Measured: video generation per frame; localization (SIFT on the images not seen before, BF
matching, balanced PnP-RANSAC + LM, and, with carry_features, moving the query's features onto
the anchor blended from it) and
volumetric blending (render at the estimated pose, depth estimate, eq. 4 alignment, 3D filter,
Laplacian blending) per generated frame, in three patterns:

* one anchor for several frames (frames 1-4 against the front keyframe; the anchor's SIFT comes
  from the localizer's feature cache after the first frame);
* one pass as the loop runs it on one thread: each localized frame is blended and becomes the
  next anchor (extracted again, or carrying the frame's features with
  `localizer.carry_features=true`);
* both passes of the first video as the loop runs them (forward and backward on two threads):
  the loop's localization + blending throughput and CPU per frame, which the >= 20 frames/s and
  <= 80 ms targets apply to; side by side (interleaved repeats) with the BLAS library's default
  threads and with the other `carry_features` setting;

where the CPU of one frame goes (process CPU time, one thread, a chained pass); and the wall time
of the whole anchoring loop per sub-region (videos, passes, densification, closing). Everything
runs under the run's BLAS thread limit (`blas_threads`, engine.runner), as `doorway run` does.
Also the ratio-test matcher (engine.matching) against OpenCV's BFMatcher on 1000 x 1000
SIFT-like descriptors, side by side (their matches are identical: tests/engine/test_matching.py)."""

from __future__ import annotations

import argparse
import statistics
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


def fresh(localizer, **settings):
    """The same localizer (optionally with some settings changed) with nothing cached, so each
    timed repeat starts cold."""
    import dataclasses

    return type(localizer)(dataclasses.replace(localizer.config, **settings))


def extractions(localizer) -> int | None:
    """Images the localizer has extracted features from (its feature cache's misses), if it
    keeps such a count."""
    return getattr(getattr(localizer, "cache", None), "misses", None)


def chained_pass(loop, localizer, frames, gt, anchor, order):
    """One pass on this thread, timing localization (with carrying the frame's features onto the
    anchor made from it) and blending apart. Returns (seconds localizing, seconds blending,
    frames attempted)."""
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
        t2 = time.perf_counter()
        localizer.derived_anchor(frames[i], anchor)
        t_blend += t2 - t1
        t_loc += time.perf_counter() - t2
    return t_loc, t_blend, n


def cpu_breakdown(loop, localizer, frames, gt, anchor, order) -> dict[str, list[float]]:
    """Process CPU seconds per frame of each piece of a chained pass on this thread: feature
    extraction of the query and the anchor (when the localizer exposes `features`; the first
    step's anchor is the keyframe), the rest of the localizer's call, carrying features onto the
    new anchor, and the anchor's render, depth estimate and blend (as `_Loop.make_anchor` runs
    them)."""
    from engine.artifacts import SPACE_T
    from flows.transition.blending import volumetric_blend

    out: dict[str, list[float]] = {k: [] for k in ("extract", "localize", "carry", "render", "depth",
                                                   "blend")}

    def timed(key, fn, *args, **kw):
        c0 = time.process_time()
        value = fn(*args, **kw)
        out[key].append(time.process_time() - c0)
        return value

    P = loop.settings
    features = getattr(localizer, "features", None)  # sift_pnp: extraction timed on its own
    for i in order:
        if features is not None:  # the anchor's features come from the cache when it carried them
            c0 = time.process_time()
            features(frames[i].image)
            features(anchor.image)
            out["extract"].append(time.process_time() - c0)
        loc = timed("localize", localizer.localize, frames[i], anchor)
        if not loc.success:
            break
        if not P.blending:
            anchor = timed("blend", loop.make_anchor, frames[i], loc.pose)
            timed("carry", localizer.derived_anchor, frames[i], anchor)
            continue
        rendered = timed("render", loop.renderer.render, loop.composite.scene, frames[i].camera, loc.pose)
        est = timed("depth", loop.depth.estimate, frames[i])
        anchor = timed("blend", volumetric_blend, frames[i].image, est, rendered, loop.composite.boxes,
                       levels=P.levels, transition=rendered.space == SPACE_T)
        anchor.name = frames[i].name
        timed("carry", localizer.derived_anchor, frames[i], anchor)
    return out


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
    from omegaconf import OmegaConf
    from threadpoolctl import threadpool_limits

    from engine.registry import instantiate
    from engine.settings import as_settings
    from flows.transition.anchoring import _Loop, anchor_region
    from flows.transition.settings import AnchoringSettings

    w, h = int(cfg.keyframes.width), int(cfg.keyframes.height)
    out = BenchResult("transition")
    task = tasks[0]
    policy = instantiate(OmegaConf.select(cfg, "anchoring_policy"), slot="anchoring_policy")
    params = as_settings(params, AnchoringSettings)
    loop = _Loop(task, comp, video, localizer, depth, renderer, policy, params, None)
    n = params.frames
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
    runs = []
    for _ in range(repeats):
        lz = fresh(localizer)
        runs.append(chained_pass(loop, lz, frames, gt, front, range(1, mid + 1)) + (extractions(lz),))
    t_loc, t_bl, count, extracted = sorted(runs, key=lambda r: (r[0] + r[1]) / r[2])[len(runs) // 2]
    per = "" if extracted is None else f"; {extracted} images extracted for {count} frames and the keyframe"
    out.add(f"localization (sift_pnp), one pass, chained anchors, {w}x{h}", t_loc / count * 1e3, "ms/frame",
            note=f"{count} frames{per}")
    out.add(f"localization + blending, one pass on one thread, {w}x{h}", count / (t_loc + t_bl), "frames/s")

    parts: dict[str, list[float]] = {}
    for _ in range(repeats):
        for k, v in cpu_breakdown(loop, fresh(localizer), frames, gt, front, range(1, mid + 1)).items():
            parts.setdefault(k, []).extend(v)
    labels = {"extract": "SIFT extraction (the query; the anchor unless it carries its frame's features)",
              "localize": "localization without extraction (matching, PnP + gates)",
              "carry": "carrying the frame's features onto its anchor (optical flow)",
              "render": "render at the estimated pose", "depth": "depth estimate",
              "blend": "blending (align, 3D filter, feathering, pyramid)"}
    if not getattr(localizer.config, "carry_features", False):
        parts.pop("carry", None)  # a no-op call
    total = sum(statistics.median(v) for v in parts.values() if v)
    for k, label in labels.items():
        if parts.get(k):
            med = statistics.median(parts[k])
            out.add(f"CPU per frame, one thread: {label}", med * 1e3, "ms",
                    note=f"{100 * med / total:.0f} % of {total * 1e3:.0f} ms")

    carry = getattr(localizer.config, "carry_features", None)  # sift_pnp: the other setting side by side
    carry_settings = None if carry is None else {"carry_features": not carry}

    def both_passes(**settings):
        """(frames/s, CPU seconds of this process per frame, images extracted per frame)."""
        lz = fresh(localizer, **settings)
        lp = _Loop(task, comp, video, lz, depth, renderer, policy, params, None)
        c0, t0 = _cpu_seconds(), time.perf_counter()
        lp.policy_passes(frames, gt, front, rear, 0)
        wall, cpu = time.perf_counter() - t0, _cpu_seconds() - c0
        got = extractions(lz)
        return lp.attempted / wall, cpu / lp.attempted, (float("nan") if got is None else got / lp.attempted)

    limited, default, other = [], [], []
    for _ in range(repeats):  # interleaved: all see the same machine load
        limited.append(both_passes())
        with threadpool_limits(limits=library_default, user_api="blas"):
            default.append(both_passes())
        if carry_settings:
            other.append(both_passes(**carry_settings))

    def med(runs, k):
        return sorted(r[k] for r in runs)[len(runs) // 2]

    fps, cpu, per_frame = (med(limited, k) for k in (0, 1, 2))
    threads = "two threads" if params.concurrent_passes else "one thread"
    out.add(f"localization + blending, forward + backward passes ({threads}), {w}x{h}", fps, "frames/s",
            ">= 20", fps >= 20, note=f"{n - 2} frames of the first video; blas_threads={blas_threads}")
    out.add(f"CPU time per frame, both passes, blas_threads={blas_threads}", cpu * 1e3, "ms", "<= 80",
            cpu <= 0.080, note=f"{_cores()} cores give at most {_cores() / cpu:.1f} frames/s at this CPU cost")
    if per_frame == per_frame:
        out.add("SIFT extractions per generated frame, both passes", per_frame, "images",
                note="the two keyframes included")
    if other:
        fps_o, cpu_o, per_o = (med(other, k) for k in (0, 1, 2))
        what = ("carry_features=false (every anchor extracted)" if carry else
                "carry_features=true (anchors carry their frame's features)")
        out.add(f"the same with {what}, {w}x{h}", fps_o, "frames/s",
                note=f"{fps_o / fps:.2f}x the default's; {per_o:.2f} extractions per frame")
        out.add(f"CPU time per frame, both passes, carry_features={str(not carry).lower()}", cpu_o * 1e3, "ms",
                note=f"{cpu_o / cpu:.2f}x the default's")
    fps_default, cpu_default = med(default, 0), med(default, 1)
    out.add(f"the same with the BLAS library's default ({library_default} threads), {w}x{h}",
            fps_default, "frames/s", note=f"blas_threads={blas_threads} is {fps / fps_default:.2f}x this")
    out.add(f"CPU time per frame, both passes, BLAS default ({library_default} threads)",
            cpu_default * 1e3, "ms", note=f"{cpu_default / cpu:.2f}x the limited run's; idle "
            "OpenBLAS threads spin")
    for t in tasks[: 1 if quick else len(tasks)]:
        t0 = time.perf_counter()
        res = anchor_region(t, comp, video, fresh(localizer), depth, renderer, policy, params)
        out.add(f"anchoring loop, sub-region {t.region}", time.perf_counter() - t0, "s",
                note=f"{len(res.localized)} frames localized, {res.videos} video(s)")
    return out
