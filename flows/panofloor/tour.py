"""The tour export step: stages the encoded media of each home and hands graph + media to the
exporter plugin (`tour`: docs/tour.md). One home with media writes `<step>/tour/`; several write
`<step>/<home>/tour/`. Homes without media (failed, or past `tour.max_homes`) write nothing but a
line in `<step>/skipped.txt`."""

from __future__ import annotations

import os
import shutil

import numpy as np

from engine.artifacts import FileSet, failure_of
from engine.stages import Exporter
from flows.panofloor.export import safe_name
from flows.panofloor.paths import HomePaths
from flows.panofloor.stereo import HomeStereo
from flows.panofloor.videos import HomeVideos
from flows.view import install_viewer


def _write(path: str, data: np.ndarray) -> str:
    with open(path, "wb") as f:
        f.write(np.asarray(data, np.uint8).tobytes())
    return path


def left_out(paths, stereo, videos) -> str:
    """Why a home has no tour: its failure, or `tour.max_homes`; "" when it has one."""
    failed = [failure_of(x) for x in (paths, stereo, videos) if failure_of(x)]
    return failed[0] if failed else stereo.skipped or videos.skipped


def export_tour(paths: list[HomePaths], stereo: list[HomeStereo], videos: list[HomeVideos],
                exporter: Exporter, ctx) -> FileSet:
    os.makedirs(ctx.out_dir, exist_ok=True)
    ready = [i for i, home in enumerate(zip(paths, stereo, videos, strict=True)) if not left_out(*home)]
    files, skipped = [], []
    for i, (p, s, v) in enumerate(zip(paths, stereo, videos, strict=True)):
        if i not in ready:
            skipped.append(f"{p.name}: {left_out(p, s, v)}")
            continue
        home_dir = ctx.out_dir if len(ready) == 1 else os.path.join(ctx.out_dir, safe_name(p.name))
        staging = os.path.join(home_dir, "_media")
        os.makedirs(staging, exist_ok=True)
        media: dict[str, str] = {}
        for n in p.graph.nodes:
            k = n.node_id
            media[f"node/{k}/stereo"] = _write(os.path.join(staging, f"s{k}.jpg"), s.stereo[k])
            media[f"node/{k}/mono"] = _write(os.path.join(staging, f"m{k}.jpg"), s.mono[k])
        for arc, data, dur in zip(p.graph.arcs, v.videos, v.durations, strict=True):
            key = f"arc/{arc.source}_{arc.target}"
            media[f"{key}/video"] = _write(os.path.join(staging, f"{arc.source}_{arc.target}.mp4"), data)
            media[f"{key}/duration_s"] = repr(float(dur))
        out = exporter.export(p.graph, media, home_dir)
        shutil.rmtree(staging, ignore_errors=True)
        rel = os.path.relpath(home_dir, ctx.out_dir)
        files += [f if rel == "." else os.path.join(rel, f) for f in out.files]
        # the WebXR viewer goes next to every tour.json the exporter wrote (a flow's job, not
        # the exporter plugin's: the viewer bundle is project code, not a plugin's)
        for tour_json in {f for f in out.files if os.path.basename(f) == "tour.json"}:
            tour_dir = os.path.join(home_dir, os.path.dirname(tour_json))
            files += [os.path.relpath(str(w), ctx.out_dir) for w in install_viewer(tour_dir)]
    if skipped:
        with open(os.path.join(ctx.out_dir, "skipped.txt"), "w") as f:
            f.write("\n".join(skipped) + "\n")
        files.append("skipped.txt")
    return FileSet(files, root=ctx.out_dir)
