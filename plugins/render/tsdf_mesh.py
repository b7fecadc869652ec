"""A renderable mesh from a TsdfVolume (for scenes that carry only a TSDF).

The volume's blocks are put back into an open3d VoxelBlockGrid and meshed by its marching cubes;
vertex colours come from the volume, face space labels from the voxel nearest each face centre
(open3d flattens a block's voxels x fastest: index = (z * r + y) * r + x)."""

from __future__ import annotations

import numpy as np

from engine.artifacts import Mesh, TsdfVolume
from engine.errors import InputError


def tsdf_to_mesh(volume: TsdfVolume, weight_threshold: float = 1.0) -> Mesh:
    import open3d as o3d
    import open3d.core as o3c

    r = int(volume.block_resolution)
    n = len(volume.block_keys)
    if n == 0:
        raise InputError("TSDF scene has no allocated blocks; integrate frames before rendering")
    grid = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight", "color"), attr_dtypes=(o3c.float32,) * 3,
        attr_channels=(1, 1, 3), voxel_size=float(volume.voxel_size), block_resolution=r,
        block_count=max(2 * n, 64), device=o3c.Device("CPU:0"))
    buf, _ok = grid.hashmap().activate(o3c.Tensor(np.ascontiguousarray(volume.block_keys, np.int32)))
    color = volume.color if volume.color is not None else np.full((n, r, r, r, 3), 0.6, np.float32)
    for name, values in (("tsdf", volume.tsdf[..., None]), ("weight", volume.weight[..., None]),
                         ("color", color)):
        attr = grid.attribute(name)
        attr[buf] = o3c.Tensor(np.ascontiguousarray(values, np.float32).reshape(
            (n,) + tuple(attr.shape[1:])))
    tmesh = grid.extract_triangle_mesh(weight_threshold=float(weight_threshold))
    if "positions" not in tmesh.vertex or tmesh.vertex.positions.shape[0] == 0:
        raise InputError("TSDF scene has no surface (no zero crossing above the weight threshold)")
    vertices = tmesh.vertex.positions.numpy().astype(np.float64)
    faces = tmesh.triangle.indices.numpy().astype(np.int32)
    colors = np.clip(tmesh.vertex.colors.numpy(), 0, 1).astype(np.float32) \
        if "colors" in tmesh.vertex else None
    face_space = None
    if volume.space is not None:
        face_space = _labels_at(volume, vertices[faces].mean(axis=1))
    return Mesh(vertices, faces, vertex_colors=colors, face_space=face_space)


def _labels_at(volume: TsdfVolume, points: np.ndarray) -> np.ndarray:
    r = volume.block_resolution
    vidx = np.round(points / volume.voxel_size).astype(np.int64)
    block = np.floor_divide(vidx, r)
    local = vidx - block * r
    lookup = {tuple(k): i for i, k in enumerate(np.asarray(volume.block_keys, np.int64))}
    out = np.zeros(len(points), np.uint8)
    flat = np.asarray(volume.space).reshape(len(volume.block_keys), -1)
    for i, (b, loc) in enumerate(zip(map(tuple, block), local)):
        j = lookup.get(b)
        if j is not None:
            out[i] = flat[j, (loc[2] * r + loc[1]) * r + loc[0]]
    return out
