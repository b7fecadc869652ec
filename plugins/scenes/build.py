"""The architecture mesh of a layout: walls with thickness and openings, floors, ceilings,
window panes, and the floorplan ground truth.

Walls are the 2D wall region extruded in horizontal layers between the z levels where openings
start or end; in each layer the openings active there are cut out of the region. So a door is a
real gap (from the floor to its lintel) and a window a hole from its sill to its top, with the
jambs, sill and lintel as faces. Side faces take the room on their inner side (face_room) and its
wall material; faces bounding an opening are labelled door or window.
"""

from __future__ import annotations

import numpy as np
from shapely.geometry import Point
from shapely.ops import unary_union

from engine.artifacts import SEM, Floorplan, Mesh, Opening, Room
from engine.scene_ops import merge_meshes
from plugins.scenes.layout import Gap, Layout
from plugins.scenes.shapes import flat_region, labelled, rings_of, triangulate, vertical_quad
from plugins.scenes.styles import MaterialBank, ceiling_material, floor_material, wall_material


def _extrude_layer(region, z0: float, z1: float, layout: Layout, active: list[Gap],
                   room_of_probe, wall_mats: list[int], facade_mat: int, frame_mats: dict) -> list[Mesh]:
    meshes = []
    gap_rects = [(g, g.rect(layout.thickness)) for g in active]
    all_rects = [(g, g.rect(layout.thickness)) for g in layout.gaps]
    for ring in rings_of(region):
        a, b = ring, np.roll(ring, -1, axis=0)
        edge = b - a
        length = np.linalg.norm(edge, axis=1)
        keep = length > 1e-6
        a, b, edge, length = a[keep], b[keep], edge[keep], length[keep]
        # region on the left of each edge, so the outward normal points right
        out_n = np.stack([edge[:, 1], -edge[:, 0]], axis=1) / length[:, None]
        mid = 0.5 * (a + b)
        for k in range(len(a)):
            semantic, room, mat = SEM["wall"], -1, facade_mat
            gap = next((g for g, r in gap_rects if r.exterior.distance(Point(mid[k])) < 1e-6), None)
            if gap is not None:
                semantic = SEM[gap.kind]
                mat = frame_mats[gap.kind]
            else:
                room = room_of_probe(mid[k] + out_n[k] * 0.02)
                if room >= 0:
                    mat = wall_mats[room]
            # winding so the normal points out of the wall (to the right of a -> b)
            v = np.array([[a[k][0], a[k][1], z0], [a[k][0], a[k][1], z1],
                          [b[k][0], b[k][1], z1], [b[k][0], b[k][1], z0]])
            meshes.append(labelled(v, [[0, 1, 2], [0, 2, 3]], semantic, room, mat))
    # caps: only visible at the sill / lintel of openings (elsewhere floor/ceiling hide them)
    for z, up in ((z0, False), (z1, True)):
        tris = triangulate(region)
        if not len(tris):
            continue
        centroids = tris.mean(axis=1)
        semantic = np.full(len(tris), SEM["wall"], np.uint8)
        material = np.full(len(tris), facade_mat, np.int16)
        for g, r in all_rects:
            if not (abs(z - g.z0) < 1e-9 or abs(z - g.z1) < 1e-9):
                continue
            grown = r.buffer(1e-6)
            inside = np.array([grown.contains(Point(c)) for c in centroids])
            semantic[inside] = SEM[g.kind]
            material[inside] = frame_mats[g.kind]
        if not up:
            tris = tris[:, ::-1]
        v = np.concatenate([tris.reshape(-1, 2), np.full((tris.size // 2, 1), z)], axis=1)
        mesh = labelled(v, np.arange(len(v)).reshape(-1, 3), SEM["wall"], -1, facade_mat)
        mesh.face_semantic = semantic
        mesh.face_material = material
        meshes.append(mesh)
    return meshes


def build_architecture(layout: Layout, style: str, bank: MaterialBank) -> tuple[Mesh, Floorplan, dict]:
    """Walls, floors, ceilings and window panes of a layout, with their floorplan."""
    rng = bank.rng
    shared: dict = {}
    wall_mats = [wall_material(bank, style, label) for label in layout.labels]
    floor_mats = [floor_material(bank, style, label, shared) for label in layout.labels]
    ceiling_mat = ceiling_material(bank, style, shared)
    facade_mat = bank.add("plaster", [0.8, 0.8, 0.78])
    frame_color = [0.92, 0.91, 0.88] if rng.uniform() < 0.6 else [0.45, 0.3, 0.2]
    frame_mats = {"door": bank.add("painted", frame_color), "window": bank.add("painted", [0.93, 0.93, 0.93])}
    rooms = layout.rooms
    probes = [r.buffer(1e-4) for r in rooms]

    def room_of_probe(xy) -> int:
        p = Point(float(xy[0]), float(xy[1]))
        for k, r in enumerate(probes):
            if r.contains(p):
                return k
        return -1

    region = layout.wall_region()
    levels = sorted({0.0, layout.height} | {g.z0 for g in layout.gaps} | {g.z1 for g in layout.gaps})
    meshes: list[Mesh] = []
    for z0, z1 in zip(levels[:-1], levels[1:], strict=True):
        if z1 - z0 < 1e-6:
            continue
        active = [g for g in layout.gaps if g.z0 <= z0 + 1e-9 and g.z1 >= z1 - 1e-9]
        cut = region.difference(unary_union([g.rect(layout.thickness) for g in active])) if active else region
        meshes += _extrude_layer(cut, z0, z1, layout, active, room_of_probe, wall_mats, facade_mat,
                                 frame_mats)
    for k, room in enumerate(rooms):
        meshes.append(flat_region(room, 0.0, True, SEM["floor"], k, floor_mats[k]))
        meshes.append(flat_region(room, layout.height, False, SEM["ceiling"], k, ceiling_mat))
    # the floor inside door gaps (thresholds) and the panes that close windows
    threshold = bank.add("wood", *_threshold_colors(rng), period=2.0)
    for g in layout.doors:
        meshes.append(flat_region(g.rect(layout.thickness).intersection(region), 0.0, True,
                                  SEM["floor"], -1, threshold))
    for g in layout.windows:
        width = float(np.linalg.norm(g.p1 - g.p0))
        sky = bank.add("window", [0.55, 0.7, 0.95], [0.5, 0.5, 0.45], size_s=width,
                       size_t=g.z1 - g.z0, pane=min(0.7, width / 2), repeat=0)
        bank.materials[sky].params.update(_chart_origin(g, layout))
        # p1 -> p0 puts the pane's front (textured) side towards the room
        meshes.append(vertical_quad(g.p1, g.p0, g.z0, g.z1, SEM["window"], g.rooms[0], sky))
    floorplan = Floorplan(
        rooms=[Room(_ccw(r), k, layout.labels[k]) for k, r in enumerate(rooms)],
        openings=[Opening(np.stack([g.p0, g.p1]).astype(np.float64), g.kind, list(g.rooms),
                          [float(g.z0), float(g.z1)]) for g in layout.gaps],
        wall_thickness=layout.thickness,
    )
    return merge_meshes(meshes), floorplan, {"wall": wall_mats, "floor": floor_mats}


def _threshold_colors(rng):
    from plugins.scenes.styles import wood_colors

    return wood_colors(rng)


def _chart_origin(g: Gap, layout: Layout) -> dict:
    """s0/t0 of a window pane's chart: the pane is seen from its room, so its texture runs along
    the room-facing tangent (see plugins.render.textures)."""
    n = g.normal  # points into the room by construction
    tangent = np.array([-n[1], n[0]])
    s = [float(np.dot(g.p0, tangent)), float(np.dot(g.p1, tangent))]
    return {"s0": min(s), "t0": float(g.z0)}


def _ccw(poly) -> np.ndarray:
    from shapely.geometry.polygon import orient

    return np.asarray(orient(poly, 1.0).exterior.coords, np.float64)[:-1]
