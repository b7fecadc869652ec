"""Labelled mesh primitives for the generator: oriented boxes, cylinders, spheres, quads, and
extruded 2D regions (walls, floors, ceilings) triangulated with shapely."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.polygon import orient

from engine.artifacts import Mesh
from engine.scene_ops import box_mesh


def labelled(vertices, faces, semantic: int, room: int, material: int) -> Mesh:
    n = len(faces)
    return Mesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int32),
                face_semantic=np.full(n, semantic, np.uint8), face_room=np.full(n, room, np.int16),
                face_space=np.zeros(n, np.uint8), face_material=np.full(n, material, np.int16))


def rotate_z(mesh: Mesh, yaw: float, centre) -> Mesh:
    """Rotate a mesh about the vertical axis through `centre` (x, y)."""
    c, s = np.cos(yaw), np.sin(yaw)
    v = np.asarray(mesh.vertices, np.float64).copy()
    x, y = v[:, 0] - centre[0], v[:, 1] - centre[1]
    v[:, 0], v[:, 1] = centre[0] + c * x - s * y, centre[1] + s * x + c * y
    mesh.vertices = v
    return mesh


def oriented_box(centre_xy, size, z0: float, yaw: float, semantic: int, room: int,
                 material: int) -> Mesh:
    """Box of `size` (sx, sy, sz) standing at height z0, centred at centre_xy, turned by yaw."""
    sx, sy, sz = size
    cx, cy = centre_xy
    mesh = box_mesh([cx - sx / 2, cy - sy / 2, z0], [cx + sx / 2, cy + sy / 2, z0 + sz],
                    semantic=semantic, room=room, material=material)
    return rotate_z(mesh, yaw, (cx, cy))


def cylinder(centre_xy, radius: float, z0: float, z1: float, semantic: int, room: int,
             material: int, segments: int = 16, top_radius: float | None = None) -> Mesh:
    """Closed (possibly tapered) vertical prism approximating a cylinder or a cone frustum."""
    r1 = radius if top_radius is None else top_radius
    a = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    bottom = np.column_stack([centre_xy[0] + radius * ring[:, 0], centre_xy[1] + radius * ring[:, 1],
                              np.full(segments, z0)])
    top = np.column_stack([centre_xy[0] + r1 * ring[:, 0], centre_xy[1] + r1 * ring[:, 1],
                           np.full(segments, z1)])
    centres = np.array([[centre_xy[0], centre_xy[1], z0], [centre_xy[0], centre_xy[1], z1]])
    vertices = np.concatenate([bottom, top, centres])
    i = np.arange(segments)
    j = (i + 1) % segments
    cb, ct = 2 * segments, 2 * segments + 1
    faces = np.concatenate([
        np.stack([i, j, segments + j], axis=1), np.stack([i, segments + j, segments + i], axis=1),
        np.stack([np.full(segments, cb), j, i], axis=1),
        np.stack([np.full(segments, ct), segments + i, segments + j], axis=1),
    ])
    return labelled(vertices, faces, semantic, room, material)


def sphere(centre, radius: float, semantic: int, room: int, material: int, rings: int = 8,
           segments: int = 14, squash: float = 1.0) -> Mesh:
    lat = np.linspace(-np.pi / 2, np.pi / 2, rings + 1)
    lon = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    v = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la) * squash], -1)
    vertices = np.asarray(centre) + radius * v.reshape(-1, 3)
    faces = []
    for r in range(rings):
        for s in range(segments):
            a, b = r * segments + s, r * segments + (s + 1) % segments
            c, d = a + segments, b + segments
            faces += [[a, b, d], [a, d, c]]
    return labelled(vertices, np.array(faces), semantic, room, material)


def vertical_quad(p0, p1, z0: float, z1: float, semantic: int, room: int, material: int) -> Mesh:
    """A vertical rectangle over the 2D segment p0 -> p1 from z0 to z1."""
    v = np.array([[p0[0], p0[1], z0], [p1[0], p1[1], z0], [p1[0], p1[1], z1], [p0[0], p0[1], z1]])
    return labelled(v, [[0, 1, 2], [0, 2, 3]], semantic, room, material)


def triangulate(polygon) -> np.ndarray:
    """Triangles (T x 3 x 2) of a polygon (with holes) or multipolygon, constrained to it."""
    geoms = polygon.geoms if isinstance(polygon, MultiPolygon) else [polygon]
    tris = []
    for g in geoms:
        if g.is_empty or g.area < 1e-9:
            continue
        collection = shapely.constrained_delaunay_triangles(g)
        for t in collection.geoms:
            c = np.asarray(t.exterior.coords)[:3]
            area = (c[1, 0] - c[0, 0]) * (c[2, 1] - c[0, 1]) - (c[2, 0] - c[0, 0]) * (c[1, 1] - c[0, 1])
            if abs(area) < 1e-12:
                continue
            tris.append(c if area > 0 else c[::-1])  # counter-clockwise seen from above
    return np.array(tris).reshape(-1, 3, 2)


def flat_region(polygon, z: float, up: bool, semantic: int, room: int, material: int) -> Mesh:
    """A horizontal triangulated region at height z facing up (floor) or down (ceiling)."""
    tris = triangulate(polygon)
    if not len(tris):
        return labelled(np.zeros((0, 3)), np.zeros((0, 3), int), semantic, room, material)
    if not up:
        tris = tris[:, ::-1]
    v = np.concatenate([tris.reshape(-1, 2), np.full((tris.size // 2, 1), z)], axis=1)
    return labelled(v, np.arange(len(v)).reshape(-1, 3), semantic, room, material)


def rings_of(polygon) -> list[np.ndarray]:
    """Boundary rings of a (multi)polygon, exterior counter-clockwise and holes clockwise, so the
    region is on the left of every edge."""
    geoms = polygon.geoms if isinstance(polygon, MultiPolygon) else [polygon]
    out = []
    for g in geoms:
        if not isinstance(g, Polygon) or g.is_empty:
            continue
        g = orient(g, 1.0)
        out.append(np.asarray(g.exterior.coords)[:-1])
        out += [np.asarray(r.coords)[:-1] for r in g.interiors]
    return out
