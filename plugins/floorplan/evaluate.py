"""The `floorplan` metric: the RoomFormer/HEAT (MonteFloor lineage) floorplan evaluator.

Everything happens on the density-map pixel grid; `prediction` and `reference` are floorplans (or
lists of them, one per scene) whose coordinates are already pixels (col, row) of that grid.

- Predictions are post-processed like RoomFormer's: corners rounded to integer pixels, rooms kept
  only with >= 4 corners and an area >= 100 px^2.
- Rooms: GT rooms sorted by rasterised area, largest first; each picks the prediction with the best
  IoU = intersection / (union + 1), counted outside the ignore mask (the outer-wall band minus the GT
  rooms dilated 5x5), which must exceed 0.5. A prediction is a true positive if some GT picked it
  and, eroded 5x5, it shares no pixel with any other eroded prediction. P = TP / #pred, R = TP / #GT.
- Corners: only in true-positive rooms, against the first GT room that picked them: for each GT
  vertex the nearest predicted vertex, if not yet claimed, is a TP when within `corner_px` (10; the
  seed authors' older evaluator used 20). P over all predicted corners, R over all GT corners.
- Angles: for GT vertices whose nearest predicted vertex is within `corner_px`, the interior angles
  (both polygons brought to the same orientation) must differ by <= 5 degrees.
- Openings: for each GT segment the unclaimed prediction with the smallest summed endpoint distance
  over both orderings; a TP when the types agree and each endpoint is closer than `opening_px`.
- Precision and recall are averaged over scenes, then F1 = 2PR / (P + R).
"""

from __future__ import annotations

import cv2
import numpy as np

from engine.artifacts import Floorplan, Metrics, Opening, Room
from engine.errors import InputError
from engine.stages import Metric
from plugins.floorplan import FloorplanMetricConfig

GROUPS = ("room", "corner", "angle", "opening")


class FloorplanMetric(Metric):
    Config = FloorplanMetricConfig

    def compute(self, prediction, reference, mask: np.ndarray | None = None) -> Metrics:
        preds = prediction if isinstance(prediction, (list, tuple)) else [prediction]
        refs = reference if isinstance(reference, (list, tuple)) else [reference]
        if len(preds) != len(refs):
            raise InputError(f"floorplan metric: {len(preds)} predictions for {len(refs)} "
                             "references; give one prediction per scene")
        scores = [self.scene_scores(p, r, mask if len(preds) == 1 else None)
                  for p, r in zip(preds, refs, strict=True)]
        return aggregate(scores)

    def example_inputs(self):
        """(prediction, reference, mask) for the contract suite: a square room predicted 2 px off."""
        square = np.array([[40.0, 40.0], [200.0, 40.0], [200.0, 180.0], [40.0, 180.0]])
        door = Opening(np.array([[100.0, 40.0], [130.0, 40.0]]), "door")
        ref = Floorplan([Room(square, 0)], [door])
        pred = Floorplan([Room(square + 2.0, 0)], [Opening(door.segment + 2.0, "door")])
        return pred, ref, None

    # one scene ---------------------------------------------------------------------------------
    def scene_scores(self, prediction: Floorplan, reference: Floorplan,
                     ignore: np.ndarray | None = None) -> dict[str, float]:
        """Per-scene precision/recall: {"room_precision": ..., ...}; a key is missing where it
        is undefined (no GT openings, say)."""
        cfg = self.config
        size = cfg.size
        gt_polys = [np.rint(np.asarray(r.polygon, float)).astype(np.int32) for r in reference.rooms
                    if len(r.polygon) >= 3]
        pred_polys = [np.rint(np.asarray(r.polygon, float)).astype(np.int32)
                      for r in prediction.rooms]
        pred_polys = [p for p in pred_polys
                      if len(p) >= cfg.min_room_corners and abs(cv2.contourArea(p)) >= cfg.min_room_area_px]
        out: dict[str, float] = {}
        if gt_polys:
            out.update(self._rooms(gt_polys, pred_polys, size, ignore, reference))
        out.update(self._openings(prediction, reference))
        return out

    def _rooms(self, gt_polys, pred_polys, size, ignore, reference) -> dict[str, float]:
        cfg = self.config
        gt_maps = [fill(p, size) for p in gt_polys]
        order = sorted(range(len(gt_maps)), key=lambda i: -int(gt_maps[i].sum()))
        gt_polys = [gt_polys[i] for i in order]
        gt_maps = [gt_maps[i] for i in order]
        pred_maps = [fill(p, size) for p in pred_polys]
        if ignore is None:
            ignore = ignore_mask(gt_maps, size, cfg.wall_px, cfg.ignore_kernel)
        keep = ~ignore.astype(bool)

        gt2pred = []
        for g in gt_maps:
            best, best_iou = -1, 0.0
            for j, p in enumerate(pred_maps):
                inter = np.count_nonzero(keep & g & p)
                union = np.count_nonzero(keep & (g | p))
                iou = inter / (union + 1.0)
                if iou > best_iou and iou > cfg.room_iou:
                    best, best_iou = j, iou
            gt2pred.append(best)
        overlapping = overlaps(pred_maps, cfg.overlap_kernel)
        room_tp = [(j in gt2pred) and not overlapping[j] for j in range(len(pred_maps))]
        pred_gt = [gt2pred.index(j) if j in gt2pred else -1 for j in range(len(pred_maps))]

        corner_tp, angle_tp = [], []
        for j, poly in enumerate(pred_polys):
            c_flags = [False] * len(poly)
            a_flags = [False] * len(poly)
            if room_tp[j]:
                gt = gt_polys[pred_gt[j]]
                pa, ga = interior_angles(poly), interior_angles(gt)
                for gi, v in enumerate(gt):
                    dists = np.linalg.norm(poly - v[None], axis=1)
                    k = int(np.argmin(dists))
                    if not c_flags[k]:
                        c_flags[k] = bool(dists[k] <= cfg.corner_px)
                    if dists[k] <= cfg.corner_px:
                        a_flags[k] = bool(abs(pa[k] - ga[gi]) <= cfg.angle_deg)
            corner_tp += c_flags
            angle_tp += a_flags
        n_pred_corners = sum(len(p) for p in pred_polys)
        n_gt_corners = sum(len(p) for p in gt_polys)
        prec = lambda tp, n: sum(tp) / n if n else 0.0  # noqa: E731
        return {
            "room_precision": prec(room_tp, len(pred_polys)),
            "room_recall": sum(room_tp) / len(gt_polys),
            "corner_precision": prec(corner_tp, n_pred_corners),
            "corner_recall": sum(corner_tp) / n_gt_corners,
            "angle_precision": prec(angle_tp, n_pred_corners),
            "angle_recall": sum(angle_tp) / n_gt_corners,
        }

    def _openings(self, prediction: Floorplan, reference: Floorplan) -> dict[str, float]:
        cfg = self.config
        gts = [(np.asarray(o.segment, float), o.kind) for o in reference.openings]
        preds = [(np.asarray(o.segment, float), o.kind) for o in prediction.openings]
        if not gts:
            return {"opening_precision": 0.0} if preds else {}
        claimed = [False] * len(preds)
        tp = 0
        for g, kind in gts:
            best, best_cost, best_pair = -1, np.inf, None
            for j, (p, _) in enumerate(preds):
                if claimed[j]:
                    continue
                direct = np.linalg.norm(g - p, axis=1)
                swapped = np.linalg.norm(g - p[::-1], axis=1)
                pair = direct if direct.sum() <= swapped.sum() else swapped
                if pair.sum() < best_cost:
                    best, best_cost, best_pair = j, pair.sum(), pair
            if best >= 0 and preds[best][1] == kind and np.all(best_pair < cfg.opening_px):
                claimed[best] = True
                tp += 1
        return {"opening_precision": tp / len(preds) if preds else 0.0,
                "opening_recall": tp / len(gts)}


def fill(poly: np.ndarray, size: int) -> np.ndarray:
    m = np.zeros((size, size), np.uint8)
    cv2.fillPoly(m, [poly.reshape(-1, 1, 2)], 1)
    return m.astype(bool)


def ignore_mask(gt_maps: list[np.ndarray], size: int, wall_px: float, kernel: int) -> np.ndarray:
    """The outer-wall band around the GT rooms minus the GT rooms dilated by `kernel`."""
    union = np.zeros((size, size), np.uint8)
    for m in gt_maps:
        union |= m.astype(np.uint8)
    band = int(np.ceil(wall_px))
    outer = cv2.dilate(union, np.ones((2 * band + 1,) * 2, np.uint8)) & (1 - union)
    rooms = cv2.dilate(union, np.ones((kernel, kernel), np.uint8))
    return (outer > 0) & (rooms == 0)


def overlaps(maps: list[np.ndarray], kernel: int) -> list[bool]:
    """True for every prediction whose eroded mask shares a pixel with another eroded one."""
    k = np.ones((kernel, kernel), np.uint8)
    eroded = [cv2.erode(m.astype(np.uint8), k) > 0 for m in maps]
    flags = [False] * len(maps)
    for i in range(len(maps)):
        for j in range(i + 1, len(maps)):
            if np.any(eroded[i] & eroded[j]):
                flags[i] = flags[j] = True
    return flags


def interior_angles(poly: np.ndarray) -> np.ndarray:
    """Interior angle (degrees, in (0, 360)) at each vertex, independent of the vertex order's
    orientation: the polygon is first brought to positive signed area."""
    p = np.asarray(poly, float)
    area2 = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    sign = 1.0 if area2 >= 0 else -1.0
    to_prev = np.roll(p, 1, axis=0) - p
    to_next = np.roll(p, -1, axis=0) - p
    # positive orientation: the interior lies counter-clockwise from `to_next` to `to_prev`
    cross = to_next[:, 0] * to_prev[:, 1] - to_next[:, 1] * to_prev[:, 0]
    dot = np.sum(to_next * to_prev, axis=1)
    return np.degrees(np.arctan2(sign * cross, dot)) % 360.0


def aggregate(scores: list[dict[str, float]]) -> Metrics:
    """Average precision and recall over the scenes that define them, then F1 per group."""
    values, unavailable = {}, {}
    for group in GROUPS:
        ps = [s[f"{group}_precision"] for s in scores if f"{group}_precision" in s]
        rs = [s[f"{group}_recall"] for s in scores if f"{group}_recall" in s]
        if not rs:
            for key in ("precision", "recall", "f1"):
                unavailable[f"{group}_{key}"] = "no scene has ground-truth " + (
                    "openings" if group == "opening" else "rooms")
            continue
        p, r = float(np.mean(ps)) if ps else 0.0, float(np.mean(rs))
        values[f"{group}_precision"], values[f"{group}_recall"] = p, r
        values[f"{group}_f1"] = 2 * p * r / (p + r) if p + r > 0 else 0.0
    values["scenes"] = float(len(scores))
    return Metrics(values, unavailable)
