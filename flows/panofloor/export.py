"""Per-home outputs: raw and denoised density PNGs, the floorplan as JSON (metres) and as a plot
over the denoised density map, written into the step's folder of the run directory."""

from __future__ import annotations

import json
import os
import re

import cv2
import numpy as np

from engine.artifacts import FileSet, Floorplan, failure_of
from flows.panofloor.artifacts import HomeClutter, HomeDensity, HomeFloorplan, HomeMap
from flows.panofloor.density import density_image

ROOM_BGR, DOOR_BGR, WINDOW_BGR, CLUTTER_BGR, GT_BGR = (80, 220, 60), (0, 140, 255), (255, 160, 40), \
    (60, 60, 230), (200, 200, 200)


def safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "home"


def floorplan_json(home: HomeFloorplan) -> dict:
    fp: Floorplan = home.floorplan
    grid = home.density
    return {
        "home": home.name, "units": "metres", "frame": "world, z up",
        "rooms": [{"id": r.room_id, "label": r.label, "polygon": np.asarray(r.polygon).tolist()}
                  for r in fp.rooms],
        "openings": [{"kind": o.kind, "segment": np.asarray(o.segment).tolist(), "rooms": o.rooms,
                      "height_range": [float(z) for z in o.height_range]} for o in fp.openings],
        "clutter": [np.asarray(c).tolist() for c in fp.clutter],
        "density_grid": {"size": list(grid.density.shape), "origin": grid.origin,
                         "metres_per_pixel": grid.scale,
                         "pixel_to_world": "x = origin[0] + col * mpp[0], y = origin[1] + row * mpp[1]"},
    }


def plot(home: HomeFloorplan, clutter_mask: np.ndarray | None, upscale: int = 3) -> np.ndarray:
    """BGR plot: enhanced (sqrt) denoised density, clutter, GT rooms (grey), predicted rooms,
    doors and windows."""
    d = np.sqrt(np.clip(home.density.density, 0, 1))
    img = cv2.cvtColor(density_image(d), cv2.COLOR_GRAY2BGR)
    if clutter_mask is not None:
        img[clutter_mask] = (0.5 * img[clutter_mask] + 0.5 * np.array(CLUTTER_BGR)).astype(np.uint8)
    img = cv2.resize(img, None, fx=upscale, fy=upscale, interpolation=cv2.INTER_NEAREST)

    def px(points):
        return np.rint((home.density.to_pixels(points) + 0.5) * upscale - 0.5).astype(np.int32)

    if home.reference is not None:
        for r in home.reference.rooms:
            cv2.polylines(img, [px(r.polygon)], True, GT_BGR, 1, cv2.LINE_AA)
    for r in home.floorplan.rooms:
        cv2.polylines(img, [px(r.polygon)], True, ROOM_BGR, 2, cv2.LINE_AA)
    for o in home.floorplan.openings:
        a, b = px(o.segment)
        cv2.line(img, tuple(map(int, a)), tuple(map(int, b)),
                 DOOR_BGR if o.kind == "door" else WINDOW_BGR, 3, cv2.LINE_AA)
    return img


def export(floorplans: list[HomeFloorplan], densities: list[HomeDensity], denoised: list[HomeMap],
           clutter: list[HomeClutter], ctx) -> FileSet:
    os.makedirs(ctx.out_dir, exist_ok=True)
    files = []

    def out(rel: str) -> str:
        files.append(rel)
        return os.path.join(ctx.out_dir, rel)

    for fp, dens, den, clut in zip(floorplans, densities, denoised, clutter, strict=True):
        base = safe_name(fp.name)
        # the maps a home got before it failed are still written, beside its reason
        if not failure_of(dens):
            cv2.imwrite(out(f"{base}_density.png"), density_image(dens.density.density))
            cv2.imwrite(out(f"{base}_below.png"), density_image(dens.below.density))
        if not failure_of(den):
            cv2.imwrite(out(f"{base}_denoised.png"), density_image(den.density.density))
        if failure_of(fp):
            with open(out(f"{base}_error.txt"), "w") as f:
                f.write(failure_of(fp) + "\n")
            continue
        with open(out(f"{base}_floorplan.json"), "w") as f:
            json.dump(floorplan_json(fp), f, indent=1)
        cv2.imwrite(out(f"{base}_floorplan.png"), plot(fp, clut.mask))
    return FileSet(files, root=ctx.out_dir)
