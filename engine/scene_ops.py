"""Scene operations flows need: compose, prune by a plane, boxes as meshes, move, bounds.

Pure numpy (no open3d at import) because this is engine code. Every operation returns a new
Scene and leaves its inputs untouched. Per-face labels (semantic, room, space, material) travel
with the faces they belong to.

Procedural materials are solid textures evaluated in world coordinates; `transform_scene` keeps
a moved scene's look by storing the inverse of the move in each material's `params`
(`frame_yaw`, `frame_x`, `frame_y`, `frame_z`: the material frame in world coordinates), which
renderers apply before evaluating the texture.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from engine.artifacts import (
    SEM,
    SPACE_NONE,
    Floorplan,
    Lighting,
    Material,
    Mesh,
    Opening,
    Room,
    Scene,
)
from engine.errors import InputError

FACE_FIELDS = ("face_semantic", "face_room", "face_space", "face_material")
FACE_DTYPES = {"face_semantic": np.uint8, "face_room": np.int16, "face_space": np.uint8,
               "face_material": np.int16}
FACE_DEFAULTS = {"face_semantic": SEM["none"], "face_room": -1, "face_space": SPACE_NONE,
                 "face_material": -1}


# -- meshes ----------------------------------------------------------------------------------------


def empty_mesh() -> Mesh:
    return Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32))


def face_labels(mesh: Mesh, name: str) -> np.ndarray:
    """A per-face label array, filled with the field's default where the mesh has none."""
    values = getattr(mesh, name)
    if values is None:
        return np.full(len(mesh.faces), FACE_DEFAULTS[name], FACE_DTYPES[name])
    return np.asarray(values, FACE_DTYPES[name])


def merge_meshes(meshes: list[Mesh]) -> Mesh:
    """Concatenate meshes; a label field absent from some inputs gets its default there.
    Vertex colours are kept when any input has them (grey elsewhere)."""
    meshes = [m for m in meshes if m is not None and len(m.faces)]
    if not meshes:
        return empty_mesh()
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    vertices = np.concatenate([np.asarray(m.vertices, np.float64) for m in meshes])
    faces = np.concatenate([np.asarray(m.faces, np.int64) + o for m, o in zip(meshes, offsets, strict=True)])
    out = Mesh(vertices, faces.astype(np.int32))
    for name in FACE_FIELDS:
        if any(getattr(m, name) is not None for m in meshes):
            setattr(out, name, np.concatenate([face_labels(m, name) for m in meshes]))
    if any(m.vertex_colors is not None for m in meshes):
        out.vertex_colors = np.concatenate([
            np.asarray(m.vertex_colors, np.float32) if m.vertex_colors is not None
            else np.full((len(m.vertices), 3), 0.6, np.float32) for m in meshes])
    return out


def box_mesh(lo, hi, semantic: int = SEM["clutter"], space: int = SPACE_NONE, room: int = -1,
             material: int = -1) -> Mesh:
    """Axis-aligned box from corner `lo` to corner `hi` (metres), 12 outward-facing triangles,
    every face labelled with the given semantic class, space, room and material index."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    if lo.shape != (3,) or hi.shape != (3,):
        raise InputError(f"box_mesh: corners must be 3-vectors, got {lo.shape} and {hi.shape}")
    if np.any(hi <= lo):
        raise InputError(f"box_mesh: every coordinate of hi {hi.tolist()} must exceed lo "
                         f"{lo.tolist()}; swap or widen the corners")
    corner = np.array([[i & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)], np.float64)
    vertices = lo + corner * (hi - lo)
    # two triangles per side, counter-clockwise seen from outside
    faces = np.array([
        [0, 2, 1], [1, 2, 3],  # z = lo
        [4, 5, 6], [5, 7, 6],  # z = hi
        [0, 1, 4], [1, 5, 4],  # y = lo
        [2, 6, 3], [3, 6, 7],  # y = hi
        [0, 4, 2], [2, 4, 6],  # x = lo
        [1, 3, 5], [3, 7, 5],  # x = hi
    ], np.int32)
    n = len(faces)
    return Mesh(vertices, faces,
                face_semantic=np.full(n, semantic, np.uint8), face_room=np.full(n, room, np.int16),
                face_space=np.full(n, space, np.uint8), face_material=np.full(n, material, np.int16))


def face_normals(mesh: Mesh) -> np.ndarray:
    """Unit normals (right-hand rule on the vertex order) of every face."""
    v = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


# -- scenes ----------------------------------------------------------------------------------------


def _require_mesh(scene: Scene, what: str) -> Mesh:
    if scene.mesh is None:
        raise InputError(f"{what}: scene '{scene.name}' has no mesh (only a TSDF?); extract a "
                         "mesh from the TSDF first (the reconstructor's mesh output)")
    return scene.mesh


def compose(scenes_with_labels, name: str = "composite") -> Scene:
    """One scene from several: `scenes_with_labels` is a list of (Scene, space label or None).

    The meshes are concatenated, material indices shifted to the concatenated material list,
    room ids shifted so they stay unique (the floorplans are merged the same way), and every face
    of a scene given a label gets `face_space = label` (None keeps the scene's own face_space).
    Lighting: the first scene's ambient and directional light, every scene's point lights.
    Captured views are kept, each labelled with its scene's space."""
    items = list(scenes_with_labels)
    if not items:
        raise InputError("compose: give at least one (scene, space_label) pair")
    meshes, materials, rooms, openings, clutter, point_lights, views = [], [], [], [], [], [], []
    room_offset = 0
    for scene, label in items:
        views.extend(v if label is None else dataclasses.replace(
            v, space=np.full(v.image.shape[:2], int(label), np.uint8)) for v in scene.views)
        mesh = _require_mesh(scene, "compose")
        part = dataclasses.replace(mesh)
        material = face_labels(mesh, "face_material").astype(np.int32)
        part.face_material = np.where(material >= 0, material + len(materials), -1).astype(np.int16)
        room = face_labels(mesh, "face_room").astype(np.int32)
        part.face_room = np.where(room >= 0, room + room_offset, -1).astype(np.int16)
        if label is not None:
            part.face_space = np.full(len(mesh.faces), int(label), np.uint8)
        meshes.append(part)
        materials.extend(dataclasses.replace(m, params=dict(m.params)) for m in scene.materials)
        point_lights.extend(list(p) for p in scene.lighting.point_lights)
        max_room = int(room.max()) if len(room) else -1
        if scene.floorplan is not None:
            for r in scene.floorplan.rooms:
                rooms.append(Room(np.array(r.polygon, np.float64), r.room_id + room_offset, r.label))
                max_room = max(max_room, r.room_id)
            for o in scene.floorplan.openings:
                openings.append(Opening(np.array(o.segment, np.float64), o.kind,
                                        [i + room_offset for i in o.rooms], list(o.height_range)))
            clutter.extend(np.array(c, np.float64) for c in scene.floorplan.clutter)
        room_offset += max_room + 1
    first = items[0][0]
    lighting = dataclasses.replace(first.lighting, direction=list(first.lighting.direction),
                                   color=list(first.lighting.color), point_lights=point_lights)
    floorplan = None
    if rooms or openings:
        thickness = next((s.floorplan.wall_thickness for s, _ in items if s.floorplan), 0.1)
        floorplan = Floorplan(rooms, openings, clutter, thickness)
    return Scene(name=name, mesh=merge_meshes(meshes), materials=materials, lighting=lighting,
                 floorplan=floorplan, style="+".join(s.style for s, _ in items if s.style),
                 seed=first.seed, views=views)


def prune(scene: Scene, plane_point, plane_normal, keep: str = "positive",
          straddling: str = "clip") -> Scene:
    """The part of a scene on one side of a plane.

    `keep="positive"` keeps points p with dot(p - plane_point, plane_normal) >= 0 (`"negative"`
    the other side). Faces crossing the plane are clipped at it by default (`straddling="clip"`:
    the kept part of each triangle is re-triangulated, new vertices interpolated, colours too);
    `"drop"` removes them and `"keep"` keeps them whole. Labels follow their faces. The floorplan
    is kept as it is (it describes the rooms, not the cut)."""
    if keep not in ("positive", "negative"):
        raise InputError(f"prune: keep must be 'positive' or 'negative', got '{keep}'")
    if straddling not in ("clip", "drop", "keep"):
        raise InputError(f"prune: straddling must be 'clip', 'drop' or 'keep', got '{straddling}'")
    normal = np.asarray(plane_normal, np.float64).reshape(3)
    if np.linalg.norm(normal) < 1e-12:
        raise InputError("prune: plane_normal is zero; give the direction of the kept side")
    normal = normal / np.linalg.norm(normal) * (1.0 if keep == "positive" else -1.0)
    mesh = _require_mesh(scene, "prune")
    vertices = np.asarray(mesh.vertices, np.float64)
    faces = np.asarray(mesh.faces, np.int64)
    dist = (vertices - np.asarray(plane_point, np.float64).reshape(3)) @ normal
    inside = dist[faces] >= 0  # M x 3
    count = inside.sum(axis=1)
    whole = count == 3
    crossing = (count > 0) & (count < 3)
    kept_faces = [faces[whole]]
    kept_index = [np.flatnonzero(whole)]
    new_vertices, new_colors = [], []
    colors = None if mesh.vertex_colors is None else np.asarray(mesh.vertex_colors, np.float32)
    if straddling == "keep":
        kept_faces.append(faces[crossing])
        kept_index.append(np.flatnonzero(crossing))
    elif straddling == "clip" and crossing.any():
        next_id = len(vertices)
        for n_in in (1, 2):
            sel = np.flatnonzero(count == n_in)
            if not len(sel):
                continue
            tri, ins = faces[sel], inside[sel]
            # rotate each triangle so that the lone vertex (in for n_in=1, out for 2) comes first,
            # which keeps the winding order
            lone = np.argmax(ins if n_in == 1 else ~ins, axis=1)
            order = (lone[:, None] + np.arange(3)[None]) % 3
            tri = np.take_along_axis(tri, order, axis=1)
            a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]

            def cut(p, q):
                t = (dist[p] / (dist[p] - dist[q]))[:, None]
                point = vertices[p] + t * (vertices[q] - vertices[p])
                col = None if colors is None else colors[p] + t.astype(np.float32) * (colors[q] - colors[p])
                return point, col

            pab, cab = cut(a, b)
            pac, cac = cut(a, c)
            k = len(sel)
            iab = next_id + np.arange(k)
            iac = next_id + k + np.arange(k)
            next_id += 2 * k
            new_vertices += [pab, pac]
            if colors is not None:
                new_colors += [cab, cac]
            if n_in == 1:  # a is in: triangle (a, ab, ac)
                kept_faces.append(np.stack([a, iab, iac], axis=1))
                kept_index.append(sel)
            else:  # a is out: quad (ab, b, c, ac)
                kept_faces += [np.stack([iab, b, c], axis=1), np.stack([iab, c, iac], axis=1)]
                kept_index += [sel, sel]
    all_vertices = np.concatenate([vertices] + new_vertices) if new_vertices else vertices
    faces_out = np.concatenate(kept_faces)
    index = np.concatenate(kept_index)
    used = np.zeros(len(all_vertices), bool)
    used[faces_out.reshape(-1)] = True
    remap = np.cumsum(used) - 1
    out = Mesh(all_vertices[used], remap[faces_out].astype(np.int32))
    for name in FACE_FIELDS:
        values = getattr(mesh, name)
        if values is not None:
            setattr(out, name, np.asarray(values)[index])
    if colors is not None:
        out.vertex_colors = (np.concatenate([colors] + new_colors) if new_colors else colors)[used]
    return dataclasses.replace(scene, mesh=out, tsdf=None)


def box_scene(lo, hi, semantic: int = SEM["clutter"], space: int = SPACE_NONE,
              material: Material | None = None, name: str = "box") -> Scene:
    """A scene made of one labelled box (e.g. a transition blueprint block)."""
    mesh = box_mesh(lo, hi, semantic, space, material=0 if material is not None else -1)
    return Scene(name=name, mesh=mesh, materials=[material] if material is not None else [])


def bounds(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounding box (min, max) in world metres of a mesh or TSDF scene."""
    if scene.mesh is not None and len(scene.mesh.vertices):
        v = np.asarray(scene.mesh.vertices, np.float64)
        if scene.mesh.faces is not None and len(scene.mesh.faces):
            v = v[np.unique(np.asarray(scene.mesh.faces).reshape(-1))]
        return v.min(axis=0), v.max(axis=0)
    if scene.tsdf is not None and len(scene.tsdf.block_keys):
        size = scene.tsdf.voxel_size * scene.tsdf.block_resolution
        keys = np.asarray(scene.tsdf.block_keys, np.float64)
        return keys.min(axis=0) * size, (keys.max(axis=0) + 1) * size
    raise InputError(f"bounds: scene '{scene.name}' is empty (no mesh faces, no TSDF blocks)")


def transform_scene(scene: Scene, T: np.ndarray) -> Scene:
    """Move a mesh scene by a gravity-preserving rigid transform (rotation about z + translation),
    keeping its look: materials get the move in their frame params, point lights move along and
    the directional light turns with the scene. Floorplan polygons, openings and captured views
    move too."""
    T = np.asarray(T, np.float64)
    R = T[:3, :3]
    if T.shape != (4, 4) or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) \
            or abs(R[2, 2] - 1.0) > 1e-6:
        raise InputError("transform_scene: T must be a 4x4 rigid transform rotating about z only "
                         "(scenes stay gravity aligned)")
    mesh = _require_mesh(scene, "transform_scene")
    moved = dataclasses.replace(mesh, vertices=np.asarray(mesh.vertices) @ R.T + T[:3, 3])
    materials = []
    for m in scene.materials:
        frame = material_frame(m)
        new = T @ frame
        params = dict(m.params)
        params.update(frame_yaw=float(np.arctan2(new[1, 0], new[0, 0])), frame_x=float(new[0, 3]),
                      frame_y=float(new[1, 3]), frame_z=float(new[2, 3]))
        materials.append(dataclasses.replace(m, params=params))
    light = scene.lighting
    lighting = Lighting(light.ambient, (R @ np.asarray(light.direction, np.float64)).tolist(),
                        light.intensity, list(light.color),
                        [list(R @ np.asarray(p[:3], np.float64) + T[:3, 3]) + list(p[3:])
                         for p in light.point_lights])
    floorplan = None
    if scene.floorplan is not None:
        R2, t2 = R[:2, :2], T[:2, 3]
        fp = scene.floorplan
        floorplan = Floorplan(
            [Room(np.asarray(r.polygon) @ R2.T + t2, r.room_id, r.label) for r in fp.rooms],
            [Opening(np.asarray(o.segment) @ R2.T + t2, o.kind, list(o.rooms), list(o.height_range))
             for o in fp.openings],
            [np.asarray(c) @ R2.T + t2 for c in fp.clutter], fp.wall_thickness)
    views = [dataclasses.replace(v, pose=T @ np.asarray(v.pose, np.float64)) for v in scene.views]
    return dataclasses.replace(scene, mesh=moved, materials=materials, lighting=lighting,
                               floorplan=floorplan, views=views)


def material_frame(material: Material) -> np.ndarray:
    """4x4 pose of a material's texture frame in world coordinates (identity unless moved)."""
    p = material.params
    yaw = float(p.get("frame_yaw", 0.0))
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = [p.get("frame_x", 0.0), p.get("frame_y", 0.0), p.get("frame_z", 0.0)]
    return T
