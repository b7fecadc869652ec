"""Doors and windows predicted by another model (HorizonNet's `wall_features`: [u_start, u_end]
spans per kind, one JSON file per panorama; format and matching: plugins/panodepth/layout_json.py)
as per-pixel labels, so the panofloor flow places them like any labeller's (flows/panofloor/
openings.py).

A span gives only the columns. The rows labelled in those columns are the wall between two
heights above the floor: a door from the floor to `door_top`, a window from `window_bottom` to
`window_top`, at the column's wall distance from the same file's layout (its floor boundary or
corners, the camera `h` above the floor). The heights are assumed typical values, fitted to no
data; the flow uses the labels' columns and their range on the wall, so only the wall they lie
on matters for where an opening is placed. A span with u_start > u_end crosses the panorama's
seam.
"""

from __future__ import annotations

import numpy as np

from engine import geometry
from engine.artifacts import SEM, Panorama
from engine.errors import InputError
from engine.stages import PanoramaSemantics
from plugins.panodepth.layout_json import (camera_height, prediction_path, read_prediction, row_latitude,
                                           wall_distances)
from plugins.panosemantics import LayoutJsonSemanticsConfig


def span_columns(span: tuple[float, float], width: int) -> np.ndarray:
    """Bool mask of the columns (centres at (c + 0.5) / width) inside a [u_start, u_end] span."""
    u = (np.arange(width) + 0.5) / width
    s, e = (float(v) % 1.0 if v != 1.0 else 1.0 for v in span)
    return (u >= s) & (u <= e) if s <= e else (u >= s) | (u <= e)


class LayoutJsonSemantics(PanoramaSemantics):
    """See plugins.panosemantics.LayoutJsonSemanticsConfig."""

    Config = LayoutJsonSemanticsConfig

    def labels(self, panorama: Panorama) -> np.ndarray:
        c = self.config
        if c.openings_as not in ("door", "skip"):
            raise InputError(f"pano_semantics/layout_json: openings_as={c.openings_as!r}; use door or skip")
        h, w = panorama.image.shape[:2]
        geometry.check_equirect_shape(h, w, panorama.name or "panorama")
        pred = read_prediction(prediction_path(c.path, panorama.name))
        cam = camera_height(panorama, c.floor_z, "pano_semantics/layout_json")
        dist = wall_distances(pred, cam, w, c.boundary)
        lat = row_latitude(np.arange(h), h)[:, None]
        out = np.zeros((h, w), np.uint8)
        bands = {"window": (c.window_bottom, c.window_top), "door": (0.0, c.door_top)}
        kinds = [("window", "window"), ("door", "door")]
        if c.openings_as == "door":
            kinds.append(("opening", "door"))
        for kind, label in kinds:
            lo, hi = bands[label]
            low, high = np.arctan2(lo - cam, dist)[None, :], np.arctan2(hi - cam, dist)[None, :]
            rows = (lat >= low) & (lat <= high)
            for span in pred.spans.get(kind, []):
                cols = span_columns(span, w)
                out[rows & cols[None, :]] = SEM[label]
        return out
