"""Steps: door / window / floor labels of every panorama (`pano_semantics`), and the openings
placed from them on the segmented floorplan by the `openings` stage (default `labelled`,
plugins/openings/labelled.py: windows from the labelled panoramas, doors they confirm or place).
With `pano_semantics=none` the floorplan is left as the segmenter made it."""

from __future__ import annotations

import dataclasses

import numpy as np

from engine.artifacts import SEM, Floorplan, SceneData, succeeded
from engine.errors import InputError
from engine.stages import OpeningsPlacer, PanoramaSemantics
from flows.panofloor.artifacts import HomeDepth, HomeFloorplan, HomeLabels

def label_home(scene: SceneData, labeller: PanoramaSemantics, depths: list[HomeDepth],
               ctx) -> HomeLabels:
    """The labeller on every panorama, with its predicted range (`labels_with_range`)."""
    name = scene.meta.get("home", scene.name)
    ranges = depths[ctx.index].mapped_ranges()
    out = []
    for i, pano in enumerate(scene.panoramas):
        labels = labeller.labels_with_range(pano, ranges[i]) if i < len(ranges) else \
            labeller.labels(pano)
        if labels is None:
            return HomeLabels(name)
        labels = np.asarray(labels)
        if labels.shape != pano.image.shape[:2]:
            raise InputError(f"{pano.name or i}: pano_semantics plugin returned labels of "
                             f"shape {labels.shape}, expected {pano.image.shape[:2]}")
        out.append(labels.astype(np.uint8))
    place = bool(scene.panoramas) and labeller.places_doors_for(scene.panoramas[0])
    return HomeLabels(name, labels=out, place_doors=place)


LABEL_COLOURS = {"door": (0.95, 0.55, 0.1), "window": (0.2, 0.5, 1.0), "floor": (0.35, 0.35, 0.35)}


def record_labels(recorder, topic: str, homes) -> None:
    """Each panorama's door / window / floor labels as a colour image (the rest black)."""
    for h in succeeded(homes):
        for i, labels in enumerate(h.labels):
            image = np.zeros(labels.shape + (3,), np.float32)
            for name, colour in LABEL_COLOURS.items():
                image[labels == SEM[name]] = colour
            recorder.log_image(f"{topic}/{h.name}/{i}", image)


def place_openings(home: HomeFloorplan, labels: list[HomeLabels], depths: list[HomeDepth],
                   placer: OpeningsPlacer, ctx) -> HomeFloorplan:
    lab, dep = labels[ctx.index], depths[ctx.index]
    if not lab.labels:
        return home
    if len(lab.labels) != len(dep.ranges):
        raise InputError(f"{home.name}: {len(lab.labels)} label maps for {len(dep.ranges)} depth maps")
    return dataclasses.replace(home, floorplan=labelled_openings(home.floorplan, lab, dep, placer))


def labelled_openings(floorplan: Floorplan, labels: HomeLabels, depth: HomeDepth,
                      placer: OpeningsPlacer) -> Floorplan:
    """The placer on one home's labels and depth, the range as the density map placed it
    (`mapped_ranges`); `doorway train segmenter` scores its settings through this too."""
    return placer.place(floorplan, labels.labels, depth.mapped_ranges(), depth.poses,
                        place_doors=labels.place_doors)
