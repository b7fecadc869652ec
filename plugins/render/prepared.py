"""What the renderer builds once per scene: the Embree scene, per-face label tables, the texture
atlas of its materials, and the vectorised shading that uses them."""

from __future__ import annotations

import collections
import dataclasses
import json

import numpy as np

from engine.artifacts import Lighting, Material, Mesh, Scene
from engine.scene_ops import face_labels, material_frame
from plugins.render.textures import EMISSIVE_KINDS, bake, chart_size

_BAKED: collections.OrderedDict[str, np.ndarray] = collections.OrderedDict()
_BAKE_CACHE_SIZE = 96
GREY = np.array([0.6, 0.6, 0.6], np.float32)


def _bake_cached(material: Material, max_texels: int) -> np.ndarray:
    """Packed RGBA uint32 texels of a material (baking is the slow part; materials repeat)."""
    frame_free = {k: v for k, v in material.params.items() if not k.startswith("frame_")}
    key = json.dumps([material.kind, list(material.base_color), list(material.accent_color),
                      material.scale, material.seed, sorted(frame_free.items()), max_texels])
    img = _BAKED.get(key)
    if img is None:
        rgb = bake(material, max_texels)
        rgba = np.concatenate([np.round(rgb * 255).astype(np.uint8),
                               np.full(rgb.shape[:2] + (1,), 255, np.uint8)], axis=-1)
        img = np.ascontiguousarray(rgba).view(np.uint32)[..., 0]
        _BAKED[key] = img
        while len(_BAKED) > _BAKE_CACHE_SIZE:
            _BAKED.popitem(last=False)
    else:
        _BAKED.move_to_end(key)
    return img


@dataclasses.dataclass
class PreparedScene:
    raycaster: object
    vertices: np.ndarray
    faces: np.ndarray
    face_semantic: np.ndarray
    face_space: np.ndarray
    face_material: np.ndarray  # int32, -1: no material
    vertex_colors: np.ndarray | None
    atlas: np.ndarray  # flat uint32 packed RGBA texels of every material
    mat_offset: np.ndarray  # int64 per material: start in the atlas
    mat_w: np.ndarray  # int64 texels along s
    mat_h: np.ndarray  # int64 texels along t
    mat_inv_texel_s: np.ndarray  # float32
    mat_inv_texel_t: np.ndarray
    mat_s0: np.ndarray
    mat_t0: np.ndarray
    mat_emissive: np.ndarray  # bool
    mat_frames: np.ndarray | None  # M x 4 x 4 world-from-material, None when all are identity

    def shade(self, lighting: Lighting, points, normals, face, uvs, config, rays_origin=None):
        """RGB (Nx3 float32) of hit points with viewer-facing unit normals."""
        n = len(face)
        albedo = np.empty((n, 3), np.float32)
        mat = self.face_material[face]
        textured = mat >= 0
        emissive = np.zeros(n, bool)
        if textured.any():
            sel = np.flatnonzero(textured) if not textured.all() else slice(None)
            m = mat[sel]
            albedo[sel] = self._texture(m, points[sel], normals[sel])
            emissive[sel] = self.mat_emissive[m]
        if not textured.all():
            rest = np.flatnonzero(~textured)
            if self.vertex_colors is not None and uvs is not None:
                tri = self.faces[face[rest]]
                u, v = uvs[rest, 0:1], uvs[rest, 1:2]
                vc = self.vertex_colors
                albedo[rest] = (1.0 - u - v) * vc[tri[:, 0]] + u * vc[tri[:, 1]] + v * vc[tri[:, 2]]
                if not config.vertex_color_lighting:  # captured colours already hold the light
                    emissive[rest] = True
            else:
                albedo[rest] = GREY
        light = _lighting(lighting, points, normals, config, self if config.shadows else None)
        light[emissive] = 1.0
        rgb = albedo * light
        np.clip(rgb, 0.0, 1.0, out=rgb)
        return rgb

    def _texture(self, m, points, normals):
        if self.mat_frames is not None:  # move points and normals into each material's frame
            inv = np.linalg.inv(self.mat_frames).astype(np.float32)[m]
            points = np.einsum("nij,nj->ni", inv[:, :3, :3], points) + inv[:, :3, 3]
            normals = np.einsum("nij,nj->ni", inv[:, :3, :3], normals)
        nx, ny, nz = normals[:, 0], normals[:, 1], normals[:, 2]
        horizontal = np.abs(nz) > 0.7
        inv_len = 1.0 / np.maximum(np.sqrt(nx * nx + ny * ny), 1e-6)
        s = np.where(horizontal, points[:, 0], (points[:, 1] * nx - points[:, 0] * ny) * inv_len)
        t = np.where(horizontal, points[:, 1], points[:, 2])
        i = np.floor((s - self.mat_s0[m]) * self.mat_inv_texel_s[m]).astype(np.int64)
        j = np.floor((t - self.mat_t0[m]) * self.mat_inv_texel_t[m]).astype(np.int64)
        w, h = self.mat_w[m], self.mat_h[m]
        idx = self.mat_offset[m] + (j % h) * w + (i % w)
        texels = np.take(self.atlas, idx).view(np.uint8).reshape(-1, 4)[:, :3]
        return texels.astype(np.float32) * np.float32(1.0 / 255.0)


def _lighting(lighting: Lighting, points, normals, config, shadow_scene):
    """Per-point RGB irradiance factor: ambient + directional + point lights."""
    color = np.asarray(lighting.color, np.float32)
    ambient_color = np.float32(lighting.ambient) * (0.5 + 0.5 * color)
    d = np.asarray(lighting.direction, np.float32)
    d = d / max(float(np.linalg.norm(d)), 1e-9)
    lambert = np.maximum(normals @ -d, 0.0) * np.float32(lighting.intensity)
    light = ambient_color + lambert[:, None] * color
    radius = np.float32(config.light_radius)
    for k, pl in enumerate(lighting.point_lights):
        pos = np.asarray(pl[:3], np.float32)
        power = np.float32(pl[3] if len(pl) > 3 else 1.0)
        pl_color = np.asarray(pl[4:7], np.float32) if len(pl) >= 7 else color
        to_light = pos - points
        dist2 = np.einsum("ij,ij->i", to_light, to_light)
        inv_d = 1.0 / np.sqrt(np.maximum(dist2, 1e-8))
        cos = np.einsum("ij,ij->i", normals, to_light) * inv_d
        contrib = np.maximum(cos, 0.0) * power / (1.0 + dist2 / (radius * radius))
        if shadow_scene is not None:
            contrib *= ~_occluded(shadow_scene, points, normals, to_light, dist2)
        light += contrib[:, None] * pl_color
    return light


def _occluded(prep, points, normals, to_light, dist2):
    import open3d as o3d

    dist = np.sqrt(np.maximum(dist2, 1e-8))
    rays = np.empty((len(points), 6), np.float32)
    rays[:, :3] = points + normals * 2e-3
    rays[:, 3:] = to_light / dist[:, None]
    # a hit closer than the light blocks it (test_occlusions takes one tfar for all rays)
    hits = prep.raycaster.cast_rays(o3d.core.Tensor.from_numpy(rays))["t_hit"].numpy()
    return hits < dist - 5e-3


def _mesh_from_tsdf(scene: Scene) -> Mesh:
    from plugins.render.tsdf_mesh import tsdf_to_mesh

    return tsdf_to_mesh(scene.tsdf)


def prepare(scene: Scene, max_texels: int = 1_200_000) -> PreparedScene:
    import open3d as o3d

    mesh = scene.mesh if scene.mesh is not None else _mesh_from_tsdf(scene)
    vertices = np.ascontiguousarray(mesh.vertices, np.float32)
    faces = np.ascontiguousarray(mesh.faces, np.uint32)
    if len(faces) == 0:
        from engine.errors import InputError

        raise InputError(f"scene '{scene.name}' has an empty mesh; nothing to render")
    raycaster = o3d.t.geometry.RaycastingScene()
    tmesh = o3d.t.geometry.TriangleMesh()
    tmesh.vertex.positions = o3d.core.Tensor(vertices)
    tmesh.triangle.indices = o3d.core.Tensor(faces)
    raycaster.add_triangles(tmesh)

    face_material = face_labels(mesh, "face_material").astype(np.int32)
    n_mat = len(scene.materials)
    face_material[face_material >= n_mat] = -1
    textures = [_bake_cached(m, max_texels) for m in scene.materials]
    sizes = [tex.size for tex in textures]
    offset = np.cumsum([0] + sizes[:-1]).astype(np.int64) if textures else np.zeros(0, np.int64)
    atlas = np.concatenate([t.reshape(-1) for t in textures]) if textures else np.zeros(1, np.uint32)
    w = np.array([t.shape[1] for t in textures], np.int64)
    h = np.array([t.shape[0] for t in textures], np.int64)
    charts = [chart_size(m) for m in scene.materials]
    inv_ts = np.array([w[k] / c[0] for k, c in enumerate(charts)], np.float32)
    inv_tt = np.array([h[k] / c[1] for k, c in enumerate(charts)], np.float32)
    s0 = np.array([float(m.params.get("s0", 0.0)) for m in scene.materials], np.float32)
    t0 = np.array([float(m.params.get("t0", 0.0)) for m in scene.materials], np.float32)
    emissive = np.array([m.kind in EMISSIVE_KINDS for m in scene.materials], bool)
    frames = np.stack([material_frame(m) for m in scene.materials]) if n_mat else None
    if frames is not None and np.allclose(frames, np.eye(4)):
        frames = None
    colors = None if mesh.vertex_colors is None else np.ascontiguousarray(mesh.vertex_colors, np.float32)
    return PreparedScene(
        raycaster=raycaster, vertices=vertices, faces=faces.astype(np.int64),
        face_semantic=face_labels(mesh, "face_semantic"), face_space=face_labels(mesh, "face_space"),
        face_material=face_material, vertex_colors=colors, atlas=atlas, mat_offset=offset,
        mat_w=w, mat_h=h, mat_inv_texel_s=inv_ts, mat_inv_texel_t=inv_tt, mat_s0=s0, mat_t0=t0,
        mat_emissive=emissive, mat_frames=frames,
    )
