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
from plugins.loaders.files import matrix, read_depth, read_json, read_rgb, require_file

MESH_EXTENSIONS = (".ply", ".obj")


def read_mesh(path: str) -> Mesh:
    import open3d as o3d

    if not path:
        raise InputError("mesh: no path given; set path=<mesh.ply|mesh.obj>")
    require_file(path, "mesh")
    if not path.lower().endswith(MESH_EXTENSIONS):
        raise InputError(f"mesh: '{path}' is not a .ply or .obj file")
    m = o3d.io.read_triangle_mesh(path, enable_post_processing=False, print_progress=False)
    if len(m.triangles) == 0:
        raise InputError(f"mesh: '{path}' has no triangles (malformed, or a point cloud?)")
    vertices = np.asarray(m.vertices, dtype=np.float64)
    faces = np.asarray(m.triangles, dtype=np.int32)
    colors = np.asarray(m.vertex_colors, dtype=np.float32) if m.has_vertex_colors() else None
    return Mesh(vertices, faces, vertex_colors=colors)


def read_posed_images(path: str, depth_scale: float) -> FrameSequence:
    doc = read_json(path, "mesh poses")
    if not isinstance(doc, dict) or not isinstance(doc.get("frames"), list):
        raise InputError(f"mesh poses: '{path}' needs a 'frames' list")
    root = os.path.dirname(os.path.abspath(path))
    scale = float(doc.get("depth_scale", depth_scale))
    frames = []
    for i, e in enumerate(doc["frames"]):
        where = f"mesh poses: {path} frames[{i}]"
        if not isinstance(e, dict) or "image" not in e or "T_world_cam" not in e:
            raise InputError(f"{where}: needs 'image' and 'T_world_cam'")
        if "K" not in e and "K" not in doc:
            raise InputError(f"{where}: no 'K' (per frame or at the top level)")
        K = matrix(e.get("K", doc.get("K")), (3, 3), f"{where} K")
        T = matrix(e["T_world_cam"], (4, 4), f"{where} T_world_cam")
        image = read_rgb(os.path.join(root, e["image"]), where)
        h, w = image.shape[:2]
        if "width" in doc and (int(doc["width"]), int(doc["height"])) != (w, h):
            raise InputError(f"{where}: image is {w}x{h}, the file says "
                             f"{doc['width']}x{doc['height']}")
        depth = None
        if e.get("depth"):
            depth = read_depth(os.path.join(root, e["depth"]), scale, where)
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
        mesh = read_mesh(c.path)
        name = c.name or os.path.splitext(os.path.basename(c.path))[0]
        sequences = [read_posed_images(c.poses, c.depth_scale)] if c.poses else []
        return SceneData(name=name, scene=Scene(name=name, mesh=mesh), sequences=sequences,
                         meta={"format": "mesh", "mesh": c.path,
                               "vertex_colors": mesh.vertex_colors is not None})
