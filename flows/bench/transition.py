"""`doorway bench transition`: Progressive Anchoring speed at 320x240 on the built-in pair.

Measured: localization + volumetric blending per generated frame (SIFT on anchor and target, BF
matching, balanced PnP-RANSAC + LM, render at the estimated pose, depth estimate, eq. 4
alignment, 3D filter, Laplacian blending), video generation per frame, and the wall time of the
whole anchoring loop per sub-region (videos, passes, densification, closing)."""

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


def run(args: list[str], quick: bool = False) -> BenchResult:
    from flows.transition.anchoring import _Loop, anchor_region

    ap = argparse.ArgumentParser(prog="doorway bench transition")
    ap.add_argument("overrides", nargs="*", help="config overrides (e.g. keyframes.width=640)")
    opts = ap.parse_args(args)
    cfg, comp, tasks, renderer, depth, video, localizer, params = _setup(opts.overrides)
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
    anchor = task.front.blended
    pairs = [(frames[i], anchor) for i in range(1, min(n - 1, 5))]
    repeats = 1 if quick else 3

    def localize_all():
        for q, a in pairs:
            localizer.localize(q, a)

    def blend_all():
        for i, (q, _) in enumerate(pairs, start=1):
            loop.make_anchor(q, gt[i])

    t_loc = median_time(localize_all, repeats=repeats, warmup=0) / len(pairs)
    t_blend = median_time(blend_all, repeats=repeats, warmup=0) / len(pairs)
    fps = 1.0 / (t_loc + t_blend)
    out.add(f"localization (sift_pnp), {w}x{h}", t_loc * 1e3, "ms/frame")
    out.add(f"volumetric blending (render + depth + align + filter + pyramid), {w}x{h}", t_blend * 1e3, "ms/frame")
    out.add(f"localization + blending, {w}x{h}", fps, "frames/s", ">= 10", fps >= 10)
    for t in tasks[: 1 if quick else len(tasks)]:
        t0 = time.perf_counter()
        res = anchor_region(t, comp, video, localizer, depth, renderer, params)
        out.add(f"anchoring loop, sub-region {t.region}", time.perf_counter() - t0, "s",
                note=f"{len(res.localized)} frames localized, {res.videos} video(s)")
    return out
