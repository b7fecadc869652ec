"""Writers of HorizonNet-format layout predictions for known rooms (the contract suite's fixture,
tests of the layout_json plugins and of `doorway eval floorplan` on the ZInD fixture)."""

from __future__ import annotations

import json
import os

import numpy as np

from engine import geometry
from engine.testing import samples
from plugins.panodepth.layout_json import column_longitudes, ray_polygon_distance


def write_horizonnet(path: str, polygon_local: np.ndarray, camera_height: float, ceiling_above: float,
                     width: int = 64, spans: dict | None = None) -> str:
    """A prediction file for a room `polygon_local` (Nx2 metres in the panorama's frame: x at
    longitude 0, y at +90 degrees) seen from its origin `camera_height` above the floor: the exact
    floor boundary per column, the floor and ceiling point of every corner, `spans` as given."""
    height = width // 2
    poly = np.asarray(polygon_local, float)
    d = ray_polygon_distance(poly, column_longitudes(width))
    boundary = (np.pi / 2 + np.arctan2(camera_height, d)) / np.pi * height - 0.5
    corners = []
    for x, y in poly:
        lon, dist = np.arctan2(y, x), float(np.hypot(x, y))
        u = (lon + np.pi) / (2 * np.pi)
        corners += [[u, 0.5 - np.arctan2(ceiling_above, dist) / np.pi],
                    [u, 0.5 + np.arctan2(camera_height, dist) / np.pi]]
    order = np.argsort([c[0] for c in corners[::2]], kind="stable")
    corners = [corners[2 * k + j] for k in order for j in (0, 1)]
    spans = spans or {}
    doc = {"predictions": {"image_width": width, "image_height": height,
                           "room_shape": {"corners_in_uv": corners,
                                          "raw_predictions": {"floor_boundary": boundary.tolist()}},
                           "wall_features": {k: [list(map(float, s)) for s in spans.get(k, [])]
                                             for k in ("door", "window", "opening")}}}
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w") as f:
        json.dump(doc, f)
    return path


def local_polygon(polygon_world: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """A world polygon (Nx2, metres) in a gravity-aligned panorama's frame."""
    pts = np.column_stack([np.asarray(polygon_world, float), np.zeros(len(polygon_world))])
    return geometry.transform_points(geometry.invert_pose(np.asarray(pose, float)), pts)[:, :2]


def horizonnet_fixture(tmp_dir: str) -> dict:
    """Predictions for the contract suite's sample panorama (engine.testing.samples): its box
    room seen from the room's centre, a door span facing +x."""
    pano = samples.panorama(32)
    h = samples.ROOM_HALF
    room = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    folder = os.path.join(str(tmp_dir), "horizonnet")
    cam = float(pano.pose[2, 3])
    write_horizonnet(os.path.join(folder, f"{pano.name}.json"), local_polygon(room, pano.pose), cam,
                     samples.ROOM_HEIGHT - cam, spans={"door": [(0.45, 0.55)], "window": [(0.7, 0.8)]})
    return {"path": folder}


def write_scene_predictions(scene, folder: str, width: int = 64, camera_height: float | None = None,
                            ceiling: float = 2.6) -> str:
    """Exact predictions for every panorama of a loaded scene with a ground-truth floorplan (the
    ZInD fixture): its room's outline, and the doors, windows of that room as spans, named like
    ZInD's files (the panorama name without `complete_room_<n>_`)."""
    from plugins.panodepth.layout_json import match_key

    rooms = {int(r.room_id): np.asarray(r.polygon, float) for r in scene.floorplan.rooms}
    for pano in scene.panoramas:
        if pano.room_id not in rooms:
            continue
        cam = float(pano.pose[2, 3]) if camera_height is None else camera_height
        spans: dict[str, list] = {}
        for o in scene.floorplan.openings:
            if pano.room_id not in o.rooms:
                continue
            local = local_polygon(np.asarray(o.segment, float), pano.pose)
            u = (np.arctan2(local[:, 1], local[:, 0]) + np.pi) / (2 * np.pi)
            s, e = sorted(u.tolist())
            if e - s > 0.5:  # across the seam: from the larger u round to the smaller
                s, e = e, s
            spans.setdefault("window" if o.kind == "window" else "door", []).append((s, e))
        write_horizonnet(os.path.join(folder, f"{match_key(pano.name)}.json"),
                         local_polygon(rooms[pano.room_id], pano.pose), cam, ceiling - cam, width, spans)
    return folder
