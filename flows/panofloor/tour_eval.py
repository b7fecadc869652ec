"""Evaluation of the tour half (PanoFloor Sec. 7.2, PNVS-like protocol).

View synthesis: from every node, `views` target positions per band — 0.2-0.3 m and 1.0-2.0 m in
random horizontal directions (seeded), kept only where the camera stays inside the node's room
(`margin` from its outline) and out of the ground-truth clutter — are synthesised by the
view_synth plugin from the node's panorama with the flow's predicted range (and, for reference,
with the ground-truth range) and compared with ground-truth renders of the scene by the renderer
slot: PSNR and SSIM (metric plugins) over the whole panorama, and the disoccluded fraction.

Paths: the planner's and the baseline's path-quality numbers per arc (disocclusion fraction,
minimum wall clearance, clutter and wall hits, wall crossings, length), summed or averaged
over the arcs of all homes.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from engine.artifacts import Metrics, Panorama, SceneData, failure_of, succeeded
from engine.settings import as_settings
from engine.stages import Metric, Renderer, ViewSynthesizer
from flows.panofloor.artifacts import HomeDepth
from flows.panofloor.paths import HomePaths
from flows.panofloor.settings import TourEvalSettings
from flows.panofloor.stereo import node_panorama, world_pose

BANDS = {"near": (0.2, 0.3), "far": (1.0, 2.0)}


def target_positions(centre: np.ndarray, room: Polygon, clutter, band: tuple[float, float], n: int,
                     rng: np.random.Generator, tries: int = 200) -> list[np.ndarray]:
    out = []
    for _ in range(tries):
        if len(out) == n:
            break
        a, d = rng.uniform(-np.pi, np.pi), rng.uniform(*band)
        p = centre + np.array([d * np.cos(a), d * np.sin(a), 0.0])
        pt = Point(p[:2])
        if room.contains(pt) and (clutter is None or not clutter.contains(pt)):
            out.append(p)
    return out


def synth_scores(scene: SceneData, depths: list[HomeDepth], synth: ViewSynthesizer,
                 renderer: Renderer, psnr: Metric, ssim: Metric, params, ctx) -> Metrics:
    """Step: view-synthesis scores of one home (`params`: the `panofloor.tour.eval` section)."""
    s = as_settings(params, TourEvalSettings)
    depth = depths[ctx.index]
    name = depth.name
    limit = s.max_homes
    if limit is not None and ctx.index >= limit:
        return Metrics()
    if scene.scene is None or scene.floorplan is None:
        return Metrics(unavailable={f"synth/{name}": "no scene to render ground truth from"})
    fp = scene.floorplan
    margin = s.margin
    rooms = {int(r.room_id): Polygon(np.asarray(r.polygon, float)).buffer(-margin) for r in fp.rooms}
    clutter = unary_union([Polygon(np.asarray(c, float)).buffer(0.1) for c in fp.clutter if len(c) >= 3]) \
        if fp.clutter else None
    rng = ctx.rng()
    scores: dict[str, list[float]] = {}
    for i, pano in enumerate(scene.panoramas):
        room = rooms.get(int(pano.room_id))
        if room is None or room.is_empty:
            continue
        src = node_panorama(scene, depth, i)
        src_gt = Panorama(pano.image, src.pose, depth=pano.depth, name=pano.name)
        width = pano.image.shape[1]
        for band, rangeband in BANDS.items():
            for p in target_positions(src.pose[:3, 3], room, clutter, rangeband,
                                      s.views, rng):
                pose = world_pose(p)
                gt = renderer.render_panorama(scene.scene, width, pose)
                for tag, source in (("", src), ("_gt_depth", src_gt if pano.depth is not None else None)):
                    if source is None:
                        continue
                    out = synth.synthesize(source, pose)
                    for metric in (psnr, ssim):
                        for k, v in metric.compute(out.image, gt.image).values.items():
                            scores.setdefault(f"synth/{band}/{k}{tag}", []).append(v)
                    if out.mask is not None:
                        scores.setdefault(f"synth/{band}/holes{tag}", []).append(float(out.mask.mean()))
                scores.setdefault(f"synth/{band}/views", []).append(1.0)
    values = {k: (float(np.sum(v)) if k.endswith("/views") else float(np.mean(v))) for k, v in scores.items()}
    return Metrics(values)


PATH_KEYS = ("disocclusion", "length", "clutter_hits", "wall_hits", "crosses_wall", "min_wall_clearance")


def path_summary(homes: list[HomePaths], prefix: str) -> Metrics:
    per = [p.cost for h in succeeded(homes) for p in h.paths]
    if not per:
        return Metrics(unavailable={prefix: "no arc was planned"})
    v = {f"{prefix}/arcs": float(len(per))}
    for k in PATH_KEYS:
        vals = np.array([c.get(k, np.nan) for c in per], float)
        v[f"{prefix}/{k}"] = float(np.nanmin(vals)) if k == "min_wall_clearance" else float(np.nanmean(vals))
    v[f"{prefix}/arcs_hitting_clutter"] = float(sum(c.get("clutter_hits", 0) > 0 for c in per))
    v[f"{prefix}/arcs_crossing_walls"] = float(sum(c.get("crosses_wall", 0) > 0 for c in per))
    v[f"{prefix}/arcs_trimmed"] = float(sum(c.get("trimmed", 0) > 0 for c in per))
    if any("time_s" in c for c in per):  # per planned arc (a way back reversed takes no planning)
        v[f"{prefix}/seconds_per_arc"] = float(np.mean([c["time_s"] for c in per if "time_s" in c]))
    return Metrics(v)


def reachable_nodes(graph) -> int:
    """Nodes a visitor can walk to along the arcs from the lowest node id (the start of a
    bridged tour)."""
    import networkx as nx

    if not graph.nodes:
        return 0
    g = nx.Graph()
    g.add_nodes_from(n.node_id for n in graph.nodes)
    g.add_edges_from((a.source, a.target) for a in graph.arcs)
    start = min(n.node_id for n in graph.nodes)
    return len(nx.node_connected_component(g, start))


def evaluate_tour(synth: list[Metrics], paths: list[HomePaths], baseline: list[HomePaths]) -> Metrics:
    out = Metrics()
    groups: dict[str, list[float]] = {}
    for m in synth:
        if failure_of(m):
            out.unavailable[f"synth/{m.name}"] = failure_of(m)
            continue
        out = Metrics(out.values, {**out.unavailable, **m.unavailable})
        for k, val in m.values.items():
            groups.setdefault(k, []).append(val)
    out.values.update({k: (float(np.sum(v)) if k.endswith("/views") else float(np.mean(v)))
                       for k, v in groups.items()})
    out = out.merged(path_summary(paths, "path/planner")).merged(path_summary(baseline, "path/baseline"))
    graphs = [h.graph for h in succeeded(paths) if h.graph is not None]
    out.values["tour/nodes"] = float(sum(len(g.nodes) for g in graphs))
    out.values["tour/reachable_nodes"] = float(sum(reachable_nodes(g) for g in graphs))
    # notes: what the graph left out or linked without the floorplan's support (bridges, doors
    # joining one room, arcs with no clear corridor), one per line of the tour's `unreachable`
    out.values["tour/unreachable"] = float(sum(len(g.unreachable) for g in graphs))
    for h in paths:
        if failure_of(h):
            out.unavailable[f"tour/{h.name}"] = failure_of(h)
    return out
