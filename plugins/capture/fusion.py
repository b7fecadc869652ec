"""Capture -> scene: what each kind of capture becomes (docs/loaders.md, "From capture to scene").

* a mesh scene (PLY/OBJ loader): the mesh as it is, aligned;
* RGB-D frames (rgbd, nerfstudio with depth_file_path, COLMAP with MVS depth maps): up, floor
  and scale from the frames' depth (plugins.capture.align), then the frames are moved into that
  world (metric depth) and fused by the TSDF (engine.tsdf, open3d VoxelBlockGrid) into a
  coloured mesh;
* images without depth (a sparse COLMAP model, nerfstudio without depth): an InputError naming
  the two ways forward (dense depth, or monocular depth fitted to the SfM points).

The faces of the result are labelled from geometry in the aligned world (floor: facing up within
10 cm of z = 0; ceiling: facing down in the top 15 cm; wall: near-vertical; the rest clutter), so
the composition and the renderer see a room, not a soup of triangles.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from engine.artifacts import SEM, Frame, Mesh, PointCloud, Scene, SceneData
from engine.errors import InputError
from engine.geometry import project, similarity_pose, transform_points
from engine.stages import CaptureBuilder
from plugins.capture import AsIsConfig, FusionConfig
from plugins.capture import align as al

SFM_FORMATS = {"colmap"}  # depth in the model's units unless the loader says otherwise


def move_frame(f: Frame, A: np.ndarray, s: float) -> Frame:
    depth = None if f.depth is None else (np.asarray(f.depth, np.float32) * np.float32(s))
    pose = f.pose if f.pose is None or not np.all(np.isfinite(f.pose)) else similarity_pose(A, f.pose)
    return dataclasses.replace(f, pose=pose, depth=depth)


def move_data(data: SceneData, A: np.ndarray, s: float, scene: Scene | None) -> SceneData:
    seqs = [dataclasses.replace(q, frames=[move_frame(f, A, s) for f in q.frames])
            for q in data.sequences]
    panos = [dataclasses.replace(p, pose=similarity_pose(A, p.pose),
                                 depth=None if p.depth is None else p.depth * np.float32(s))
             for p in data.panoramas]
    points = None
    if data.points is not None:
        points = PointCloud(np.asarray(data.points.points) @ A[:3, :3].T + A[:3, 3],
                            data.points.colors)
    return dataclasses.replace(data, scene=scene, sequences=seqs, panoramas=panos, points=points)


def sfm_scale(estimate: np.ndarray, frame: Frame, points: np.ndarray, min_points: int,
              agree: float = 0.25) -> float | None:
    """The factor that puts a depth estimate into the SfM model's units: the median of (SfM
    point depth / estimated depth) over the points in front of the camera that project onto
    valid estimate pixels; None when fewer than `min_points` project or fewer than half of them
    agree with that median within `agree` (an estimate that is not a scaled copy of the scene)."""
    uv, z = project(frame.camera.K, transform_points(np.linalg.inv(frame.pose), points))
    front = z > 1e-6
    if front.sum() < min_points:
        return None
    u, v = np.rint(uv[front]).astype(np.int64).T
    h, w = estimate.shape
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    d = estimate[v[inside], u[inside]]
    ok = d > 0
    if ok.sum() < min_points:
        return None
    ratio = z[front][inside][ok] / d[ok]
    scale = float(np.median(ratio))
    if np.mean(np.abs(ratio / scale - 1.0) <= agree) < 0.5:
        return None
    return scale


def kept_views(frames: list[Frame], count: int, width: int) -> list[Frame]:
    """`count` frames evenly spread over the sequence, as photographs for image-based rendering:
    colour (area-averaged) and depth (nearest: no mixed depths at edges) at `width` pixels."""
    import cv2

    if count <= 0 or not frames:
        return []
    pick = np.unique(np.linspace(0, len(frames) - 1, min(count, len(frames))).astype(int))
    out = []
    for f in (frames[i] for i in pick):
        factor = min(1.0, width / f.camera.width)
        camera = f.camera.scaled(factor) if factor < 1.0 else f.camera
        size = (camera.width, camera.height)
        image = np.asarray(f.image, np.float32)
        depth = np.asarray(f.depth, np.float32)
        if factor < 1.0:
            image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
            depth = cv2.resize(depth, size, interpolation=cv2.INTER_NEAREST)
        out.append(Frame(image=image, camera=camera, pose=np.asarray(f.pose, np.float64),
                         depth=depth, name=f.name, timestamp=f.timestamp))
    return out


def label_faces(mesh: Mesh, floor_tol: float = 0.1, ceiling_band: float = 0.15) -> np.ndarray:
    """Per-face semantic codes from the aligned geometry (see the module docstring)."""
    v = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    z = v[:, :, 2].mean(axis=1)
    top = float(np.percentile(z, 99.5)) if len(z) else 0.0
    nz = np.abs(n[:, 2])  # TSDF winding is not guaranteed to face the room: use |n_z|
    out = np.full(len(v), SEM["clutter"], np.uint8)
    out[nz < 0.3] = SEM["wall"]
    out[(nz > 0.9) & (np.abs(z) < floor_tol)] = SEM["floor"]
    out[(nz > 0.9) & (z > top - ceiling_band) & (top > 1.5)] = SEM["ceiling"]
    return out


def drop_small_components(mesh: Mesh, min_faces: int) -> Mesh:
    if min_faces <= 0 or not len(mesh.faces):
        return mesh
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices)),
                                  o3d.utility.Vector3iVector(np.asarray(mesh.faces)))
    cluster, count, _ = m.cluster_connected_triangles()
    cluster, count = np.asarray(cluster), np.asarray(count)
    keep = count[cluster] >= min_faces
    if keep.all() or not keep.any():
        return mesh
    faces = np.asarray(mesh.faces)[keep]
    used = np.zeros(len(mesh.vertices), bool)
    used[faces.reshape(-1)] = True
    remap = np.cumsum(used) - 1
    colors = None if mesh.vertex_colors is None else np.asarray(mesh.vertex_colors)[used]
    return Mesh(np.asarray(mesh.vertices)[used], remap[faces].astype(np.int32),
                vertex_colors=colors)


def decimate(mesh: Mesh, max_faces: int) -> Mesh:
    """Quadric-error decimation to at most `max_faces` faces (open3d), vertex colours kept."""
    if max_faces <= 0 or len(mesh.faces) <= max_faces:
        return mesh
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices)),
                                  o3d.utility.Vector3iVector(np.asarray(mesh.faces)))
    if mesh.vertex_colors is not None:
        m.vertex_colors = o3d.utility.Vector3dVector(np.asarray(mesh.vertex_colors, np.float64))
    m = m.simplify_quadric_decimation(int(max_faces))
    colors = np.asarray(m.vertex_colors, np.float32) if m.has_vertex_colors() else None
    return Mesh(np.asarray(m.vertices, np.float64), np.asarray(m.triangles, np.int32),
                vertex_colors=None if colors is None else np.clip(colors, 0, 1))


def _transform_mesh(mesh: Mesh, A: np.ndarray) -> Mesh:
    v = np.asarray(mesh.vertices, np.float64) @ A[:3, :3].T + A[:3, 3]
    faces = np.asarray(mesh.faces)
    if np.linalg.det(A[:3, :3]) < 0:  # a mirror keeps outward faces outward
        faces = faces[:, ::-1]
    return dataclasses.replace(mesh, vertices=v, faces=np.ascontiguousarray(faces, np.int32))


class FusionCapture(CaptureBuilder):
    """See the module docstring; meta['capture'] holds the alignment (plugins.capture.align)."""

    Config = FusionConfig

    def build(self, data: SceneData) -> SceneData:
        c = self.config
        if c.align not in ("auto", "always", "never"):
            from engine.errors import ConfigError

            raise ConfigError(f"capture.align={c.align!r}; use auto, always or never")
        where = f"capture '{data.name}'"
        fmt = str(data.meta.get("format", ""))
        has_mesh = data.scene is not None and data.scene.mesh is not None and \
            len(data.scene.mesh.faces) > 0
        aligning = c.align == "always" or (c.align == "auto" and bool(fmt))
        if has_mesh and not aligning:
            return data
        frames, estimated = self._depth_frames(data, where) if not has_mesh else ([], {})
        poses = [f.pose for q in data.sequences for f in q.frames
                 if f.pose is not None and np.all(np.isfinite(f.pose))]
        metric = not (fmt in SFM_FORMATS or data.meta.get("depth") == "model units")
        if has_mesh:
            pts, nrm, wts = al.mesh_samples(data.scene.mesh)
        else:
            pts, nrm, wts = al.depth_samples(frames, stride=4, max_frames=c.align_frames)
            poses = [f.pose for f in frames]
        if aligning:
            a = al.estimate(pts, nrm, wts, poses, up=c.up, yaw=c.yaw, scale=c.scale,
                            metric=metric, camera_height=c.camera_height,
                            floor_share=c.floor_share, min_floor_area=c.min_floor_area,
                            where=where)
            A, s, record = a.T_world_capture, a.scale, a.as_dict()
        else:
            s = float(c.scale or 1.0)
            A = np.diag([s, s, s, 1.0])
            record = {"T_world_capture": A.tolist(), "scale": s, "up_source": "none (align=never)"}
        if has_mesh:
            mesh = _transform_mesh(data.scene.mesh, A)
            base = data.scene
            record["source"] = "mesh"
        else:
            moved = [move_frame(f, A, s) for f in frames]
            mesh = self._fuse(moved, where)
            base = Scene(name=data.name, views=kept_views(moved, c.views, c.view_width))
            record["source"] = f"tsdf of {len(moved)} frames"
            record["frames_fused"] = len(moved)
            if estimated:
                record["monocular_depth"] = estimated
        mesh = decimate(drop_small_components(mesh, c.min_component_faces), c.max_faces)
        if not len(mesh.faces):
            raise InputError(f"{where}: the fused mesh is empty (depth beyond capture.depth_max="
                             f"{c.depth_max} m, or poses that do not agree)")
        if aligning:
            mesh.face_semantic = label_faces(mesh)
        lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
        record["extent_m"] = (hi - lo).tolist()
        record["lo_m"] = lo.tolist()
        scene = dataclasses.replace(base, mesh=mesh, tsdf=None, name=base.name or data.name)
        out = move_data(data, A, s, scene)
        return dataclasses.replace(out, meta={**data.meta, "capture": record})

    def _depth_frames(self, data: SceneData, where: str) -> tuple[list[Frame], dict]:
        """The frames to fuse, and (when their depth was estimated) how: see _monocular_frames."""
        c = self.config
        seqs = data.sequences
        if c.sequence:
            seqs = [q for q in seqs if q.name == c.sequence]
            if not seqs:
                raise InputError(f"{where}: no sequence named {c.sequence!r}; have "
                                 f"{[q.name for q in data.sequences]}")
        seq = next((q for q in seqs if any(f.depth is not None for f in q.frames)), None)
        if seq is None and c.depth and any(q.frames for q in seqs):
            return self._monocular_frames(data, next(q for q in seqs if q.frames), where)
        if seq is None:
            fmt = data.meta.get("format", "")
            if any(q.frames for q in seqs):
                raise InputError(
                    f"{where}: the {fmt or 'scene source'} capture has images but no depth, so "
                    "there is no surface to fuse; either give it dense depth (COLMAP: run "
                    "image_undistorter + patch_match_stereo and point colmap.path at "
                    "dense/sparse so stereo/depth_maps is read; nerfstudio: depth_file_path per "
                    "frame) or estimate it with a monocular depth plugin from local weights "
                    "whose scale is fitted to the SfM points (capture_a.depth=depth_anything "
                    "+capture_a.depth_settings.model=<local folder>, or capture_b...)")
            raise InputError(f"{where}: the scene source gave no mesh and no frames (format "
                             f"{fmt or '?'}); the capture stage needs RGB-D frames or a mesh")
        frames = [f for f in seq.frames if f.depth is not None and f.pose is not None
                  and np.all(np.isfinite(f.pose))]
        frames = frames[:: c.frame_stride]
        if c.max_frames > 0 and len(frames) > c.max_frames:
            pick = np.unique(np.linspace(0, len(frames) - 1, c.max_frames).astype(int))
            frames = [frames[i] for i in pick]
        if not frames:
            raise InputError(f"{where}: sequence '{seq.name}' has no frame with depth and a pose")
        return frames, {}

    def _monocular_frames(self, data: SceneData, seq, where: str) -> tuple[list[Frame], dict]:
        """The sequence's posed frames with depth from the `depth` plugin, each estimate scaled
        to the capture's SfM points it sees (the median of SfM depth / estimated depth over the
        points that project into the frame); frames that see fewer than `min_points` points,
        or whose estimate agrees with too few of them, are left out."""
        from engine.registry import registry

        c = self.config
        if data.points is None or not len(data.points.points):
            raise InputError(f"{where}: capture.depth={c.depth} fits each estimate's scale to the "
                             "capture's SfM points, and this capture has none; give a COLMAP "
                             "model with points3D, or dense depth")
        estimator = registry().build("depth", c.depth, dict(c.depth_settings))
        points = np.asarray(data.points.points, np.float64)
        frames = [f for f in seq.frames if f.pose is not None and np.all(np.isfinite(f.pose))]
        frames = frames[:: c.frame_stride]
        if c.max_frames > 0 and len(frames) > c.max_frames:
            pick = np.unique(np.linspace(0, len(frames) - 1, c.max_frames).astype(int))
            frames = [frames[i] for i in pick]
        out, dropped = [], 0
        for f in frames:
            estimate = np.asarray(estimator.estimate(f), np.float32)
            scale = sfm_scale(estimate, f, points, c.min_points)
            if scale is None:
                dropped += 1
                continue
            out.append(dataclasses.replace(f, depth=estimate * np.float32(scale)))
        if not out:
            raise InputError(f"{where}: no frame's depth estimate ({c.depth}) could be scaled to "
                             f"the SfM points (each needs {c.min_points} points it sees, most "
                             "agreeing within 25 %); check the depth plugin's weights, or lower "
                             "capture.min_points")
        return out, {"plugin": c.depth, "frames": len(out), "frames_without_scale": dropped}

    def _fuse(self, frames: list[Frame], where: str) -> Mesh:
        from engine.tsdf import extract_mesh, integrate_frame, new_grid

        c = self.config
        grid = new_grid(c.voxel_size, 8, c.block_count, labels=False)
        touched = 0
        for f in frames:
            touched += integrate_frame(grid, dataclasses.replace(f, space=None),
                                       voxel_size=c.voxel_size, depth_max=c.depth_max,
                                       trunc_voxels=c.trunc_voxels)
        if touched == 0:
            raise InputError(f"{where}: no depth within capture.depth_max={c.depth_max} m")
        return extract_mesh(grid, None, c.weight_threshold)


class AsIsCapture(CaptureBuilder):
    """The scene source's scene as it is (generated scenes are already in Doorway's world)."""

    Config = AsIsConfig

    def build(self, data: SceneData) -> SceneData:
        if data.scene is None or data.scene.mesh is None or not len(data.scene.mesh.faces):
            raise InputError(f"capture=as_is: scene source gave '{data.name}' without a mesh; "
                             "use capture=fusion to reconstruct RGB-D captures")
        return data

