"""open3d VoxelBlockGrid <-> TsdfVolume, frame integration, mesh extraction.

Why VoxelBlockGrid: open3d 0.20's legacy `ScalableTSDFVolume` integrates nothing (REFERENCE.md);
the tensor VoxelBlockGrid works and exposes its hash map, so its contents can be stored as plain
arrays (a `TsdfVolume` artifact) and rebuilt later to continue integrating a cached volume.

Space labels are a majority vote: the grid carries a 3-channel `space_votes` attribute (votes for
A, B, T); each integrated frame that carries `space` adds one vote per voxel within the truncation
band where the frame's pixel has a label. The stored label is the arg-max (0 where no votes). When a
grid is rebuilt from a `TsdfVolume`, its stored label counts as `weight` votes, so continuing the
integration keeps the old majority unless new frames outvote it.

It lives in the engine because it is the artifact's own behaviour: the reconstructor integrates
with it and the renderer meshes TSDF-only scenes with it (open3d is imported lazily).
"""

from __future__ import annotations

import numpy as np

from engine.artifacts import Frame, Mesh, TsdfVolume
from engine.errors import InputError
from engine.geometry import check_depth, invert_pose

SPACE_CLASSES = 3  # labels 1..3 (A, B, T); 0 = none


def _o3d():
    import open3d as o3d
    import open3d.core as o3c

    return o3d, o3c


def new_grid(voxel_size: float, block_resolution: int = 8, block_count: int = 4000,
             labels: bool = True):
    """An empty grid with tsdf/weight/color (and space_votes) attributes, on the CPU."""
    o3d, o3c = _o3d()
    names, dtypes, channels = ["tsdf", "weight", "color"], [o3c.float32] * 3, [1, 1, 3]
    if labels:
        names.append("space_votes")
        dtypes.append(o3c.float32)
        channels.append(SPACE_CLASSES)
    return o3d.t.geometry.VoxelBlockGrid(
        attr_names=tuple(names), attr_dtypes=tuple(dtypes), attr_channels=tuple(channels),
        voxel_size=float(voxel_size), block_resolution=int(block_resolution),
        block_count=int(block_count), device=o3c.Device("CPU:0"))


def _has_votes(grid) -> bool:
    # attribute() of a missing name warns and returns an empty tensor: count the value tensors
    return len(grid.hashmap().value_tensors()) > 3


def integrate_frame(grid, frame: Frame, *, voxel_size: float, depth_max: float,
                    trunc_voxels: float) -> int:
    """Fuse one posed RGB-D frame (z-depth metres, T_world_cam); returns the number of blocks it
    touched. Space labels (when the frame has them) vote in the voxels within the band."""
    o3d, o3c = _o3d()
    if frame.depth is None:
        raise InputError(f"tsdf: frame '{frame.name}' has no depth; the TSDF fuses RGB-D frames")
    check_depth(frame.depth, f"frame '{frame.name}' depth")
    depth = np.ascontiguousarray(frame.depth, dtype=np.float32)
    h, w = depth.shape
    if frame.image.shape[:2] != (h, w):
        raise InputError(f"tsdf: frame '{frame.name}' image {frame.image.shape[:2]} and depth "
                         f"{(h, w)} differ in size")
    color = np.ascontiguousarray(np.clip(frame.image[..., :3], 0, 1), dtype=np.float32)
    K = np.asarray(frame.camera.K, dtype=np.float64)
    extrinsic = invert_pose(np.asarray(frame.pose, dtype=np.float64))  # world -> camera
    depth_img = o3d.t.geometry.Image(o3c.Tensor(depth))
    color_img = o3d.t.geometry.Image(o3c.Tensor(color))
    K_t, E_t = o3c.Tensor(K), o3c.Tensor(extrinsic)
    blocks = grid.compute_unique_block_coordinates(depth_img, K_t, E_t, 1.0, float(depth_max),
                                                   float(trunc_voxels))
    if blocks.shape[0] == 0:
        return 0
    grid.integrate(blocks, depth_img, color_img, K_t, E_t, 1.0, float(depth_max),
                   float(trunc_voxels))
    if frame.space is not None and np.shape(frame.space) != (h, w):
        raise InputError(f"tsdf: frame '{frame.name}' space labels {np.shape(frame.space)} and "
                         f"depth {(h, w)} differ in size")
    if frame.space is not None and _has_votes(grid):
        _vote_space(grid, blocks, depth, np.asarray(frame.space), K, extrinsic,
                    trunc=trunc_voxels * voxel_size, depth_max=depth_max)
    return int(blocks.shape[0])


def _vote_space(grid, blocks, depth, space, K, extrinsic, *, trunc, depth_max):
    """One vote per voxel of the touched blocks whose projected pixel is labelled and whose signed
    distance to that pixel's surface lies within the truncation band."""
    buf, found = grid.hashmap().find(blocks)
    coords, flat = grid.voxel_coordinates_and_flattened_indices(buf[found])
    flat = flat.numpy()
    # numpy() shares the grid's memory: read the fused tsdf and write votes in place. Only voxels
    # near a fused surface (|tsdf| < 1 in truncation units) can be in this frame's band.
    tsdf = grid.attribute("tsdf").numpy().reshape(-1)
    weight = grid.attribute("weight").numpy().reshape(-1)
    near = np.flatnonzero((np.abs(tsdf[flat]) < 1.0) & (weight[flat] > 0))
    flat = flat[near]
    xyz = coords.numpy()[near]
    R, t = extrinsic[:3, :3], extrinsic[:3, 3]
    # three explicit rows instead of `xyz @ R.T`: a BLAS call here stalls on a loaded machine
    x, y, z = (xyz[:, 0] * R[i, 0] + xyz[:, 1] * R[i, 1] + xyz[:, 2] * R[i, 2] + t[i]
               for i in range(3))
    front = np.flatnonzero(z > 1e-6)
    x, y, z, flat = x[front], y[front], z[front], flat[front]
    u = np.round(K[0, 0] * x / z + K[0, 2]).astype(np.int64)
    v = np.round(K[1, 1] * y / z + K[1, 2]).astype(np.int64)
    h, w = depth.shape
    inside = np.flatnonzero((u >= 0) & (u < w) & (v >= 0) & (v < h))
    u, v, z, flat = u[inside], v[inside], z[inside], flat[inside]
    d = depth[v, u]
    lab = space[v, u].astype(np.int64)
    keep = (d > 0) & (d <= depth_max) & (np.abs(d - z) <= trunc) & (lab >= 1) & \
        (lab <= SPACE_CLASSES)
    votes = grid.attribute("space_votes").numpy().reshape(-1, SPACE_CLASSES)
    votes[flat[keep], lab[keep] - 1] += 1.0


def grid_to_volume(grid, voxel_size: float, block_resolution: int) -> TsdfVolume:
    """The grid's active blocks as plain arrays (block keys sorted for a stable order)."""
    hashmap = grid.hashmap()
    buf = hashmap.active_buf_indices()
    r = int(block_resolution)
    if buf.shape[0] == 0:
        empty = np.zeros((0, r, r, r), np.float32)
        return TsdfVolume(float(voxel_size), r, np.zeros((0, 3), np.int32), empty, empty.copy(),
                          np.zeros((0, r, r, r, 3), np.float32), np.zeros((0, r, r, r), np.uint8))
    keys = hashmap.key_tensor()[buf].numpy().astype(np.int32)
    order = np.lexsort(keys.T[::-1])
    buf_np = buf.numpy()[order]

    def take(name, channels):
        a = grid.attribute(name).numpy()[buf_np]
        return a.reshape((len(buf_np), r, r, r) + ((channels,) if channels > 1 else ()))

    space = None  # no labelled frame ever voted: the volume has no space labels
    if _has_votes(grid):
        votes = take("space_votes", SPACE_CLASSES)
        if votes.max() > 0:
            space = np.where(votes.max(axis=-1) > 0, votes.argmax(axis=-1) + 1, 0).astype(np.uint8)
    return TsdfVolume(
        voxel_size=float(voxel_size), block_resolution=r, block_keys=keys[order],
        tsdf=take("tsdf", 1).astype(np.float32), weight=take("weight", 1).astype(np.float32),
        color=take("color", 3).astype(np.float32), space=space)


def volume_to_grid(volume: TsdfVolume, block_count: int | None = None):
    """Rebuild a VoxelBlockGrid from a TsdfVolume (to continue integrating a cached volume)."""
    _, o3c = _o3d()
    r = int(volume.block_resolution)
    n = len(volume.block_keys)
    for name in ("tsdf", "weight"):
        arr = getattr(volume, name)
        if arr.shape != (n, r, r, r):
            raise InputError(f"TsdfVolume.{name}: expected shape {(n, r, r, r)}, got {arr.shape}")
    grid = new_grid(volume.voxel_size, r, max(int(block_count or 0), 2 * n, 1000), labels=True)
    if n == 0:
        return grid
    keys = o3c.Tensor(np.ascontiguousarray(volume.block_keys, dtype=np.int32))
    buf, ok = grid.hashmap().activate(keys)
    if not bool(ok.numpy().all()):
        raise InputError("TsdfVolume.block_keys has duplicate blocks; the volume is corrupt")
    _put(grid, "tsdf", buf, volume.tsdf[..., None])
    _put(grid, "weight", buf, volume.weight[..., None])
    color = volume.color if volume.color is not None else np.zeros((n, r, r, r, 3), np.float32)
    _put(grid, "color", buf, color)
    votes = np.zeros((n, r, r, r, SPACE_CLASSES), np.float32)
    if volume.space is not None:
        lab = volume.space.astype(np.int64)
        for k in range(1, SPACE_CLASSES + 1):
            votes[..., k - 1] = np.where(lab == k, np.maximum(volume.weight, 1.0), 0.0)
    _put(grid, "space_votes", buf, votes)
    return grid


def _put(grid, name, buf, values):
    _, o3c = _o3d()
    attr = grid.attribute(name)
    attr[buf] = o3c.Tensor(np.ascontiguousarray(values, dtype=np.float32).reshape(
        (len(values),) + tuple(attr.shape[1:])))


def extract_mesh(grid, volume: TsdfVolume | None = None, weight_threshold: float = 1.0) -> Mesh:
    """Marching-cubes mesh with vertex colours; `face_space` from the nearest voxel's label."""
    tmesh = grid.extract_triangle_mesh(weight_threshold=float(weight_threshold))
    if "positions" not in tmesh.vertex or tmesh.vertex.positions.shape[0] == 0:
        return Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32),
                    vertex_colors=np.zeros((0, 3), np.float32))
    vertices = tmesh.vertex.positions.numpy().astype(np.float64)
    faces = tmesh.triangle.indices.numpy().astype(np.int32)
    colors = None
    if "colors" in tmesh.vertex:
        colors = np.clip(tmesh.vertex.colors.numpy(), 0, 1).astype(np.float32)
    face_space = None
    if volume is not None and volume.space is not None and len(faces):
        centroids = vertices[faces].mean(axis=1)
        face_space = voxel_labels_at(volume, centroids)
    return Mesh(vertices, faces, vertex_colors=colors, face_space=face_space)


def voxel_labels_at(volume: TsdfVolume, points: np.ndarray) -> np.ndarray:
    """Space label of the voxel nearest to each point (0 outside the allocated blocks)."""
    r = volume.block_resolution
    vidx = np.round(np.asarray(points) / volume.voxel_size).astype(np.int64)
    block = np.floor_divide(vidx, r)
    local = vidx - block * r
    keys = volume.block_keys.astype(np.int64)
    code = _encode(keys)
    order = np.argsort(code)
    sorted_code = code[order]
    q = _encode(block)
    pos = np.clip(np.searchsorted(sorted_code, q), 0, len(sorted_code) - 1)
    hit = sorted_code[pos] == q
    out = np.zeros(len(q), np.uint8)
    b = order[pos[hit]]
    lx, ly, lz = local[hit, 0], local[hit, 1], local[hit, 2]
    # open3d flattens a block's voxels x fastest: index = (z * r + y) * r + x
    out[hit] = volume.space.reshape(len(keys), -1)[b, (lz * r + ly) * r + lx]
    return out


def _encode(k: np.ndarray) -> np.ndarray:
    k = np.asarray(k, dtype=np.int64) + (1 << 20)
    return (k[:, 0] << 42) | (k[:, 1] << 21) | k[:, 2]
