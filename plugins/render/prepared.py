"""What the renderer builds once per scene, and the vectorised shading that uses it.

Built once (per Scene object): the Embree scene; per-face tables (labels, emissive flag); the
texture atlas (every material baked to a power-of-two image, packed RGBA uint32, concatenated);
and per-face texture charts: the chart coordinates of the three corners of every textured face,
in texels (see plugins.render.textures for the chart rules). A hit then costs a barycentric
interpolation of its face's chart corners (open3d returns the barycentrics), a bit-masked wrap
and one gather from the atlas.

Shading works on structure-of-arrays (3 x N float32) so every step is a contiguous numpy loop,
split over two threads (numpy releases the GIL inside its loops).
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
from plugins.render.textures import EMISSIVE_KINDS, bake, chart_size

_BAKED: collections.OrderedDict[str, np.ndarray] = collections.OrderedDict()
_BAKE_CACHE_SIZE = 128
_BAKE_LOCK = threading.Lock()
GREY = np.float32(0.6)
_POOL: ThreadPoolExecutor | None = None
_POOL_PID = -1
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
    face_semantic: np.ndarray
    face_space: np.ndarray
    face_textured: np.ndarray  # bool
    face_emissive: np.ndarray  # bool
    any_untextured: bool
    any_emissive: bool
    vertex_colors: np.ndarray | None
    atlas: np.ndarray  # flat uint32 packed RGBA texels of every material
    chart: np.ndarray  # 6 x M float32: s0, ds1, ds2, t0, dt1, dt2 (texels)
    tex_off: np.ndarray  # M int32: start of the face's material in the atlas
    tex_wmask: np.ndarray  # M int32: width - 1 (power of two)
    tex_hmask: np.ndarray  # M int32
    tex_shift: np.ndarray  # M int32: log2(width)

    # -- shading -------------------------------------------------------------------------------

    def shade_into(self, lighting: Lighting, config, origin, dirs, prim, normals, uvs, out,
                   background):
        """Shade the cast's hits chunk by chunk on two threads. `out` holds t (range along the
        ray; misses become 0) and receives hit, image, normals (facing the viewer), semantic
        and space."""
        in_chunks(len(prim), lambda a, b: self._shade_chunk(
            lighting, config, origin, dirs, prim, normals, uvs, out, background, a, b))

    def _shade_chunk(self, lighting, config, origin, dirs, prim, normals, uvs, out, background,
                     a, b):
        t = out["t"][a:b]
        hit = np.isfinite(t)
        out["hit"][a:b] = hit
        all_hit = bool(hit.all())
        f = prim[a:b].astype(np.intp)  # fancy indexing converts any other index type per call
        if not all_hit:
            t[~hit] = 0.0
            f[~hit] = 0
        d = dirs[:, a:b]
        nrm = np.ascontiguousarray(normals[a:b].T)  # 3 x n
        facing = nrm[0] * d[0]
        facing += nrm[1] * d[1]
        facing += nrm[2] * d[2]
        nrm *= np.where(facing > 0, np.float32(-1.0), np.float32(1.0))
        pts = d * t
        pts += origin[:, None]
        u = np.ascontiguousarray(uvs[a:b, 0])
        v = np.ascontiguousarray(uvs[a:b, 1])
        light = _lighting(lighting, pts, nrm, config, self if config.shadows else None)
        rgb = self._albedo(f, u, v)  # 3 x n float32 in [0, 1]
        keep_albedo = None  # emissive surfaces and captured vertex colours show their albedo
        if self.any_emissive:
            keep_albedo = np.flatnonzero(self.face_emissive[f])
        if self.any_untextured and self.vertex_colors is not None and not config.vertex_color_lighting:
            raw = np.flatnonzero(~self.face_textured[f])
            keep_albedo = raw if keep_albedo is None else np.concatenate([keep_albedo, raw])
        saved = rgb[:, keep_albedo] if keep_albedo is not None and len(keep_albedo) else None
        rgb *= light
        # a linear response clipped at 1 (a soft roll-off would flatten the texture contrast
        # SIFT needs); styles keep albedo x light mostly below 1
        np.minimum(rgb, np.float32(1.0), out=rgb)
        if saved is not None:
            rgb[:, keep_albedo] = saved
        image, normals_out = out["image"][a:b], out["normals"][a:b]
        image[:] = rgb.T
        normals_out[:] = nrm.T
        semantic, space = out["semantic"][a:b], out["space"][a:b]
        np.take(self.face_semantic, f, out=semantic)
        np.take(self.face_space, f, out=space)
        if not all_hit:
            miss = ~hit
            image[miss] = background
            normals_out[miss] = 0.0
            semantic[miss] = 0
            space[miss] = 0

    def _albedo(self, f, u, v) -> np.ndarray:
        c = self.chart
        s = c[1][f] * u
        s += c[2][f] * v
        s += c[0][f]
        tt = c[4][f] * u
        tt += c[5][f] * v
        tt += c[3][f]
        i = s.astype(np.int32)  # charts are shifted positive at prepare time: truncation = floor
        j = tt.astype(np.int32)
        i &= self.tex_wmask[f]
        j &= self.tex_hmask[f]
        j <<= self.tex_shift[f]
        i += j
        i += self.tex_off[f]
        texels = np.take(self.atlas, i).view(np.uint8).reshape(-1, 4)
        rgb = np.empty((3, len(f)), np.float32)
        scale = np.float32(1.0 / 255.0)
        for ch in range(3):
            np.multiply(texels[:, ch], scale, out=rgb[ch])
        if self.any_untextured:
            raw = np.flatnonzero(~self.face_textured[f])
            if len(raw):
                if self.vertex_colors is not None:
                    tri = self.faces[f[raw]]
                    uu, vv = u[raw], v[raw]
                    vc = self.vertex_colors
                    col = ((1.0 - uu - vv)[:, None] * vc[tri[:, 0]] + uu[:, None] * vc[tri[:, 1]]
                           + vv[:, None] * vc[tri[:, 2]])
                    rgb[:, raw] = col.T
                else:
                    rgb[:, raw] = GREY
        return rgb


def _pool() -> ThreadPoolExecutor:
    """The shading threads of this process (re-created after a fork: a forked child inherits
    the executor object but not its threads, and would wait forever)."""
    global _POOL, _POOL_PID
    if _POOL is None or _POOL_PID != os.getpid():
        _POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="doorway-shade")
        _POOL_PID = os.getpid()
    return _POOL


def in_chunks(n: int, fn) -> None:
    """fn(a, b) over [0, n) in CHUNK-sized pieces on the two shading threads."""
    bounds = list(range(0, n, CHUNK)) + [n]
    pieces = list(zip(bounds[:-1], bounds[1:]))
    if len(pieces) <= 1:
        for a, b in pieces:
            fn(a, b)
        return
    pool = _pool()
    for future in [pool.submit(fn, a, b) for a, b in pieces]:
        future.result()


def _lighting(lighting: Lighting, pts, nrm, config, shadow_scene) -> np.ndarray:
    """3 x n RGB irradiance factor: ambient + Lambert directional + point lights."""
    color = np.asarray(lighting.color, np.float32)
    ambient = np.float32(lighting.ambient) * (0.5 + 0.5 * color)
    dvec = np.asarray(lighting.direction, np.float64)
    dvec = (dvec / max(float(np.linalg.norm(dvec)), 1e-9)).astype(np.float32)
    lam = nrm[0] * -dvec[0]
    lam += nrm[1] * -dvec[1]
    lam += nrm[2] * -dvec[2]
    np.maximum(lam, 0.0, out=lam)
    lam *= np.float32(lighting.intensity)
    groups: dict[tuple, np.ndarray] = {}
    inv_r2 = np.float32(1.0 / (config.light_radius**2))
    for pl in lighting.point_lights:
        pos = np.asarray(pl[:3], np.float32)
        power = np.float32(pl[3] if len(pl) > 3 else 1.0)
        key = tuple(float(x) for x in pl[4:7]) if len(pl) >= 7 else tuple(float(x) for x in color)
        lx = pos[0] - pts[0]
        ly = pos[1] - pts[1]
        lz = pos[2] - pts[2]
        d2 = lx * lx
        d2 += ly * ly
        d2 += lz * lz
        cos = nrm[0] * lx
        cos += nrm[1] * ly
        cos += nrm[2] * lz
        np.maximum(cos, 0.0, out=cos)
        # (n . L) / d = cos(angle); contribution = power * cos / (1 + d^2 / r^2)
        falloff = d2 * inv_r2
        falloff += 1.0
        falloff *= np.sqrt(d2 + np.float32(1e-8))
        cos *= power
        cos /= falloff
        if shadow_scene is not None:
            cos *= ~_occluded(shadow_scene, pts, nrm, np.stack([lx, ly, lz]), d2)
        if key in groups:
            groups[key] += cos
        else:
            groups[key] = cos
    light = np.empty((3, pts.shape[1]), np.float32)
    for ch in range(3):
        np.multiply(lam, color[ch], out=light[ch])
        light[ch] += ambient[ch]
        for key, total in groups.items():
            light[ch] += total * np.float32(key[ch])
    return light


def _occluded(prep: PreparedScene, pts, nrm, to_light, d2) -> np.ndarray:
    """True where the segment from a hit point to a light is blocked."""
    import open3d as o3d

    dist = np.sqrt(np.maximum(d2, 1e-8))
    rays = np.empty((pts.shape[1], 6), np.float32)
    rays[:, :3] = (pts + nrm * 2e-3).T
    rays[:, 3:] = (to_light / dist).T
    # test_occlusions takes one tfar for all rays: compare each ray's first hit with its light
    hits = prep.raycaster.cast_rays(o3d.core.Tensor.from_numpy(rays))["t_hit"].numpy()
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
    return PreparedScene(
        raycaster=raycaster, vertices=vertices, faces=faces.astype(np.int64),
        face_semantic=face_labels(mesh, "face_semantic"), face_space=face_labels(mesh, "face_space"),
        face_textured=textured, face_emissive=face_emissive,
        any_untextured=bool((~textured).any()), any_emissive=bool(face_emissive.any()),
        vertex_colors=colors, atlas=atlas, chart=chart,
        tex_off=pick(offsets, 0).astype(np.int32), tex_wmask=pick(w - 1, 0).astype(np.int32),
        tex_hmask=pick(h - 1, 0).astype(np.int32),
        tex_shift=pick(np.log2(np.maximum(w, 1)).astype(np.int64), 0).astype(np.int32),
    )

