"""Evaluation: floorplan metrics on each home's density-map grid, depth metrics per panorama.

Ground-truth rooms and openings (metres) are mapped onto the pixel grid of the density map the
prediction was segmented from (its origin and metres-per-pixel), so the 10 px corner and opening
thresholds mean what they mean in RoomFormer/HEAT: pixels of a 256x256 map normalised per axis.
Doors and windows are also scored apart (`door_*`, `window_*`: the same opening match on one
kind at a time). `wall_error_m` is the mean distance in metres between the predicted and the
true room outlines, both ways (points every 5 cm along each, to the nearest outline of the
other), averaged over homes.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from engine.artifacts import DensityMap, Floorplan, Metrics, failure_of, succeeded
from engine.stages import Metric
from flows.panofloor.artifacts import HomeDepth, HomeFloorplan


def to_pixels(floorplan: Floorplan, grid: DensityMap) -> Floorplan:
    rooms = [dataclasses.replace(r, polygon=grid.to_pixels(r.polygon)) for r in floorplan.rooms]
    openings = [dataclasses.replace(o, segment=grid.to_pixels(o.segment)) for o in floorplan.openings]
    return Floorplan(rooms, openings, [grid.to_pixels(c) for c in floorplan.clutter],
                     floorplan.wall_thickness)


def of_kind(floorplan: Floorplan, kind: str) -> Floorplan:
    return dataclasses.replace(floorplan, openings=[o for o in floorplan.openings if o.kind == kind])


def wall_error(prediction: Floorplan, reference: Floorplan, step: float = 0.05) -> float | None:
    """Mean distance (metres) between the two floorplans' room outlines, both ways; None
    without rooms on either side."""
    import shapely
    from shapely.geometry import LinearRing
    from shapely.ops import unary_union

    def outline(fp):
        rings = [LinearRing(np.asarray(r.polygon, float)) for r in fp.rooms if len(r.polygon) >= 3]
        return unary_union(rings) if rings else None

    a, b = outline(prediction), outline(reference)
    if a is None or b is None:
        return None
    d = [shapely.distance(y, shapely.points(shapely.get_coordinates(shapely.segmentize(x, step))))
         for x, y in ((a, b), (b, a))]
    return float(0.5 * (np.mean(d[0]) + np.mean(d[1])))


def depth_scores(home: HomeDepth, metric: Metric) -> Metrics:
    """Step: the depth metric per panorama of one home, averaged over its panoramas."""
    if not home.gt_ranges:
        return Metrics(unavailable={"depth": "the scene source gives no ground-truth depth"})
    per = [metric.compute(p, g) for p, g in zip(home.ranges, home.gt_ranges, strict=True)]
    keys = sorted(set().union(*[m.values for m in per]))
    return Metrics({k: float(np.mean([m.values[k] for m in per if k in m.values])) for k in keys})


def evaluate(floorplans: list[HomeFloorplan], depths: list[Metrics], floorplan_metric: Metric) -> Metrics:
    """Flow metrics: floorplan P/R/F1 over the homes with ground truth (precision and recall
    averaged over homes, then F1), mean depth metrics, and one line per failed home."""
    unavailable = {f"home/{h.name}": failure_of(h) for h in floorplans if failure_of(h)}
    scored = []
    for h in succeeded(floorplans):
        if h.reference is None or not h.reference.rooms:
            unavailable[f"home/{h.name}/floorplan"] = "no ground-truth floorplan"
        else:
            scored.append(h)
    out = Metrics({}, unavailable)
    out = out.merged(floorplan_scores(scored, floorplan_metric)) if scored else \
        out.merged(Metrics(unavailable={"floorplan": "no home with a prediction and a ground-truth floorplan"}))
    out = out.merged(depth_means(depths))
    out.values["homes"] = float(len(floorplans))
    out.values["homes_failed"] = float(len(floorplans) - len(succeeded(floorplans)))
    return out


def floorplan_scores(homes: list[HomeFloorplan], floorplan_metric: Metric) -> Metrics:
    """Per home P / R / F1 and wall error, and the batch's `floorplan/*` scores, each on the
    home's density-map grid."""
    values, unavailable, walls = {}, {}, []
    preds = [to_pixels(h.floorplan, h.density) for h in homes]
    refs = [to_pixels(h.reference, h.density) for h in homes]
    for h, pred, ref in zip(homes, preds, refs, strict=True):
        per_home = floorplan_metric.compute(pred, ref)
        err = wall_error(h.floorplan, h.reference)
        if err is not None:
            walls.append(err)
            values[f"home/{h.name}/wall_error_m"] = err
        # per home P and R too: `doorway compare` bootstraps the flow's F1 of means from them
        for m in ("room", "corner", "angle", "opening"):
            for k in (f"{m}_precision", f"{m}_recall", f"{m}_f1"):
                if k in per_home.values:
                    values[f"home/{h.name}/{k}"] = per_home.values[k]
    agg = floorplan_metric.compute(preds, refs)
    values.update({f"floorplan/{k}": v for k, v in agg.values.items()})
    unavailable.update({f"floorplan/{k}": v for k, v in agg.unavailable.items()})
    for kind in ("door", "window"):
        pairs = [(of_kind(p, kind), of_kind(r, kind)) for p, r in zip(preds, refs, strict=True)
                 if any(o.kind == kind for o in r.openings)]
        if pairs:
            one = floorplan_metric.compute([p for p, _ in pairs], [r for _, r in pairs])
            values.update({f"floorplan/{kind}_{k.split('_', 1)[1]}": v for k, v in one.values.items()
                           if k.startswith("opening_")})
    if walls:
        values["floorplan/wall_error_m"] = float(np.mean(walls))
    return Metrics(values, unavailable)


def depth_means(depths: list[Metrics]) -> Metrics:
    """The depth metrics averaged over the homes that have them."""
    ok = [m for m in succeeded(depths) if m.values]
    if not ok:
        reasons = [r for m in succeeded(depths) for r in m.unavailable.values()]
        return Metrics(unavailable={"depth": reasons[0] if reasons else "no home has depth"})
    keys = sorted(set().union(*[m.values for m in ok]))
    return Metrics({f"depth/{k}": float(np.mean([m.values[k] for m in ok if k in m.values])) for k in keys})
