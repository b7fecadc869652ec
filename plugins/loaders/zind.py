"""Zillow Indoor Dataset (ZInD) homes: `zind_data.json` + `panos/`.

Schema (zillow/zind data_organization.md): merger -> floor_<id> -> complete_room_<id> ->
partial_room_<id> -> pano_<id> -> {image_path, is_primary, camera_height, ceiling_height,
floor_plan_transformation{translation, rotation (degrees), scale}, layout_raw / layout_complete
{vertices, doors, windows, openings}}; scale_meters_per_coordinate -> floor_<id>.

Co-registration: layout coordinates are local to each panorama (camera at the origin, camera
height = 1 unit). ZInD maps them to the floor's global frame as p @ R * scale + translation with
R = [[cos r, sin r], [-sin r, cos r]] (row vectors; a counter-clockwise rotation by r), and
`scale_meters_per_coordinate` turns global coordinates into metres. Doorway's world = that frame
in metres, z up, floor at z = 0. Doors/windows/openings are triplets (left xy, right xy,
(bottom z, top z)) with z relative to the camera; heights become metres above the floor.

Panorama pose: ZInD puts azimuth theta = atan2(-x, y) of a local direction at column
(theta + pi) / 2pi * (W - 1); Doorway's column of longitude lon is (lon + pi) / 2pi * W - 0.5
with d = (cos lon, sin lon) in the panorama frame. They agree when the panorama frame's x axis is
the local +y axis, a proper rotation: yaw = r + pi/2, no image flip (the two pixel grids differ by
at most half a pixel). Position: the global translation in metres, at the camera height
(camera_height x scale x scale_meters_per_coordinate, or the config's camera_height).
"""

from __future__ import annotations

import os

import numpy as np

from engine.artifacts import Floorplan, Opening, Panorama, Room, SceneData
from engine.errors import InputError
from engine.geometry import check_equirect_shape, yaw_pose
from engine.stages import SceneSource
from plugins.loaders import ZindConfig
from plugins.loaders.files import (
    check_settings,
    matrix,
    number,
    positive,
    read_json,
    read_rgb,
    relative_path,
    require_dir,
)

WDO_KINDS = {"doors": "door", "windows": "window", "openings": "door"}
MERGE_DISTANCE = 0.25  # metres: one door annotated from both rooms is one opening


def _points(value, where: str) -> np.ndarray:
    """Finite local xy points (a list of [x, y]) from a layout field."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise InputError(f"{where}: not a list of numeric [x, y] points") from err
    if a.ndim != 2 or a.shape[1] != 2 or not np.isfinite(a).all():
        raise InputError(f"{where}: expected finite [x, y] points, got "
                         f"{'shape ' + str(a.shape) if np.isfinite(a).all() else 'NaN/inf'}")
    return a


class _Transform:
    def __init__(self, data: dict, smpc: float, where: str):
        where = f"{where}.floor_plan_transformation"
        missing = [k for k in ("translation", "rotation", "scale") if k not in data]
        if missing:
            raise InputError(f"{where}: needs translation [x, y], rotation (degrees) and scale; "
                             f"missing {', '.join(missing)}")
        r = np.radians(number(data["rotation"], f"{where}.rotation"))
        self.scale = positive(data["scale"], f"{where}.scale")
        self.translation = matrix(data["translation"], (2,), f"{where}.translation")
        self.rotation = r
        self.R = np.array([[np.cos(r), np.sin(r)], [-np.sin(r), np.cos(r)]])
        self.smpc = smpc

    def to_metres(self, local: np.ndarray) -> np.ndarray:
        return (np.asarray(local).reshape(-1, 2) @ self.R * self.scale + self.translation) * \
            self.smpc

    def length_to_metres(self, value: float) -> float:
        return float(value) * self.scale * self.smpc


def _ccw(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    return poly if area > 0 else poly[::-1].copy()


def _wdo(layout: dict, tf: _Transform, camera_height_units: float, where: str,
         openings_as: str) -> list[Opening]:
    out = []
    for key, kind in WDO_KINDS.items():
        if key == "openings" and openings_as == "skip":
            continue
        items = layout.get(key, [])
        if len(items) % 3:
            raise InputError(f"{where}.{key}: {len(items)} entries; ZInD stores each element as "
                             "3 entries (left xy, right xy, [bottom z, top z])")
        for i in range(0, len(items), 3):
            seg = tf.to_metres(_points(items[i:i + 2], f"{where}.{key}[{i}:{i + 2}]"))
            bottom, top = matrix(items[i + 2], (2,), f"{where}.{key}[{i + 2}] (bottom z, top z)")
            heights = [tf.length_to_metres(bottom + camera_height_units),
                       tf.length_to_metres(top + camera_height_units)]
            out.append(Opening(segment=seg, kind=kind, rooms=[], height_range=heights))
    return out


def _merge(openings: list[tuple[int, Opening]]) -> list[Opening]:
    merged: list[Opening] = []
    for room, op in openings:
        mid = op.segment.mean(axis=0)
        for m in merged:
            if m.kind == op.kind and np.linalg.norm(m.segment.mean(axis=0) - mid) < MERGE_DISTANCE:
                if room not in m.rooms:
                    m.rooms.append(room)
                break
        else:
            op.rooms = [room]
            merged.append(op)
    return merged


class ZindSource(SceneSource):
    """SceneData(floorplan=rooms/doors/windows in metres, panoramas=all panos of the floor with
    poses and images); meta: floor, scale, per-pano ids, ceiling heights."""

    Config = ZindConfig

    def load(self) -> SceneData:
        c = self.config
        check_settings(c, "zind")
        if c.layout not in ("complete", "raw"):
            raise InputError(f"zind: layout='{c.layout}'; use 'complete' or 'raw'")
        if c.openings_as not in ("door", "skip"):
            raise InputError(f"zind: openings_as='{c.openings_as}'; use 'door' or 'skip'")
        root = require_dir(c.path, "zind")
        jpath = os.path.join(root, "zind_data.json")
        tours = [] if os.path.isfile(jpath) else self.parts()
        if tours:
            raise InputError(f"zind: {root} is a folder of {len(tours)} tours, not one tour; the "
                             "panofloor flow runs each as a home, or set scene_source.path to one "
                             f"of them (e.g. {tours[0][1]['path']})")
        doc = read_json(jpath, "zind")
        for key in ("merger", "scale_meters_per_coordinate"):
            if not isinstance(doc, dict) or not isinstance(doc.get(key), dict):
                raise InputError(f"zind: '{jpath}' lacks the '{key}' object")
        floor, smpc = self._floor(doc, jpath)
        rooms, openings, panoramas, meta_panos = [], [], [], []
        room_of_complete: dict[int, int] = {}
        for ci, (cname, complete) in enumerate(sorted(doc["merger"][floor].items())):
            polygon = None
            for pname, partial in sorted(complete.items()):
                for kname, pano in sorted(partial.items()):
                    where = f"zind: {jpath} merger.{floor}.{cname}.{pname}.{kname}"
                    if not isinstance(pano, dict):
                        raise InputError(f"{where}: expected a panorama object")
                    tf = _Transform(pano.get("floor_plan_transformation") or {}, smpc, where)
                    cam_units = positive(pano.get("camera_height", 1.0), f"{where}.camera_height")
                    layout_key = f"layout_{c.layout}"
                    layout = pano.get(layout_key)
                    # as ZInD's own parser: a complete room's polygon comes from the first pano
                    # holding layout_complete; raw polygons from every primary pano
                    use = layout is not None and (
                        (c.layout == "complete" and polygon is None)
                        or (c.layout == "raw" and pano.get("is_primary", False)))
                    if use:
                        verts = _points(layout.get("vertices") or np.zeros((0, 2)),
                                        f"{where}.{layout_key}.vertices")
                        if len(verts) < 3:
                            raise InputError(f"{where}.{layout_key}.vertices: a room needs >= 3")
                        poly = _ccw(tf.to_metres(verts))
                        if c.layout == "complete":
                            polygon = poly
                        room_of_complete.setdefault(ci, len(rooms))
                        rooms.append(Room(poly, room_id=len(rooms),
                                          label=str(pano.get("label", "room"))))
                        openings += [(len(rooms) - 1, o) for o in
                                     _wdo(layout, tf, cam_units, f"{where}.{layout_key}",
                                          c.openings_as)]
                    panoramas.append(self._panorama(root, pano, tf, cam_units, where, ci,
                                                    f"{floor}_{cname}_{pname}_{kname}"))
                    meta_panos.append({"name": panoramas[-1].name,
                                       "is_primary": bool(pano.get("is_primary", False)),
                                       "ceiling_height_m": tf.length_to_metres(number(
                                           pano.get("ceiling_height", 0.0),
                                           f"{where}.ceiling_height", low=0.0))})
        for pano in panoramas:  # complete-room index -> id of that room's (first) polygon
            pano.room_id = room_of_complete.get(pano.room_id, -1)
        if not rooms:
            raise InputError(f"zind: {jpath} floor '{floor}' has no primary panorama with a "
                             f"layout_{c.layout}; try layout=raw or another floor")
        name = c.name or os.path.basename(os.path.normpath(root))
        return SceneData(name=name, panoramas=panoramas,
                         floorplan=Floorplan(rooms=rooms, openings=_merge(openings)),
                         meta={"format": "zind", "floor": floor,
                               "scale_meters_per_coordinate": smpc, "panoramas": meta_panos})

    def parts(self) -> list[tuple[str, dict]]:
        """One home per floor with a metric scale when `floor` is not set and the tour has
        several, and one per tour (and floor) when `path` is a folder of ZInD tours (ZInD's own
        layout: <tour id>/zind_data.json)."""
        root = self.config.path
        if not root or not os.path.isdir(root):
            return []
        if os.path.isfile(os.path.join(root, "zind_data.json")):
            floors = [] if self.config.floor else _scaled_floors(root)
            name = self.config.name or os.path.basename(os.path.normpath(root))
            return [(f"{name}_{f}", {"floor": f, "name": f"{name}_{f}"}) for f in floors] \
                if len(floors) > 1 else []
        out = []
        for tour in sorted(os.listdir(root)):
            folder = os.path.join(root, tour)
            if not os.path.isfile(os.path.join(folder, "zind_data.json")):
                continue
            floors = [self.config.floor] if self.config.floor else _scaled_floors(folder)
            for f in floors or [None]:
                name = tour if f is None or len(floors) == 1 else f"{tour}_{f}"
                out.append((name, {"path": folder, "floor": f, "name": name}))
        return out

    def _floor(self, doc: dict, jpath: str) -> tuple[str, float]:
        floors = sorted(doc["merger"])
        scales = doc["scale_meters_per_coordinate"]
        if self.config.floor:
            floor = self.config.floor
            if floor not in doc["merger"]:
                raise InputError(f"zind: {jpath} has no floor '{floor}'; floors: "
                                 f"{', '.join(floors)}")
            if scales.get(floor) is None:
                raise InputError(f"zind: {jpath} scale_meters_per_coordinate.{floor} is null: "
                                 "this floor cannot be put in metres; pick another floor")
            return floor, self._scale(scales, floor, jpath)
        for floor in floors:
            if scales.get(floor) is not None:
                return floor, self._scale(scales, floor, jpath)
        raise InputError(f"zind: {jpath} has no floor with a scale_meters_per_coordinate")

    @staticmethod
    def _scale(scales: dict, floor: str, jpath: str) -> float:
        return positive(scales[floor], f"zind: {jpath} scale_meters_per_coordinate.{floor}",
                        fix="metres per global coordinate; fix the file or pick another floor")

    def _panorama(self, root, pano, tf, cam_units, where, room_index, name) -> Panorama:
        import cv2

        c = self.config
        if "image_path" not in pano:
            raise InputError(f"{where}: missing 'image_path'")
        if c.load_images:
            path = os.path.join(root, relative_path(pano["image_path"], f"{where}.image_path"))
            image = read_rgb(path, where, "image_path")
            check_equirect_shape(*image.shape[:2], name=path)
            if c.pano_height and image.shape[0] != c.pano_height:
                image = cv2.resize(image, (2 * c.pano_height, c.pano_height),
                                   interpolation=cv2.INTER_AREA)
        else:
            h = c.pano_height or 64
            image = np.zeros((h, 2 * h, 3), np.float32)
        height = c.camera_height if c.camera_height is not None else \
            tf.length_to_metres(cam_units)
        position = np.append(tf.translation * tf.smpc, height)
        return Panorama(image=image, pose=yaw_pose(position, tf.rotation + np.pi / 2), name=name,
                        room_id=room_index)


def _scaled_floors(folder: str) -> list[str]:
    """The floors of a tour's zind_data.json that have a metric scale ([] when it cannot be read:
    loading the tour reports why)."""
    import json

    try:
        with open(os.path.join(folder, "zind_data.json")) as f:
            doc = json.load(f)
        scales = doc.get("scale_meters_per_coordinate") or {}
        return sorted(k for k in doc.get("merger") or {} if scales.get(k) is not None)
    except (OSError, ValueError, AttributeError):
        return []
