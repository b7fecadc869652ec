"""Structured3D scene folders: annotation_3d.json + 2D_rendering/<room>/panorama/.

Layout (bertjiazheng/Structured3D data_organization.md): junctions (3D, millimetres), lines,
planes (type floor/ceiling/wall), semantics (room types, door, window, outwall; each a list of
plane IDs), planeLineMatrix (plane x line) and lineJunctionMatrix (line x junction).

Rooms: like Structured3D's own floorplan tool (and RoomFormer's preprocessing), each room
semantic's floor plane gives the polygon: its lines' junction pairs walked into a cycle, x/y in
metres. Doors and windows: the junctions of all planes of the semantic; the segment is the
principal horizontal axis of those points, spanning their extent (the two faces of a wall
collapse onto the mid line), heights = z extent; a door/window belongs to the rooms whose
outline lies within `door_room_distance`.

Panoramas: camera_xyz.txt is the camera centre in mm; the camera is gravity aligned. Structured3D
(misc/panorama.py) maps column c to azimuth u = (c + 0.5) / W 2pi - pi with horizontal direction
(sin u, cos u) in world x/y, row r to elevation pi/2 - (r + 0.5) / H pi: the opposite sense of
rotation to Doorway's equirect convention. The image and depth are therefore flipped left-right
and the panorama frame yawed by +pi/2, which makes every pixel's ray identical. (RoomFormer's
point-cloud script drops the +0.5: half a pixel off.) depth.png is range in mm (0 = no reading).
"""

from __future__ import annotations

import os

import numpy as np

from engine.artifacts import Floorplan, Opening, Panorama, Room, SceneData
from engine.errors import InputError
from engine.geometry import check_equirect_shape, yaw_pose
from engine.stages import SceneSource
from plugins.loaders import Structured3dConfig
from plugins.loaders.files import (
    check_settings,
    read_depth,
    read_json,
    read_rgb,
    require_dir,
    require_file,
)

NOT_ROOMS = {"door", "window", "outwall"}
MM = 0.001


def _cycle(pairs: list[tuple[int, int]]) -> list[int]:
    """The longest closed walk through an edge list (junction pairs) as an ordered vertex list."""
    adj: dict[int, list[int]] = {}
    for a, b in pairs:
        adj.setdefault(a, []).append(b)
        adj.setdefault(b, []).append(a)
    seen, best = set(), []
    for start in adj:
        if start in seen:
            continue
        loop, prev, cur = [start], None, start
        while True:
            seen.add(cur)
            nxt = [n for n in adj[cur] if n != prev]
            if not nxt or nxt[0] == start:
                break
            prev, cur = cur, nxt[0]
            if cur in loop:
                break
            loop.append(cur)
        if len(loop) > len(best):
            best = loop
    return best


def _ccw(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    return poly if np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0 else poly[::-1].copy()


class _Annotation:
    def __init__(self, doc: dict, path: str):
        self.path = path
        for key in ("junctions", "planes", "semantics", "planeLineMatrix", "lineJunctionMatrix"):
            if key not in doc:
                raise InputError(f"structured3d: '{path}' lacks '{key}'")
        self.junctions = self._junctions(doc["junctions"]) * MM
        try:
            self.plane_lines = np.asarray(doc["planeLineMatrix"], dtype=bool)
            self.line_junctions = np.asarray(doc["lineJunctionMatrix"], dtype=bool)
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(f"structured3d: '{path}' has a malformed planeLineMatrix or "
                             f"lineJunctionMatrix ({type(err).__name__}: {err})") from err
        if self.plane_lines.ndim != 2 or self.line_junctions.ndim != 2 or \
                self.plane_lines.shape[1] != self.line_junctions.shape[0] or \
                self.line_junctions.shape[1] != len(self.junctions):
            raise InputError(f"structured3d: '{path}' planeLineMatrix {self.plane_lines.shape} / "
                             f"lineJunctionMatrix {self.line_junctions.shape} do not match "
                             f"{len(self.junctions)} junctions")
        self.planes = doc["planes"]
        self.semantics = self._semantics(doc["semantics"])

    def _junctions(self, items) -> np.ndarray:
        """Nx3 finite junction coordinates (mm)."""
        if not isinstance(items, list):
            raise InputError(f"structured3d: '{self.path}' junctions: expected a list")
        out = np.zeros((len(items), 3))
        for i, j in enumerate(items):
            xyz = j.get("coordinate") if isinstance(j, dict) else None
            try:
                out[i] = np.asarray(xyz, dtype=np.float64).reshape(3)
            except (TypeError, ValueError) as err:
                raise InputError(f"structured3d: '{self.path}' junctions[{i}].coordinate = "
                                 f"{xyz!r}: expected [x, y, z] in millimetres") from err
            if not np.isfinite(out[i]).all():
                raise InputError(f"structured3d: '{self.path}' junctions[{i}].coordinate = "
                                 f"{xyz!r}: expected finite [x, y, z] in millimetres")
        return out

    def _semantics(self, items) -> list[tuple[str, int, list[int]]]:
        """(type, ID, plane IDs) of each semantic, every field checked."""
        if not isinstance(items, list):
            raise InputError(f"structured3d: '{self.path}' semantics: expected a list")
        out = []
        for i, sem in enumerate(items):
            where = f"structured3d: '{self.path}' semantics[{i}]"
            if not isinstance(sem, dict):
                raise InputError(f"{where} = {sem!r}: expected an object with type, ID, planeID")
            pids = sem.get("planeID", [])
            if not isinstance(pids, list) or not all(
                    isinstance(p, int) and not isinstance(p, bool) for p in pids):
                raise InputError(f"{where}.planeID = {pids!r}: expected a list of plane indices")
            sid = sem.get("ID", -1)
            if not isinstance(sid, int) or isinstance(sid, bool):
                raise InputError(f"{where}.ID = {sid!r}: expected an integer")
            out.append((str(sem.get("type", "")), sid, pids))
        return out

    def plane(self, pid: int) -> dict:
        if not 0 <= pid < len(self.planes) or pid >= len(self.plane_lines):
            raise InputError(f"structured3d: '{self.path}' refers to plane {pid}, which is absent")
        if not isinstance(self.planes[pid], dict):
            raise InputError(f"structured3d: '{self.path}' planes[{pid}]: expected an object")
        return self.planes[pid]

    def pairs(self, pid: int) -> list[tuple[int, int]]:
        out = []
        for line in np.flatnonzero(self.plane_lines[pid]):
            ends = np.flatnonzero(self.line_junctions[line])
            if len(ends) == 2:
                out.append((int(ends[0]), int(ends[1])))
        return out


class Structured3dSource(SceneSource):
    """SceneData(floorplan=rooms/doors/windows in metres, panoramas with range depth and poses);
    room ids are the annotation's semantic IDs; each panorama's room_id is the room containing
    its camera."""

    Config = Structured3dConfig

    def parts(self) -> list[tuple[str, dict]]:
        """One home per scene when `path` is a folder of Structured3D scenes (the dataset's own
        layout: scene_XXXXX/annotation_3d.json)."""
        root = self.config.path
        if not root or not os.path.isdir(root) or os.path.isfile(os.path.join(root, "annotation_3d.json")):
            return []
        return [(scene, {"path": os.path.join(root, scene), "name": scene})
                for scene in sorted(os.listdir(root))
                if os.path.isfile(os.path.join(root, scene, "annotation_3d.json"))]

    def load(self) -> SceneData:
        c = self.config
        check_settings(c, "structured3d")
        root = require_dir(c.path, "structured3d")
        apath = os.path.join(root, "annotation_3d.json")
        scenes = [] if os.path.isfile(apath) else self.parts()
        if scenes:
            raise InputError(f"structured3d: {root} is a folder of {len(scenes)} scenes, not one "
                             "scene; the panofloor flow runs each as a home, or set "
                             f"scene_source.path to one of them (e.g. {scenes[0][1]['path']})")
        ann = _Annotation(read_json(apath, "structured3d"), apath)
        rooms, holes = [], []
        for kind, sid, pids in ann.semantics:
            if kind in ("door", "window"):
                holes.append((kind, pids))
            elif kind not in NOT_ROOMS:
                floors = [p for p in pids if ann.plane(p).get("type") == "floor"]
                if not floors:
                    continue
                loop = _cycle(ann.pairs(floors[0]))
                if len(loop) < 3:
                    raise InputError(f"structured3d: '{apath}' room {sid} ({kind}): its "
                                     "floor plane's lines do not close a polygon")
                rooms.append(Room(_ccw(ann.junctions[loop, :2]), room_id=sid, label=kind))
        openings = [self._opening(ann, kind, pids, rooms) for kind, pids in holes]
        panoramas = self._panoramas(root, rooms)
        name = c.name or os.path.basename(os.path.normpath(root))
        return SceneData(name=name, panoramas=panoramas,
                         floorplan=Floorplan(rooms=rooms, openings=[o for o in openings if o]),
                         meta={"format": "structured3d", "variant": c.variant,
                               "lighting": c.lighting})

    def _opening(self, ann: _Annotation, kind: str, pids: list[int], rooms: list[Room]):
        from shapely.geometry import Point, Polygon

        junctions = sorted({j for p in pids for pair in ann.pairs(p) for j in pair})
        if len(junctions) < 2:
            return None
        pts = ann.junctions[junctions]
        xy = pts[:, :2]
        centre = xy.mean(axis=0)
        _, _, vt = np.linalg.svd(xy - centre)
        axis = vt[0]
        s = (xy - centre) @ axis
        segment = np.stack([centre + s.min() * axis, centre + s.max() * axis])
        mid = Point(*segment.mean(axis=0))
        near = [r.room_id for r in rooms
                if Polygon(r.polygon).exterior.distance(mid) < self.config.door_room_distance]
        return Opening(segment=segment, kind=kind, rooms=near,
                       height_range=[float(pts[:, 2].min()), float(pts[:, 2].max())])

    def _panoramas(self, root: str, rooms: list[Room]) -> list[Panorama]:
        from shapely.geometry import Point, Polygon

        c = self.config
        render = os.path.join(root, "2D_rendering")
        require_dir(render, "structured3d 2D_rendering")
        shapes = [(r.room_id, Polygon(r.polygon)) for r in rooms]
        out = []
        for room in sorted(os.listdir(render)):
            pano_dir = os.path.join(render, room, "panorama")
            if not os.path.isdir(pano_dir):
                continue  # rooms rendered only in perspective
            where = f"structured3d room {room}"
            cam = require_file(os.path.join(pano_dir, "camera_xyz.txt"), where)
            try:
                xyz = np.loadtxt(cam, dtype=np.float64).reshape(-1)[:3] * MM
                if xyz.shape != (3,):
                    raise ValueError("fewer than 3 numbers")
            except ValueError as err:
                raise InputError(f"{where}: '{cam}' is not 'x y z' in millimetres ({err})") from err
            if not np.isfinite(xyz).all():
                raise InputError(f"{where}: camera_xyz '{cam}' = {(xyz / MM).tolist()}: the "
                                 "camera centre must be finite 'x y z' in millimetres")
            sub = os.path.join(pano_dir, c.variant)
            rgb_path = os.path.join(sub, f"rgb_{c.lighting}light.png")
            image = read_rgb(rgb_path, where, "panorama image")
            depth = read_depth(os.path.join(sub, "depth.png"), MM, where, "depth")
            check_equirect_shape(*image.shape[:2], name=rgb_path)
            if depth.shape != image.shape[:2]:
                raise InputError(f"{where}: depth {depth.shape} and image {image.shape[:2]} "
                                 "differ in size")
            inside = [rid for rid, poly in shapes if poly.covers(Point(xyz[0], xyz[1]))]
            out.append(Panorama(
                image=np.ascontiguousarray(image[:, ::-1]), depth=np.ascontiguousarray(depth[:, ::-1]),
                pose=yaw_pose(xyz, np.pi / 2), name=f"{os.path.basename(root)}_{room}",
                room_id=inside[0] if inside else -1))
        return out
