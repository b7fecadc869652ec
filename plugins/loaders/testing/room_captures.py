"""A known box room captured in every on-disk format the capture stage reads (loader fixtures).

`render_room` ray-casts an axis-aligned room (floor at z = 0, z up, metres) holding one table,
with a colour texture of 10 cm cells by default (SIFT finds corners in it), from a hand-held-like orbit.
Each `write_room_<format>(root, ...)` stores those frames in that format inside an arbitrary
capture world (`T_capture_room`: tilted, turned, moved, and for COLMAP scaled to SfM units) and
returns the truth (`room` extents, `T_capture_room`, `scale`) plus the loader's config
overrides (`config`). Tests and the shrunken transition runs use them; nothing is downloaded."""

from __future__ import annotations

import json
import os

import numpy as np
from scipy.spatial.transform import Rotation

from engine.geometry import intrinsics, invert_pose, look_at
from plugins.loaders.files import write_depth_mm, write_rgb

ROOM = {"lo": (0.0, 0.0, 0.0), "hi": (4.0, 3.0, 2.5)}
TABLE = {"lo": (2.6, 1.9, 0.0), "hi": (3.5, 2.6, 0.75)}
OPENGL_FROM_OPENCV = np.diag([1.0, -1.0, -1.0, 1.0])


def capture_transform(angles_deg=(18.0, -27.0, 63.0), t=(1.2, -0.4, 3.0), scale=1.0):
    """T_capture_room: the similarity that puts the room into the capture's own frame."""
    T = np.eye(4)
    T[:3, :3] = scale * Rotation.from_euler("xyz", angles_deg, degrees=True).as_matrix()
    T[:3, 3] = t
    return T


def _colour(points: np.ndarray, seed: int, cell_m: float = 0.1) -> np.ndarray:
    """Deterministic colour of `cell_m` cells (hash of the cell index)."""
    cell = np.floor(points / cell_m).astype(np.int64)
    h = (cell[:, 0] * 73856093) ^ (cell[:, 1] * 19349663) ^ (cell[:, 2] * 83492791) ^ (seed * 2654435761)
    rgb = np.stack([(h >> s) & 255 for s in (0, 8, 16)], axis=1).astype(np.float32) / 255.0
    return (0.15 + 0.75 * rgb).astype(np.float32)


def _ray_box_inside(o, d, lo, hi):
    t = np.full(len(d), np.inf)
    for k in range(3):
        with np.errstate(divide="ignore", invalid="ignore"):
            hit = np.where(d[:, k] > 0, (hi[k] - o[k]) / d[:, k], (lo[k] - o[k]) / d[:, k])
        t = np.minimum(t, np.where(np.abs(d[:, k]) > 1e-12, hit, np.inf))
    return t


def _ray_box_outside(o, d, lo, hi):
    tmin, tmax = np.full(len(d), -np.inf), np.full(len(d), np.inf)
    for k in range(3):
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (lo[k] - o[k]) / d[:, k]
            b = (hi[k] - o[k]) / d[:, k]
        a = np.where(np.abs(d[:, k]) > 1e-12, a, -np.inf if lo[k] <= o[k] <= hi[k] else np.inf)
        b = np.where(np.abs(d[:, k]) > 1e-12, b, np.inf if lo[k] <= o[k] <= hi[k] else -np.inf)
        tmin = np.maximum(tmin, np.minimum(a, b))
        tmax = np.minimum(tmax, np.maximum(a, b))
    return np.where((tmax >= tmin) & (tmin > 0), tmin, np.inf)


def room_poses(n: int, room=ROOM, height: float = 1.45, radius: float = 0.7,
               pitch_deg: float = -35.0) -> list[np.ndarray]:
    """A slow turn in the room's middle, looking out at the walls, down at the floor and (every
    third frame) up at the ceiling."""
    lo, hi = np.asarray(room["lo"]), np.asarray(room["hi"])
    c = 0.5 * (lo + hi)
    poses = []
    for i in range(n):
        a = 2 * np.pi * i / n
        eye = np.array([c[0] + radius * np.cos(a), c[1] + radius * np.sin(a), height])
        pitch = 20.0 if i % 3 == 2 else pitch_deg
        look = np.array([np.cos(a + 0.3), np.sin(a + 0.3), np.tan(np.radians(pitch))])
        poses.append(look_at(eye, eye + look))
    return poses


def render_room(n: int = 24, width: int = 96, height: int = 72, fx: float = 60.0,
                room=ROOM, table=TABLE, seed: int = 0, cell: float = 0.1):
    """[(image HxWx3 float32, z-depth HxW metres, T_room_cam)], K; `cell`: the texture's cell
    size in metres (finer than the TSDF voxel, the fused mesh's colours blur it)."""
    K = intrinsics(fx, fx, (width - 1) / 2, (height - 1) / 2)
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    rays = np.stack([(u - K[0, 2]) / fx, (v - K[1, 2]) / fx, np.ones_like(u)], -1).reshape(-1, 3)
    out = []
    for T in room_poses(n, room):
        o = T[:3, 3]
        d = rays @ T[:3, :3].T
        t = _ray_box_inside(o, d, np.asarray(room["lo"]), np.asarray(room["hi"]))
        if table is not None:
            t = np.minimum(t, _ray_box_outside(o, d, np.asarray(table["lo"]), np.asarray(table["hi"])))
        p = o + t[:, None] * d
        image = _colour(p, seed, cell).reshape(height, width, 3)
        depth = t.reshape(height, width).astype(np.float32)  # rays have z = 1: t is z-depth
        out.append((image, depth, T))
    return out, K


def _frames_in_capture(T_capture_room, **render):
    frames, K = render_room(**render)
    s = float(np.cbrt(np.linalg.det(T_capture_room[:3, :3])))
    moved = []
    for image, depth, T in frames:
        P = np.eye(4)
        P[:3, :3] = T_capture_room[:3, :3] / s @ T[:3, :3]
        P[:3, 3] = T_capture_room[:3, :3] @ T[:3, 3] + T_capture_room[:3, 3]
        moved.append((image, depth * s, P))
    return moved, K, s


def _truth(T, s, config, room=ROOM):
    return {"T_capture_room": T, "scale": s, "room": room, "table": TABLE, "config": config}


def write_room_tum(root: str, T=None, **render) -> dict:
    T = capture_transform() if T is None else T
    frames, K, s = _frames_in_capture(T, **render)
    import cv2

    os.makedirs(os.path.join(root, "rgb"), exist_ok=True)
    os.makedirs(os.path.join(root, "depth"), exist_ok=True)
    rgb_lines, depth_lines, gt_lines = ["# color images"], ["# depth maps"], ["# ground truth"]
    for i, (image, depth, P) in enumerate(frames):
        t = 1305031100.0 + i / 30.0
        name = f"{t:.6f}.png"
        write_rgb(os.path.join(root, "rgb", name), image)
        cv2.imwrite(os.path.join(root, "depth", f"{t + 0.004:.6f}.png"),
                    np.clip(np.round(depth * 5000.0), 0, 65535).astype(np.uint16))
        rgb_lines.append(f"{t:.6f} rgb/{name}")
        depth_lines.append(f"{t + 0.004:.6f} depth/{t + 0.004:.6f}.png")
        q = Rotation.from_matrix(P[:3, :3]).as_quat()
        gt_lines.append(f"{t:.6f} " + " ".join(f"{x:.9f}" for x in (*P[:3, 3], *q)))
    for name, lines in (("rgb.txt", rgb_lines), ("depth.txt", depth_lines),
                        ("groundtruth.txt", gt_lines)):
        with open(os.path.join(root, name), "w") as fh:
            fh.write("\n".join(lines) + "\n")
    return _truth(T, s, {"path": root, "layout": "tum",
                         "intrinsics": [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]},
                  render.get("room", ROOM))


def write_room_redwood(root: str, T=None, **render) -> dict:
    from plugins.loaders.rgbd import write_log

    T = capture_transform() if T is None else T
    frames, K, s = _frames_in_capture(T, **render)
    poses = []
    for i, (image, depth, P) in enumerate(frames):
        write_rgb(os.path.join(root, "color", f"{i:06d}.png"), image)
        write_depth_mm(os.path.join(root, "depth", f"{i:06d}.png"), depth)
        poses.append(P)
    write_log(os.path.join(root, "trajectory.log"), poses)
    h, w = frames[0][1].shape
    with open(os.path.join(root, "camera_intrinsic.json"), "w") as fh:
        json.dump({"width": w, "height": h, "intrinsic_matrix": K.T.reshape(-1).tolist()}, fh)
    return _truth(T, s, {"path": root, "layout": "redwood"}, render.get("room", ROOM))


def write_room_scannet(root: str, T=None, **render) -> dict:
    import cv2

    T = capture_transform() if T is None else T
    frames, K, s = _frames_in_capture(T, **render)
    for sub in ("color", "depth", "pose", "intrinsic"):
        os.makedirs(os.path.join(root, sub), exist_ok=True)
    for i, (image, depth, P) in enumerate(frames):
        big = cv2.resize(image, (image.shape[1] * 2, image.shape[0] * 2),
                         interpolation=cv2.INTER_NEAREST)  # ScanNet's colour is larger
        write_rgb(os.path.join(root, "color", f"{i}.jpg"), big)
        write_depth_mm(os.path.join(root, "depth", f"{i}.png"), depth)
        np.savetxt(os.path.join(root, "pose", f"{i}.txt"), P)
    np.savetxt(os.path.join(root, "pose", f"{len(frames)}.txt"), np.full((4, 4), -np.inf))
    K4 = np.eye(4)
    K4[:3, :3] = K
    np.savetxt(os.path.join(root, "intrinsic", "intrinsic_depth.txt"), K4)
    return _truth(T, s, {"path": root, "layout": "scannet"}, render.get("room", ROOM))


def write_room_nerfstudio(root: str, T=None, **render) -> dict:
    T = capture_transform() if T is None else T
    frames, K, s = _frames_in_capture(T, **render)
    entries = []
    for i, (image, depth, P) in enumerate(frames):
        write_rgb(os.path.join(root, "images", f"frame_{i:05d}.png"), image)
        write_depth_mm(os.path.join(root, "depth", f"frame_{i:05d}.png"), depth)
        entries.append({"file_path": f"images/frame_{i:05d}.png",
                        "depth_file_path": f"depth/frame_{i:05d}.png",
                        "transform_matrix": (P @ OPENGL_FROM_OPENCV).tolist()})
    h, w = frames[0][1].shape
    doc = {"camera_model": "OPENCV", "fl_x": K[0, 0], "fl_y": K[1, 1], "cx": K[0, 2] + 0.5,
           "cy": K[1, 2] + 0.5, "w": w, "h": h, "frames": entries}
    os.makedirs(root, exist_ok=True)
    with open(os.path.join(root, "transforms.json"), "w") as fh:
        json.dump(doc, fh)
    return _truth(T, s, {"path": root}, render.get("room", ROOM))


def write_room_colmap(root: str, T=None, **render) -> dict:
    """A COLMAP dense workspace: dense/sparse (PINHOLE), dense/images, dense/stereo/depth_maps,
    in SfM units (the default transform scales metres by 0.37)."""
    import pycolmap

    from plugins.loaders.colmap import write_depth_map

    T = capture_transform(scale=0.37) if T is None else T
    frames, K, s = _frames_in_capture(T, **render)
    h, w = frames[0][1].shape
    rec = pycolmap.Reconstruction()
    cam = pycolmap.Camera(model="PINHOLE", width=w, height=h,
                          params=[K[0, 0], K[1, 1], K[0, 2] + 0.5, K[1, 2] + 0.5], camera_id=1)
    rec.add_camera_with_trivial_rig(cam)
    dense = os.path.join(root, "dense")
    for i, (image, depth, P) in enumerate(frames):
        name = f"view_{i:03d}.png"
        rec.add_image_with_trivial_frame(pycolmap.Image(name=name, camera_id=1, image_id=i + 1),
                                         pycolmap.Rigid3d(invert_pose(P)[:3]))
        write_rgb(os.path.join(dense, "images", name), image)
        write_depth_map(os.path.join(dense, "stereo", "depth_maps", f"{name}.geometric.bin"), depth)
    os.makedirs(os.path.join(dense, "sparse"), exist_ok=True)
    rec.write(os.path.join(dense, "sparse"))
    cams = np.array([P[:3, 3] for _, _, P in frames])
    return _truth(T, s, {"path": os.path.join(dense, "sparse")},
                  render.get("room", ROOM)) | {"camera_height": 1.45,
                                                                     "camera_centres": cams}


def room_mesh(room=ROOM, table=TABLE, seed: int = 0, step: float = 0.05):
    """The truth room as a triangle mesh (faces towards the inside, the table's outwards) with
    vertex colours, a grid of `step` metres per face so the colours show."""
    from engine.artifacts import Mesh

    verts, faces = [], []

    def quad_grid(origin, ax, ay, flip):
        nx = max(1, int(round(np.linalg.norm(ax) / step)))
        ny = max(1, int(round(np.linalg.norm(ay) / step)))
        a, b = np.meshgrid(np.linspace(0, 1, nx + 1), np.linspace(0, 1, ny + 1))
        p = origin + a.reshape(-1, 1) * ax + b.reshape(-1, 1) * ay
        base = sum(len(v) for v in verts)
        idx = np.arange(len(p)).reshape(ny + 1, nx + 1) + base
        v0, v1, v2, v3 = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
        f = np.concatenate([np.stack([v0, v1, v2], -1).reshape(-1, 3),
                            np.stack([v0, v2, v3], -1).reshape(-1, 3)])
        verts.append(p)
        faces.append(f[:, ::-1] if flip else f)

    def box(lo, hi, inward, bottom=True):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        dx, dy, dz = np.diag(hi - lo)
        sides = [(lo, dy, dx), (lo + dz, dx, dy), (lo, dx, dz), (lo + dy, dz, dx),
                 (lo, dz, dy), (lo + dx, dy, dz)]
        for i, (o, a, b) in enumerate(sides):
            if i == 0 and not bottom:
                continue
            quad_grid(o, a, b, flip=inward)

    box(room["lo"], room["hi"], inward=True)
    if table is not None:
        box(table["lo"], table["hi"], inward=False, bottom=False)
    v = np.concatenate(verts)
    return Mesh(v, np.concatenate(faces).astype(np.int32), vertex_colors=_colour(v, seed))


def write_room_mesh(root: str, T=None) -> dict:
    """room.ply in a y-up file frame (as Blender and many tools export), turned about y."""
    import open3d as o3d

    if T is None:
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("y", 35, degrees=True).as_matrix() @ \
            Rotation.from_euler("x", -90, degrees=True).as_matrix()
        T[:3, 3] = [0.3, 1.0, -2.0]
    m = room_mesh()
    v = m.vertices @ T[:3, :3].T + T[:3, 3]
    om = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(v), o3d.utility.Vector3iVector(m.faces))
    om.vertex_colors = o3d.utility.Vector3dVector(m.vertex_colors.astype(np.float64))
    os.makedirs(root, exist_ok=True)
    path = os.path.join(root, "room.ply")
    o3d.io.write_triangle_mesh(path, om, write_vertex_colors=True, print_progress=False)
    return _truth(T, 1.0, {"path": path})


WRITERS = {"tum": write_room_tum, "redwood": write_room_redwood, "scannet": write_room_scannet,
           "nerfstudio": write_room_nerfstudio, "colmap": write_room_colmap,
           "mesh": write_room_mesh}
SOURCE_OF = {"tum": "rgbd", "redwood": "rgbd", "scannet": "rgbd", "nerfstudio": "nerfstudio",
             "colmap": "colmap", "mesh": "mesh"}
