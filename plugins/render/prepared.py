"""What the renderer builds once per scene, and the shading that uses it.

Built once (per Scene object): the Embree scene; per-face tables (labels, emissive flag); the
texture atlas (every material baked to a power-of-two image, packed RGBA uint32, concatenated);
and per-face texture charts: the chart coordinates of the three corners of every textured face,
in texels (see plugins.render.textures for the chart rules). A hit then costs a barycentric
interpolation of its face's chart corners (open3d returns the barycentrics), a bit-masked wrap
and one gather from the atlas.

Shading is computed per face where it can be (see PreparedScene.shade_into) and per ray
otherwise, in one compiled pass over the rays (plugins.render.kernels), in chunks on two threads.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from engine.artifacts import Lighting, Material, Mesh, Scene
from engine.errors import InputError
from engine.scene_ops import face_labels, material_frame
from plugins.render import kernels
from plugins.render.textures import EMISSIVE_KINDS, bake, chart_size

_BAKED: collections.OrderedDict[str, np.ndarray] = collections.OrderedDict()
_BAKE_CACHE_SIZE = 128
_BAKE_LOCK = threading.Lock()
GREY = np.float32(0.6)
_POOL: ThreadPoolExecutor | None = None
_POOL_PID = -1
_INV255 = np.float32(1.0 / 255.0)
CHUNK = 65536  # rays per shading task (small enough to stay in cache, big enough to amortise)


def _bake_cached(material: Material, max_texels: int) -> np.ndarray:
    """Packed RGBA uint32 texels (H x W) of a material; baking is the slow part, materials repeat."""
    frame_free = {k: v for k, v in material.params.items() if not k.startswith("frame_")}
    key = json.dumps([material.kind, list(material.base_color), list(material.accent_color),
                      material.scale, material.seed, sorted(frame_free.items()), max_texels])
    with _BAKE_LOCK:
        img = _BAKED.get(key)
        if img is not None:
            _BAKED.move_to_end(key)
            return img
    rgb = bake(material, max_texels)  # outside the lock: two threads bake in parallel
    rgba = np.concatenate([np.round(rgb * 255).astype(np.uint8),
                           np.full(rgb.shape[:2] + (1,), 255, np.uint8)], axis=-1)
    img = np.ascontiguousarray(rgba).view(np.uint32)[..., 0]
    with _BAKE_LOCK:
        _BAKED[key] = img
        while len(_BAKED) > _BAKE_CACHE_SIZE:
            _BAKED.popitem(last=False)
    return img


@dataclasses.dataclass
class PreparedScene:
    raycaster: object
    vertices: np.ndarray
    faces: np.ndarray  # int64
    face_semantic: np.ndarray  # M + 1 uint8; the last entry is what a miss gets
    face_space: np.ndarray  # M + 1 uint8
    face_textured: np.ndarray  # M + 1 bool (a miss counts as textured: nothing to fix up)
    face_emissive: np.ndarray  # M bool
    any_untextured: bool
    any_emissive: bool
    vertex_colors: np.ndarray | None
    atlas: np.ndarray  # flat uint32 packed RGBA texels of every material
    chart: np.ndarray  # 6 x (M + 1) float32: s0, ds1, ds2, t0, dt1, dt2 (texels)
    texture: np.ndarray  # 4 x (M + 1) int32: atlas offset, width - 1, height - 1, log2(width)
    face_normal: np.ndarray  # M x 3 float64 unit normals, Embree's orientation (v1-v0 x v2-v0)
    face_offset: np.ndarray  # M float64: n . v0, the face's plane

    @property
    def miss_face(self) -> int:
        """The table row a ray that hits nothing reads (zero light, zero labels)."""
        return len(self.faces)

    # -- shading -------------------------------------------------------------------------------

    def shade_into(self, lighting: Lighting, config, pose, rays_cam, rays, prim, normals, uvs, out,
                   background):
        """Shade the cast's hits chunk by chunk on two threads. `rays_cam` are the camera-frame
        directions (3 x N), `rays` the cast's N x 6 world rays; `out` holds t (range along the
        ray; misses become 0) and receives hit, image, normals (facing the viewer; the array may
        be `normals` itself), semantic and space.

        The faces are planar, so what depends on the face and the camera but not on the point
        is computed once per face: the sign that turns the normal towards the camera, the
        ambient + directional light, and each point light's n . (light - point) (constant over
        a plane). Per ray remain the texel lookup, the point lights' distance falloff and the
        label gathers: one compiled loop (plugins.render.kernels.shade)."""
        view = self._view(lighting, config, pose, prim)
        lit, use_lit = _NO_MASK, False
        if config.shadows and len(view.group):
            lit, use_lit = self._unshadowed(view, rays_cam, rays, prim, normals, out["t"]), True
        vc = self.vertex_colors if self.vertex_colors is not None else _NO_COLORS
        in_chunks(len(prim), lambda a, b: kernels.shade(
            a, b, out["t"], prim, normals, uvs, rays_cam,
            view.sign, view.base, self.face_semantic, self.face_space, self.face_textured,
            self.chart, self.texture, self.atlas,
            view.numer, view.q, view.group, view.colors, view.inv_r2, lit, use_lit,
            self.faces, vc, bool(config.vertex_color_lighting), GREY,
            np.asarray(background, np.float32), self.miss_face,
            out["hit"], out["image"], out["normals"], out["semantic"], out["space"]))

    def _view(self, lighting: Lighting, config, pose, prim) -> _View:
        M = len(self.faces)
        R = np.asarray(pose[:3, :3], np.float64)
        origin = np.asarray(pose[:3, 3], np.float64)
        if M <= len(prim):
            idx = slice(0, M)
        else:  # a large mesh seen by few rays: only the faces they hit
            touched = np.zeros(M + 1, bool)
            touched[np.minimum(prim, M)] = True
            idx = np.flatnonzero(touched[:M])
        n = self.face_normal[idx]
        side = n @ origin - self.face_offset[idx]  # > 0: the camera is on the normal's side
        flip = np.where(side < 0, -1.0, 1.0)
        sign = np.zeros(M + 1, np.float32)
        sign[idx] = flip
        lit = np.ones(M + 1, bool)
        lit[M] = False
        if self.any_emissive:
            lit[:M] &= ~self.face_emissive
        lit = lit[:M][idx]

        color = np.asarray(lighting.color, np.float32)
        ambient = np.float32(lighting.ambient) * (0.5 + 0.5 * color)
        dvec = np.asarray(lighting.direction, np.float64)
        dvec = (dvec / max(float(np.linalg.norm(dvec)), 1e-9)).astype(np.float32)
        lam = np.maximum(flip * (n @ -dvec.astype(np.float64)), 0.0).astype(np.float32)
        lam *= np.float32(lighting.intensity)
        base = np.zeros((3, M + 1), np.float32)
        for ch in range(3):  # x 1 / 255: the light scales 8-bit texels
            row = lam * color[ch]
            row += ambient[ch]
            base[ch, idx] = np.where(lit, row, np.float32(1.0)) * _INV255  # emissive: the albedo

        L = len(lighting.point_lights)
        numer = np.zeros((L, M + 1), np.float32)
        q = np.zeros((L, 3), np.float32)
        pos_all = np.zeros((L, 3), np.float32)
        group = np.zeros(L, np.int64)
        groups: dict[tuple, int] = {}
        for k, pl in enumerate(lighting.point_lights):
            pos = np.asarray(pl[:3], np.float64)
            power = np.float32(pl[3] if len(pl) > 3 else 1.0)
            key = tuple(float(x) for x in pl[4:7]) if len(pl) >= 7 else tuple(float(x) for x in color)
            # n . (L - p) is n . L - n . v0 for every point p of the face
            row = np.maximum(flip * (n @ pos - self.face_offset[idx]), 0.0).astype(np.float32)
            row *= power
            numer[k, idx] = np.where(lit, row, np.float32(0.0))
            # the light in the camera frame, relative to the camera: |t r + q|^2 = |p - L|^2
            q[k] = R.T @ (origin - pos)
            pos_all[k] = pos
            group[k] = groups.setdefault(key, len(groups))
        colors = np.asarray(list(groups) or np.zeros((0, 3)), np.float32).reshape(-1, 3) * _INV255
        return _View(sign, base, numer, q, group, np.ascontiguousarray(colors), pos_all,
                     np.float32(1.0 / (config.light_radius**2)))

    def _unshadowed(self, view, rays_cam, rays, prim, normals, t_hit) -> np.ndarray:
        """L x N: False where the segment from a ray's hit to point light k is blocked."""
        hit = np.isfinite(t_hit)
        t = np.where(hit, t_hit, np.float32(0.0))
        f = np.where(hit, prim, self.miss_face).astype(np.intp)
        facing = normals * view.sign[f][:, None]
        P = rays_cam * t  # the hits in the camera frame, relative to the camera
        lit = np.empty((len(view.group), len(t)), bool)
        for k in range(len(view.group)):
            X = P + view.q[k][:, None]
            d2 = np.einsum("ij,ij->j", X, X)
            lit[k] = ~_occluded(self, rays, t, facing, view.pos[k], d2)
        return lit


@dataclasses.dataclass
class _View:
    """What one camera position makes of the faces (see PreparedScene.shade_into)."""

    sign: np.ndarray  # M + 1 float32: +-1 turns the face normal towards the camera; 0 for a miss
    base: np.ndarray  # 3 x (M + 1) float32: (ambient + directional light) / 255; 1 / 255 on
    # emissive faces, which show their albedo
    numer: np.ndarray  # L x (M + 1) float32: each point light's n . (light - point) x power
    q: np.ndarray  # L x 3 float32: camera minus light, in the camera frame
    group: np.ndarray  # L int64: each light's colour group
    colors: np.ndarray  # G x 3 float32: colour of each point-light group (x 1 / 255, as `base`)
    pos: np.ndarray  # L x 3 float32: the lights' world positions (shadow rays)
    inv_r2: np.float32


_NO_MASK = np.ones((0, 0), bool)
_NO_COLORS = np.zeros((0, 3), np.float32)


def _pool() -> ThreadPoolExecutor:
    """The shading threads of this process (re-created after a fork: a forked child inherits
    the executor object but not its threads, and would wait forever)."""
    global _POOL, _POOL_PID
    if _POOL is None or _POOL_PID != os.getpid():
        _POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="doorway-shade")
        _POOL_PID = os.getpid()
    return _POOL


def in_chunks(n: int, fn) -> None:
    """fn(a, b) over [0, n) in about CHUNK-sized pieces on the two shading threads; an even
    number of equal pieces, so neither thread waits for the other's extra piece."""
    pieces = -(-n // CHUNK)
    if pieces <= 1:
        if n:
            fn(0, n)
        return
    pieces += pieces % 2
    bounds = [n * k // pieces for k in range(pieces + 1)]
    pool = _pool()
    for future in [pool.submit(fn, a, b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]:
        future.result()


def _occluded(prep: PreparedScene, rays, t, normals, light_pos, d2) -> np.ndarray:
    """True where the segment from a hit point to a light is blocked. `rays` are the cast's
    N x 6 world rays, `normals` the hits' normals facing the viewer (N x 3)."""
    import open3d as o3d

    dist = np.sqrt(np.maximum(d2, 1e-8))
    pts = rays[:, :3] + rays[:, 3:] * t[:, None]
    to_light = light_pos[None, :] - pts
    shadow = np.empty((len(t), 6), np.float32)
    shadow[:, :3] = pts + normals * np.float32(2e-3)
    shadow[:, 3:] = to_light / dist[:, None]
    # test_occlusions takes one tfar for all rays: compare each ray's first hit with its light
    hits = prep.raycaster.cast_rays(o3d.core.Tensor.from_numpy(shadow))["t_hit"].numpy()
    return hits < dist - 5e-3


# -- building --------------------------------------------------------------------------------------


def _face_charts(vertices, faces, face_material, materials, widths, heights):
    """Chart coordinates (texels) of the 3 corners of every textured face, 6 x M."""
    M = len(faces)
    chart = np.zeros((6, M), np.float32)
    textured = np.flatnonzero(face_material >= 0)
    if not len(textured):
        return chart
    mat = face_material[textured]
    corners = vertices[faces[textured]].astype(np.float64)  # T x 3 x 3
    # into each material's frame
    frames = np.stack([np.linalg.inv(material_frame(m)) for m in materials])
    inv = frames[mat]
    corners = np.einsum("tij,tkj->tki", inv[:, :3, :3], corners) + inv[:, None, :3, 3]
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    horizontal = np.abs(n[:, 2]) > 0.7
    nxy = np.maximum(np.linalg.norm(n[:, :2], axis=1), 1e-9)
    tx, ty = -n[:, 1] / nxy, n[:, 0] / nxy  # along-wall tangent of the front side
    x, y, z = corners[..., 0], corners[..., 1], corners[..., 2]
    s = np.where(horizontal[:, None], x, x * tx[:, None] + y * ty[:, None])
    t = np.where(horizontal[:, None], y, z)
    size = np.array([chart_size(m)[:2] for m in materials], np.float64)
    s0 = np.array([float(m.params.get("s0", 0.0)) for m in materials])
    t0 = np.array([float(m.params.get("t0", 0.0)) for m in materials])
    si = (s - s0[mat][:, None]) * (widths[mat] / size[mat, 0])[:, None]
    ti = (t - t0[mat][:, None]) * (heights[mat] / size[mat, 1])[:, None]
    # shift each face by whole periods so its coordinates are positive (truncation = floor)
    si += np.ceil(np.maximum(-si.min(axis=1), 0) / widths[mat])[:, None] * widths[mat][:, None]
    ti += np.ceil(np.maximum(-ti.min(axis=1), 0) / heights[mat])[:, None] * heights[mat][:, None]
    for row, coords in ((0, si), (3, ti)):  # corner 0, then the two edge vectors
        chart[row, textured] = coords[:, 0]
        chart[row + 1, textured] = coords[:, 1] - coords[:, 0]
        chart[row + 2, textured] = coords[:, 2] - coords[:, 0]
    return chart


def _mesh_from_tsdf(scene: Scene) -> Mesh:
    from engine.errors import InputError
    from engine.tsdf import extract_mesh, volume_to_grid

    if len(scene.tsdf.block_keys) == 0:
        raise InputError(f"scene '{scene.name}': its TSDF has no allocated blocks; integrate frames first")
    mesh = extract_mesh(volume_to_grid(scene.tsdf), scene.tsdf)
    if len(mesh.faces) == 0:
        raise InputError(f"scene '{scene.name}': its TSDF has no surface (no zero crossing above "
                         "the weight threshold)")
    return mesh


def prepare(scene: Scene, max_texels: int = 1_200_000) -> PreparedScene:
    import open3d as o3d

    mesh = scene.mesh if scene.mesh is not None else _mesh_from_tsdf(scene)
    vertices = np.ascontiguousarray(mesh.vertices, np.float32)
    faces = np.ascontiguousarray(mesh.faces, np.uint32)
    if len(faces) == 0:
        raise InputError(f"scene '{scene.name}' has an empty mesh; nothing to render")
    raycaster = o3d.t.geometry.RaycastingScene()
    tmesh = o3d.t.geometry.TriangleMesh()
    tmesh.vertex.positions = o3d.core.Tensor(vertices)
    tmesh.triangle.indices = o3d.core.Tensor(faces)
    raycaster.add_triangles(tmesh)

    face_material = face_labels(mesh, "face_material").astype(np.int64)
    n_mat = len(scene.materials)
    face_material[face_material >= n_mat] = -1
    textures = list(_pool().map(lambda m: _bake_cached(m, max_texels), scene.materials))
    sizes = [tex.size for tex in textures]
    offsets = np.cumsum([0] + sizes[:-1]).astype(np.int64) if textures else np.zeros(0, np.int64)
    atlas = np.concatenate([t.reshape(-1) for t in textures]) if textures else np.zeros(1, np.uint32)
    w = np.array([t.shape[1] for t in textures], np.int64)
    h = np.array([t.shape[0] for t in textures], np.int64)
    textured = face_material >= 0
    safe = np.where(textured, face_material, 0)
    chart = _face_charts(np.asarray(mesh.vertices, np.float64), faces.astype(np.int64),
                         face_material, scene.materials, w, h)
    emissive_mat = np.array([m.kind in EMISSIVE_KINDS for m in scene.materials] or [False], bool)
    pick = (lambda arr, fill: np.where(textured, arr[safe], fill)) if n_mat else \
        (lambda arr, fill: np.full(len(faces), fill, np.int64))
    colors = None if mesh.vertex_colors is None else np.ascontiguousarray(mesh.vertex_colors, np.float32)
    face_emissive = textured & emissive_mat[safe] if n_mat else np.zeros(len(faces), bool)
    M = len(faces)
    chart_rows = np.zeros((6, M + 1), np.float32)
    chart_rows[:, :M] = chart
    texture = np.zeros((4, M + 1), np.int32)
    texture[0, :M] = pick(offsets, 0)
    texture[1, :M] = pick(w - 1, 0)
    texture[2, :M] = pick(h - 1, 0)
    texture[3, :M] = pick(np.log2(np.maximum(w, 1)).astype(np.int64), 0)
    tri = vertices.astype(np.float64)[faces.astype(np.int64)]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    return PreparedScene(
        raycaster=raycaster, vertices=vertices, faces=faces.astype(np.int64),
        face_semantic=_with_miss(face_labels(mesh, "face_semantic"), 0),
        face_space=_with_miss(face_labels(mesh, "face_space"), 0),
        face_textured=_with_miss(textured, True), face_emissive=face_emissive,
        any_untextured=bool((~textured).any()), any_emissive=bool(face_emissive.any()),
        vertex_colors=colors, atlas=atlas, chart=chart_rows, texture=texture,
        face_normal=normal, face_offset=np.einsum("ij,ij->i", normal, tri[:, 0]),
    )


def _with_miss(table: np.ndarray, value) -> np.ndarray:
    """A per-face table with one more entry, read by rays that hit nothing."""
    return np.append(table, np.asarray(value, table.dtype))

