"""A triangle mesh (PLY/OBJ, vertex colours kept) with optional posed images.

Poses file (JSON, Doorway conventions: OpenCV pinhole K with pixel centres at integers,
T_world_cam camera-to-world, metres, z up):
    {"K": 3x3 (default for all images), "width": W, "height": H, "depth_scale": 0.001,
     "frames": [{"image": "images/000.png", "T_world_cam": 4x4,
                 "K": 3x3 (optional override), "depth": "depth/000.png" (optional)}]}
Paths are relative to the poses file.
"""

from __future__ import annotations

import os

import numpy as np

from engine.artifacts import Frame, FrameSequence, Mesh, PinholeCamera, Scene, SceneData
from engine.errors import InputError
from engine.stages import SceneSource
from plugins.loaders import MeshSourceConfig
from plugins.loaders.files import (
    camera_matrix,
    check_settings,
    count,
    positive,
    read_depth,
    read_json,
    read_rgb,
    relative_path,
    require_file,
    rigid_pose,
)

MESH_EXTENSIONS = (".ply", ".obj")
PLY_HEADER_BYTES = 1 << 16  # real PLY headers are a few hundred bytes


def _check_ply_counts(path: str) -> None:
    """Refuse a PLY whose header claims more elements than the file has bytes: every element
    takes at least one byte, and Open3D reserves memory for the claimed count before reading
    (2e8 claimed vertices cost 4.8 GB)."""
    with open(path, "rb") as fh:
        head = fh.read(PLY_HEADER_BYTES)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        return  # not a PLY header Open3D can use either; it reports no triangles
    size = os.path.getsize(path)
    for line in head[:end].decode("ascii", "replace").splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[0] == "element" and (
                not parts[2].isdigit() or int(parts[2]) > size):
            raise InputError(f"mesh: '{path}' header: 'element {parts[1]} {parts[2]}' is not a "
                             f"count the file's {size} bytes can hold (each {parts[1]} takes at "
                             "least one byte); the file is corrupt or truncated")


def read_mesh(path: str) -> Mesh:
    import open3d as o3d

    if not path:
        raise InputError("mesh: no path given; set path=<mesh.ply|mesh.obj>")
    require_file(path, "mesh")
    if not path.lower().endswith(MESH_EXTENSIONS):
        raise InputError(f"mesh: '{path}' is not a .ply or .obj file")
    if path.lower().endswith(".ply"):
        _check_ply_counts(path)
    try:
        m = o3d.io.read_triangle_mesh(path, enable_post_processing=False, print_progress=False)
    except (MemoryError, RuntimeError) as err:
        raise InputError(f"mesh: '{path}' could not be read ({err})") from err
    if len(m.triangles) == 0:
        raise InputError(f"mesh: '{path}' has no triangles (malformed, or a point cloud?)")
    vertices = np.asarray(m.vertices, dtype=np.float64)
    faces = np.asarray(m.triangles, dtype=np.int64)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise InputError(f"mesh: '{path}' vertices: {int(bad.sum())} of {len(vertices)} are "
                         f"NaN/inf (first: vertex {int(np.flatnonzero(bad)[0])}); repair or "
                         "re-export the mesh")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise InputError(f"mesh: '{path}' faces: vertex index {int(faces.max())} (min "
                         f"{int(faces.min())}) is outside the {len(vertices)} vertices; the file "
                         "is corrupt")
    colors = np.asarray(m.vertex_colors, dtype=np.float32) if m.has_vertex_colors() else None
    if colors is not None and not np.isfinite(colors).all():
        raise InputError(f"mesh: '{path}' vertex colours hold NaN/inf; repair or re-export it")
    return Mesh(vertices, faces.astype(np.int32), vertex_colors=colors)


def read_posed_images(path: str, depth_scale: float) -> FrameSequence:
    doc = read_json(path, "mesh poses")
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list):
        raise InputError(f"mesh poses: '{path}' needs a 'frames' list")
    root = os.path.dirname(os.path.abspath(path))
    scale = positive(doc.get("depth_scale", depth_scale), f"mesh poses: {path} depth_scale",
                     fix="metres per depth unit, 0.001 for millimetres")
    size = None
    if "width" in doc or "height" in doc:
        size = tuple(count(doc.get(k), f"mesh poses: {path} {k}") for k in ("width", "height"))
    frames = []
    for i, e in enumerate(doc["frames"]):
        where = f"mesh poses: {path} frames[{i}]"
        if not isinstance(e, dict) or "image" not in e or "T_world_cam" not in e:
            raise InputError(f"{where}: needs 'image' and 'T_world_cam'")
        if "K" not in e and "K" not in doc:
            raise InputError(f"{where}: no 'K' (per frame or at the top level)")
        K = camera_matrix(e["K"], f"{where} K") if "K" in e else \
            camera_matrix(doc["K"], f"mesh poses: {path} K")
        T = rigid_pose(e["T_world_cam"], f"{where} T_world_cam")
        image = read_rgb(os.path.join(root, relative_path(e["image"], f"{where} image")), where,
                         "image")
        h, w = image.shape[:2]
        if size is not None and size != (w, h):
            raise InputError(f"{where}: image is {w}x{h}, the file says {size[0]}x{size[1]}")
        depth = None
        if e.get("depth"):
            dpath = relative_path(e["depth"], f"{where} depth")
            depth = read_depth(os.path.join(root, dpath), scale, where, "depth")
            if depth.shape != (h, w):
                raise InputError(f"{where}: depth {depth.shape} and image {(h, w)} differ")
        frames.append(Frame(image=image, camera=PinholeCamera(K, w, h), pose=T, depth=depth,
                            name=e["image"], timestamp=float(i)))
    return FrameSequence(frames, name=os.path.basename(path))


class MeshSource(SceneSource):
    """SceneData(scene=Scene(mesh with vertex colours), sequences=[posed images] if given)."""

    Config = MeshSourceConfig

    def load(self) -> SceneData:
        c = self.config
        check_settings(c, "mesh")
        mesh = read_mesh(c.path)
        name = c.name or os.path.splitext(os.path.basename(c.path))[0]
        sequences = [read_posed_images(c.poses, c.depth_scale)] if c.poses else []
        return SceneData(name=name, scene=Scene(name=name, mesh=mesh), sequences=sequences,
                         meta={"format": "mesh", "mesh": c.path,
                               "vertex_colors": mesh.vertex_colors is not None})
