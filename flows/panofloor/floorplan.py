"""Segmentation and the world-scaled floorplan.

The segmenter plugin works on the (denoised) density map and returns rooms and openings in metres
through the map's origin and metres-per-pixel; this module attaches the clutter outlines and the
ground truth, giving the floorplan the rest of the pipeline (navigation, paths) uses.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from engine.artifacts import succeeded
from engine.stages import FloorplanSegmenter
from flows.panofloor.artifacts import HomeClutter, HomeDensity, HomeDepth, HomeFloorplan, HomeMap


def segment_home(home: HomeMap, segmenter: FloorplanSegmenter, depths: list[HomeDepth],
                 ctx) -> HomeFloorplan:
    """The segmenter on the map; with the room outlines the depth stage gave (a layout
    estimator), through `segment_outlines`."""
    depth = depths[ctx.index]
    if depth.outlines:
        cams = np.array([T[:2, 3] for T in depth.poses], np.float64)
        floorplan = segmenter.segment_outlines(home.density, depth.outlines, cams)
    else:
        floorplan = segmenter.segment(home.density)
    return HomeFloorplan(home.name, floorplan, home.density)


def world_floorplan(home: HomeFloorplan, clutter: list[HomeClutter], densities: list[HomeDensity],
                    ctx) -> HomeFloorplan:
    floorplan = dataclasses.replace(home.floorplan, clutter=list(clutter[ctx.index].polygons))
    return HomeFloorplan(home.name, floorplan, home.density, densities[ctx.index].reference)


def record_floorplans(recorder, topic: str, homes) -> None:
    for h in succeeded(homes):
        if h.floorplan is not None:
            recorder.log_floorplan(f"{topic}/{h.name}", h.floorplan)
        if h.reference is not None:
            recorder.log_floorplan(f"{topic}/{h.name}/ground_truth", h.reference)
