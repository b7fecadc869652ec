"""Writers of tiny, valid datasets in each loader's exact on-disk format.

Each `<format>_fixture(tmp_dir)` returns config overrides for the contract suite; the `write_*`
functions also return the ground truth they wrote (poses in Doorway's conventions, intrinsics,
geometry) so tests can check a loader against it."""

from __future__ import annotations

import json
import os

import numpy as np
from scipy.spatial.transform import Rotation

from engine.geometry import intrinsics, invert_pose, look_at
from plugins.loaders.files import write_depth_mm, write_rgb


def _texture(h: int, w: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    base = rng.random((h // 4 + 1, w // 4 + 1, 3))
    return np.kron(base, np.ones((4, 4, 1)))[:h, :w].astype(np.float32)


def _orbit_poses(n: int, radius: float = 3.0, height: float = 1.2) -> list[np.ndarray]:
    poses = []
    for i in range(n):
        a = 2 * np.pi * i / n
        eye = np.array([radius * np.cos(a), radius * np.sin(a), height])
        poses.append(look_at(eye, np.array([0.0, 0.0, 0.8])))
    return poses


# -- COLMAP ------------------------------------------------------------------------------------


def write_colmap(root: str, width: int = 40, height: int = 30) -> dict:
    """root/images/*.png, root/sparse/0/*.bin and root/sparse_txt/0/*.txt (4.x: with rigs and
    frames). Cameras 1 PINHOLE and 2 SIMPLE_RADIAL, three registered images, 25 coloured points.
    Truth poses are T_world_cam; truth K is in Doorway's pixel convention."""
    import pycolmap

    rec = pycolmap.Reconstruction()
    cams = {
        1: pycolmap.Camera(model="PINHOLE", width=width, height=height,
                           params=[36.0, 38.0, width / 2 + 0.3, height / 2 - 0.2], camera_id=1),
        2: pycolmap.Camera(model="SIMPLE_RADIAL", width=width, height=height,
                           params=[30.0, width / 2, height / 2, 0.01], camera_id=2),
    }
    for cam in cams.values():
        rec.add_camera_with_trivial_rig(cam)
    poses = _orbit_poses(3)
    truth = {"frames": [], "points": None}
    for i, T in enumerate(poses):
        image_id, cam_id = i + 1, 1 if i < 2 else 2
        name = f"view_{i:02d}.png"
        cam_from_world = invert_pose(T)
        rec.add_image_with_trivial_frame(
            pycolmap.Image(name=name, camera_id=cam_id, image_id=image_id),
            pycolmap.Rigid3d(cam_from_world[:3]))
        image = _texture(height, width, seed=i)
        write_rgb(os.path.join(root, "images", name), image)
        K = np.asarray(cams[cam_id].calibration_matrix()) - np.array([[0, 0, .5], [0, 0, .5], [0, 0, 0]])
        truth["frames"].append({"name": name, "pose": T, "K": K, "image": image})
    rng = np.random.default_rng(7)
    pts = rng.uniform(-1, 1, (25, 3))
    colors = rng.integers(0, 256, (25, 3)).astype(np.uint8)
    for p, col in zip(pts, colors, strict=True):
        rec.add_point3D(p, pycolmap.Track(), col)
    truth["points"], truth["colors"] = pts, colors.astype(np.float32) / 255.0
    for sub, writer in (("sparse/0", rec.write_binary), ("sparse_txt/0", rec.write_text)):
        os.makedirs(os.path.join(root, sub), exist_ok=True)
        writer(os.path.join(root, sub))
    truth["bin"], truth["txt"] = os.path.join(root, "sparse/0"), os.path.join(root, "sparse_txt/0")
    return truth


def colmap_fixture(tmp_dir: str) -> dict:
    return {"path": write_colmap(os.path.join(tmp_dir, "colmap"))["bin"]}


# -- nerfstudio --------------------------------------------------------------------------------

OPENGL_FROM_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])


def write_nerfstudio(root: str, width: int = 40, height: int = 30, applied: bool = True) -> dict:
    """transforms.json with shared intrinsics, one frame overriding them, depth PNGs in mm, an
    `applied_transform`, and ScanNet++-style test_frames."""
    os.makedirs(root, exist_ok=True)
    poses = _orbit_poses(4)
    fx, fy, cx, cy = 33.0, 34.0, width / 2, height / 2
    A = np.eye(4)
    A[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    A[:3, 3] = [0.5, 0.0, 0.0]
    truth = {"frames": [], "applied_transform": A}
    frames, test_frames = [], []
    for i, T in enumerate(poses):
        name = f"images/frame_{i:05d}.png"
        image = _texture(height, width, seed=10 + i)
        write_rgb(os.path.join(root, name), image)
        depth = np.full((height, width), 1.0 + 0.25 * i, np.float32)
        depth[0, 0] = 0.0
        entry = {"file_path": name, "transform_matrix": (T @ OPENGL_FROM_OPENCV).tolist(),
                 "depth_file_path": f"depth/frame_{i:05d}.png"}
        write_depth_mm(os.path.join(root, entry["depth_file_path"]), depth)
        f = (fx, fy, cx, cy)
        if i == 1:  # per-frame intrinsics override the shared ones
            f = (40.0, 41.0, cx + 1.0, cy - 1.0)
            entry.update(fl_x=f[0], fl_y=f[1], cx=f[2], cy=f[3])
        K = intrinsics(f[0], f[1], f[2] - 0.5, f[3] - 0.5)
        truth["frames"].append({"name": name, "pose": T, "K": K, "image": image, "depth": depth,
                                "test": i == 3})
        (test_frames if i == 3 else frames).append(entry)
    doc = {"camera_model": "OPENCV", "fl_x": fx, "fl_y": fy, "cx": cx, "cy": cy, "w": width,
           "h": height, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "frames": frames,
           "test_frames": test_frames}
    if applied:
        doc["applied_transform"] = A[:3].tolist()
    with open(os.path.join(root, "transforms.json"), "w") as fh:
        json.dump(doc, fh, indent=1)
    truth["path"] = root
    return truth


def nerfstudio_fixture(tmp_dir: str) -> dict:
    return {"path": write_nerfstudio(os.path.join(tmp_dir, "nerfstudio"))["path"]}


# -- mesh + posed images -----------------------------------------------------------------------


def write_mesh_scene(root: str, width: int = 32, height: int = 24, ext: str = "ply") -> dict:
    """A coloured box mesh (PLY or OBJ) and poses.json with two posed images and one depth."""
    import open3d as o3d

    os.makedirs(root, exist_ok=True)
    box = o3d.geometry.TriangleMesh.create_box(2.0, 1.5, 1.0)
    verts = np.asarray(box.vertices)
    colors = (verts / verts.max(axis=0)).clip(0, 1)
    box.vertex_colors = o3d.utility.Vector3dVector(colors)
    mesh_path = os.path.join(root, f"room.{ext}")
    o3d.io.write_triangle_mesh(mesh_path, box, write_vertex_colors=True, print_progress=False)
    K = intrinsics(30.0, 30.0, (width - 1) / 2, (height - 1) / 2)
    frames, truth_frames = [], []
    for i, T in enumerate(_orbit_poses(2, radius=4.0)):
        name = f"images/{i:03d}.png"
        image = _texture(height, width, seed=20 + i)
        write_rgb(os.path.join(root, name), image)
        entry = {"image": name, "T_world_cam": T.tolist()}
        if i == 0:
            entry["K"] = (K * [[1.1], [1.1], [1]]).tolist()  # per-image K overrides the default
            entry["depth"] = "depth/000.png"
            write_depth_mm(os.path.join(root, entry["depth"]), np.full((height, width), 2.0))
        frames.append(entry)
        truth_frames.append({"name": name, "pose": T, "image": image,
                             "K": np.asarray(entry.get("K", K))})
    with open(os.path.join(root, "poses.json"), "w") as fh:
        json.dump({"K": K.tolist(), "width": width, "height": height, "depth_scale": 0.001,
                   "frames": frames}, fh, indent=1)
    return {"mesh": mesh_path, "poses": os.path.join(root, "poses.json"), "vertices": verts,
            "faces": np.asarray(box.triangles), "colors": colors, "frames": truth_frames}


def mesh_fixture(tmp_dir: str) -> dict:
    t = write_mesh_scene(os.path.join(tmp_dir, "mesh"))
    return {"path": t["mesh"], "poses": t["poses"]}


# -- ZInD --------------------------------------------------------------------------------------

ZIND_SMPC = 2.5  # metres per global coordinate
ZIND_CAMERA_M = 1.5  # camera height in metres: layout units are camera heights


def _zind_local(points_m, pos_m, rotation_deg, scale):
    """Inverse of ZInD's local -> global (p @ R * scale + t) followed by x smpc."""
    r = np.radians(rotation_deg)
    R = np.array([[np.cos(r), np.sin(r)], [-np.sin(r), np.cos(r)]])
    g = np.asarray(points_m, dtype=np.float64).reshape(-1, 2) / ZIND_SMPC
    t = np.asarray(pos_m, dtype=np.float64) / ZIND_SMPC
    return ((g - t) @ R.T / scale).tolist()


def _zind_pano_image(rotation_deg: float, height: int) -> np.ndarray:
    """A panorama whose red channel encodes the world azimuth and green the elevation of each
    pixel under ZInD's own projection (theta = atan2(-x, y) at column (theta+pi)/2pi*(W-1))."""
    w = 2 * height
    theta = np.arange(w) / (w - 1) * 2 * np.pi - np.pi
    local = np.stack([-np.sin(theta), np.cos(theta)], axis=-1)
    r = np.radians(rotation_deg)
    R = np.array([[np.cos(r), np.sin(r)], [-np.sin(r), np.cos(r)]])
    world = local @ R
    az = np.arctan2(world[:, 1], world[:, 0])
    phi = (1.0 - np.arange(height) / (height - 1)) * np.pi - np.pi / 2
    img = np.zeros((height, w, 3), np.float32)
    img[..., 0] = ((az + np.pi) / (2 * np.pi))[None, :]
    img[..., 1] = ((phi + np.pi / 2) / np.pi)[:, None]
    img[..., 2] = 0.5
    return img


def write_zind(root: str, height: int = 32, second_floor: bool = False) -> dict:
    """A two-room home (4 x 3 m and 3 x 3 m) with a shared door, a window and an opening, three
    panoramas (one secondary), on floor_01; floor_02 has a null scale, or with `second_floor` the
    same rooms and panoramas again (its own images, a metric scale)."""
    scale = ZIND_CAMERA_M / ZIND_SMPC  # local units (camera heights) -> global coordinates
    rooms = {"room_a": np.array([[0, 0], [4, 0], [4, 3], [0, 3]], float),
             "room_b": np.array([[4, 0], [7, 0], [7, 3], [4, 3]], float)}
    door = np.array([[4.0, 1.0], [4.0, 1.9]])
    window = np.array([[1.0, 0.0], [2.0, 0.0]])
    opening = np.array([[7.0, 1.0], [7.0, 2.0]])
    panos = [("complete_room_0", "partial_room_0", "pano_0", "room_a", (1.5, 1.2), 30.0, True),
             ("complete_room_0", "partial_room_0", "pano_1", "room_a", (3.0, 2.0), 10.0, False),
             ("complete_room_1", "partial_room_1", "pano_2", "room_b", (5.5, 2.0), -75.0, True)]

    def z_units(z_m):  # height above the floor (m) -> local z relative to the camera
        return z_m / ZIND_CAMERA_M - 1.0

    merger: dict = {"floor_01": {}, "floor_02": {}}
    truth_panos = []
    for cr, pr, pk, room, pos, rot, primary in panos:
        def wdo(segs_heights, pos=pos, rot=rot):  # this pano's pose, bound now
            out = []
            for seg, (zb, zt) in segs_heights:
                left, right = _zind_local(seg, pos, rot, scale)
                out += [left, right, [z_units(zb), z_units(zt)]]
            return out

        layout = {"vertices": _zind_local(rooms[room], pos, rot, scale),
                  "doors": wdo([(door, (0.0, 2.0))]),
                  "windows": wdo([(window, (0.9, 2.0))]) if room == "room_a" else [],
                  "openings": wdo([(opening, (0.0, 2.2))]) if room == "room_b" else [],
                  "internal": []}
        image_path = f"panos/floor_01_{pr}_{pk}.jpg"
        write_rgb(os.path.join(root, image_path), _zind_pano_image(rot, height))
        pos_global = (np.asarray(pos) / ZIND_SMPC).tolist()
        entry = {"label": room, "is_primary": primary, "is_inside": True,
                 "is_ceiling_flat": True, "ceiling_height": 2.6 / ZIND_CAMERA_M,
                 "camera_height": 1.0, "floor_number": 1, "image_path": image_path,
                 "floor_plan_transformation": {"translation": pos_global, "rotation": rot,
                                               "scale": scale},
                 "layout_raw": layout, "layout_visible": layout}
        if primary:
            entry["layout_complete"] = layout
        merger["floor_01"].setdefault(cr, {}).setdefault(pr, {})[pk] = entry
        truth_panos.append({"name": f"floor_01_{cr}_{pr}_{pk}", "position": (*pos, ZIND_CAMERA_M),
                            "rotation": rot, "room": room})
    if second_floor:
        merger["floor_02"] = json.loads(json.dumps(merger["floor_01"]).replace("floor_01_", "floor_02_"))
        for _, pr, pk, _, _, rot, _ in panos:
            write_rgb(os.path.join(root, f"panos/floor_02_{pr}_{pk}.jpg"), _zind_pano_image(rot, height))
    else:
        merger["floor_02"] = {"complete_room_0": {"partial_room_0": {
            "pano_9": dict(merger["floor_01"]["complete_room_0"]["partial_room_0"]["pano_0"])}}}
    doc = {"scale_meters_per_coordinate": {"floor_01": ZIND_SMPC,
                                           "floor_02": ZIND_SMPC if second_floor else None},
           "merger": merger, "redraw": {}, "floorplan_to_redraw_transformation": {}}
    os.makedirs(root, exist_ok=True)
    with open(os.path.join(root, "zind_data.json"), "w") as fh:
        json.dump(doc, fh)
    return {"path": root, "rooms": rooms, "door": door, "window": window, "opening": opening,
            "panos": truth_panos}


def zind_fixture(tmp_dir: str) -> dict:
    return {"path": write_zind(os.path.join(tmp_dir, "zind", "0000"))["path"]}


# -- Structured3D ------------------------------------------------------------------------------


class _S3dBuilder:
    """Accumulates junctions/lines/planes into Structured3D's annotation_3d.json layout."""

    def __init__(self):
        self.junctions, self.lines, self.planes, self.plane_lines = [], [], [], []

    def junction(self, xyz_mm) -> int:
        self.junctions.append([float(v) for v in xyz_mm])
        return len(self.junctions) - 1

    def polygon_plane(self, kind: str, corners_mm, normal) -> int:
        ids = [self.junction(p) for p in corners_mm]
        lines = []
        for a, b in zip(ids, ids[1:] + ids[:1], strict=True):
            self.lines.append((a, b))
            lines.append(len(self.lines) - 1)
        pa = np.asarray(corners_mm[0], float)
        self.planes.append({"ID": len(self.planes), "type": kind, "normal": list(normal),
                            "offset": float(-np.dot(normal, pa))})
        self.plane_lines.append(lines)
        return len(self.planes) - 1

    def box_room(self, x0, y0, x1, y1, h) -> list[int]:
        floor = self.polygon_plane("floor", [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)],
                                   (0, 0, 1))
        ceiling = self.polygon_plane("ceiling", [(x0, y0, h), (x1, y0, h), (x1, y1, h),
                                                 (x0, y1, h)], (0, 0, -1))
        walls = [self.polygon_plane("wall", [(x0, y0, 0), (x1, y0, 0), (x1, y0, h), (x0, y0, h)],
                                    (0, 1, 0))]
        return [floor, ceiling] + walls

    def document(self, semantics) -> dict:
        plm = np.zeros((len(self.planes), len(self.lines)), int)
        for p, lines in enumerate(self.plane_lines):
            plm[p, lines] = 1
        ljm = np.zeros((len(self.lines), len(self.junctions)), int)
        for i, (a, b) in enumerate(self.lines):
            ljm[i, [a, b]] = 1
        junctions = [{"ID": i, "coordinate": c} for i, c in enumerate(self.junctions)]
        lines = [{"ID": i, "point": self.junctions[a],
                  "direction": (np.subtract(self.junctions[b], self.junctions[a])).tolist()}
                 for i, (a, b) in enumerate(self.lines)]
        return {"junctions": junctions, "lines": lines, "planes": self.planes,
                "semantics": semantics, "planeLineMatrix": plm.tolist(),
                "lineJunctionMatrix": ljm.tolist(), "cuboids": [], "manhattan": []}


def s3d_directions(width: int, height: int) -> np.ndarray:
    """HxWx3 world directions of Structured3D panorama pixels (misc/panorama.py convention)."""
    u = (np.arange(width) + 0.5) / width * 2 * np.pi - np.pi
    v = np.pi / 2 - (np.arange(height) + 0.5) / height * np.pi
    u, v = np.meshgrid(u, v)
    return np.stack([np.cos(v) * np.sin(u), np.cos(v) * np.cos(u), np.sin(v)], axis=-1)


def box_range(origin, dirs, lo, hi) -> np.ndarray:
    """Distance from a point inside an axis-aligned box to its faces along each direction."""
    t = np.full(dirs.shape[:-1], np.inf)
    for k in range(3):
        d = dirs[..., k]
        with np.errstate(divide="ignore", invalid="ignore"):
            hit = np.where(d > 0, (hi[k] - origin[k]) / d, (lo[k] - origin[k]) / d)
        t = np.minimum(t, np.where(np.abs(d) > 1e-12, hit, np.inf))
    return t


def write_structured3d(root: str, height: int = 64) -> dict:
    """scene_00000: two box rooms (4 x 3 m, 3 x 3 m, 2.8 m high) behind a 0.1 m wall with a door,
    a window in the first room, one panorama per room with analytic range depth."""
    scene = os.path.join(root, "scene_00000")
    b = _S3dBuilder()
    H = 2800.0
    room_a = b.box_room(0, 0, 4000, 3000, H)
    room_b = b.box_room(4100, 0, 7000, 3000, H)
    door = [b.polygon_plane("wall", [(x, 1000, 0), (x, 1900, 0), (x, 1900, 2000), (x, 1000, 2000)],
                            (1, 0, 0)) for x in (4000, 4100)]
    window = [b.polygon_plane("wall", [(1000, y, 900), (2000, y, 900), (2000, y, 2000),
                                       (1000, y, 2000)], (0, 1, 0)) for y in (0, -100)]
    semantics = [{"ID": 10, "type": "living room", "planeID": room_a},
                 {"ID": 11, "type": "bedroom", "planeID": room_b},
                 {"ID": 12, "type": "door", "planeID": door},
                 {"ID": 13, "type": "window", "planeID": window},
                 {"ID": 14, "type": "outwall", "planeID": []}]
    os.makedirs(scene, exist_ok=True)
    with open(os.path.join(scene, "annotation_3d.json"), "w") as fh:
        json.dump(b.document(semantics), fh)
    dirs = s3d_directions(2 * height, height)
    cams = {"10": ((1500.0, 1200.0, 1500.0), (0, 0, 0), (4000, 3000, H)),
            "11": ((5500.0, 2000.0, 1400.0), (4100, 0, 0), (7000, 3000, H))}
    truth = {"path": scene, "rooms": {10: np.array([[0, 0], [4, 0], [4, 3], [0, 3]], float),
                                      11: np.array([[4.1, 0], [7, 0], [7, 3], [4.1, 3]], float)},
             "door": np.array([[4.05, 1.0], [4.05, 1.9]]), "window": np.array([[1.0, -0.05],
                                                                               [2.0, -0.05]]),
             "cameras": {}}
    for room, (cam, lo, hi) in cams.items():
        pano = os.path.join(scene, "2D_rendering", room, "panorama")
        os.makedirs(os.path.join(pano, "full"), exist_ok=True)
        np.savetxt(os.path.join(pano, "camera_xyz.txt"), np.array([cam]), fmt="%.1f")
        rng_mm = box_range(np.array(cam), dirs, np.array(lo, float), np.array(hi, float))
        write_depth_mm(os.path.join(pano, "full", "depth.png"), rng_mm * MM_TO_M)
        write_rgb(os.path.join(pano, "full", "rgb_rawlight.png"),
                  0.5 + 0.5 * dirs.astype(np.float32))  # colour = world direction
        truth["cameras"][room] = {"position": np.array(cam) * MM_TO_M,
                                  "lo": np.array(lo) * MM_TO_M, "hi": np.array(hi) * MM_TO_M}
    return truth


MM_TO_M = 0.001


def structured3d_fixture(tmp_dir: str) -> dict:
    return {"path": write_structured3d(os.path.join(tmp_dir, "structured3d"))["path"]}


# -- RGB-D folder ------------------------------------------------------------------------------


def rgbd_fixture(tmp_dir: str) -> dict:
    """A Redwood-layout folder of the known box room (plugins.loaders.testing.room_captures), 3 frames."""
    from plugins.loaders.testing.room_captures import write_room_redwood

    t = write_room_redwood(os.path.join(tmp_dir, "rgbd"), n=3, width=32, height=24, fx=24.0)
    return dict(t["config"])
