"""Clutter and decoration: furniture-like shapes, posters and paintings, rugs, lamps.

Objects are placed by rejection sampling inside each room, either against a wall (sofas, beds,
shelves, desks: back to the wall, facing the room) or free standing, never in a door's swing
zone, never overlapping each other, and leaving free floor for the capture cameras.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon, box

from engine.artifacts import SEM, Mesh
from plugins.scenes.layout import Layout
from plugins.scenes.shapes import cylinder, oriented_box, sphere, vertical_quad, flat_region
from plugins.scenes.styles import MaterialBank, hsv, wood_colors

CLUTTER = SEM["clutter"]

CATALOG = {
    "apartment": ["sofa", "bed", "table", "chair", "chair", "shelf", "cabinet", "floor_lamp",
                  "plant", "armchair", "boxes"],
    "office": ["desk", "desk", "chair", "chair", "cabinet", "shelf", "plant", "meeting_table",
               "boxes", "floor_lamp"],
    "gallery": ["plinth", "plinth", "bench", "plant", "plinth", "bench"],
}
ONE_PER_ROOM = {"floor_lamp", "plant", "bed", "sofa", "meeting_table"}
# name: (width, depth, height, against a wall)
SIZES = {
    "sofa": (2.0, 0.9, 0.85, True), "bed": (1.6, 2.0, 0.55, True), "table": (1.2, 0.8, 0.75, False),
    "chair": (0.48, 0.48, 0.9, False), "shelf": (0.9, 0.35, 1.9, True),
    "cabinet": (1.0, 0.5, 0.9, True), "floor_lamp": (0.4, 0.4, 1.6, False),
    "plant": (0.5, 0.5, 1.1, False), "armchair": (0.85, 0.85, 0.85, False),
    "boxes": (0.6, 0.5, 0.6, True), "desk": (1.4, 0.7, 0.75, True),
    "meeting_table": (2.2, 1.0, 0.74, False), "plinth": (0.5, 0.5, 1.0, False),
    "bench": (1.6, 0.45, 0.45, False),
}


@dataclass
class Placed:
    mesh: Mesh
    footprint: Polygon
    height: float


def _parts(name, size, rng, bank: MaterialBank, room: int, palette: dict):
    """Primitive meshes of an object in its own frame (centred at the origin, facing +y)."""
    w, d, h = size
    parts, lights = [], []
    woodm = palette["wood"][rng.integers(len(palette["wood"]))]
    fabric = palette["fabric"][rng.integers(len(palette["fabric"]))]
    paint = palette["paint"][rng.integers(len(palette["paint"]))]

    def b(cx, cy, z0, sx, sy, sz, mat):
        parts.append(oriented_box((cx, cy), (sx, sy, sz), z0, 0.0, CLUTTER, room, mat))

    if name in ("sofa", "armchair"):
        b(0, 0, 0.0, w, d, 0.42, fabric)
        b(0, -d / 2 + 0.1, 0.42, w, 0.2, h - 0.42, fabric)
        b(-w / 2 + 0.1, 0.05, 0.42, 0.2, d - 0.1, 0.2, fabric)
        b(w / 2 - 0.1, 0.05, 0.42, 0.2, d - 0.1, 0.2, fabric)
    elif name == "bed":
        b(0, 0, 0.0, w, d, 0.3, woodm)
        b(0, 0.05, 0.3, w - 0.06, d - 0.1, 0.22, fabric)
        b(0, -d / 2 + 0.04, 0.0, w, 0.08, 1.0, woodm)
        b(0, -d / 2 + 0.35, 0.52, w * 0.7, 0.35, 0.12, paint)
    elif name in ("table", "desk", "meeting_table"):
        top = woodm if rng.uniform() < 0.6 else paint
        b(0, 0, h - 0.04, w, d, 0.04, top)
        for sx in (-1, 1):
            for sy in (-1, 1):
                b(sx * (w / 2 - 0.05), sy * (d / 2 - 0.05), 0.0, 0.05, 0.05, h - 0.04, paint)
        if name == "desk":
            b(w / 2 - 0.25, 0, 0.0, 0.4, d - 0.1, h - 0.06, paint)
            parts.append(oriented_box((-0.1, -d / 2 + 0.15), (0.5, 0.04, 0.32), h, 0.0, CLUTTER, room,
                                      bank.add("poster", [0.1, 0.2, 0.4], [0.8, 0.8, 0.9], size_s=0.5,
                                               size_t=0.32, repeat=0, frame=0.015)))
    elif name == "chair":
        b(0, 0, 0.44, w, d, 0.05, fabric)
        b(0, -d / 2 + 0.03, 0.49, w, 0.05, h - 0.49, fabric)
        for sx in (-1, 1):
            for sy in (-1, 1):
                b(sx * (w / 2 - 0.03), sy * (d / 2 - 0.03), 0.0, 0.04, 0.04, 0.44, paint)
    elif name == "shelf":
        b(-w / 2 + 0.02, 0, 0, 0.04, d, h, woodm)
        b(w / 2 - 0.02, 0, 0, 0.04, d, h, woodm)
        b(0, -d / 2 + 0.01, 0, w, 0.02, h, woodm)
        for k in range(5):
            z = 0.05 + k * (h - 0.1) / 4
            b(0, 0, z, w - 0.08, d, 0.03, woodm)
            if k < 4:  # books
                x = -w / 2 + 0.06
                while x < w / 2 - 0.1:
                    bw = rng.uniform(0.03, 0.07)
                    bh = rng.uniform(0.18, min(0.33, (h - 0.1) / 4 - 0.04))
                    book = palette["books"][rng.integers(len(palette["books"]))]
                    b(x + bw / 2, 0.02, z + 0.03, bw, d * 0.75, bh, book)
                    x += bw + rng.uniform(0.0, 0.03)
    elif name == "cabinet":
        b(0, 0, 0.0, w, d, h, paint)
        for k in range(2):
            b(-w / 4 + k * w / 2, d / 2, 0.1, w / 2 - 0.03, 0.01, h - 0.2, woodm)
    elif name == "floor_lamp":
        parts.append(cylinder((0, 0), 0.15, 0.0, 0.03, CLUTTER, room, paint))
        parts.append(cylinder((0, 0), 0.015, 0.03, h - 0.3, CLUTTER, room, paint, segments=8))
        shade = palette["lamp"]
        parts.append(cylinder((0, 0), 0.2, h - 0.32, h, CLUTTER, room, shade, top_radius=0.13))
        lights.append(np.array([0.0, 0.0, h - 0.15]))
    elif name == "plant":
        pot, leaves = palette["pot"], palette["leaves"]
        parts.append(cylinder((0, 0), 0.18, 0.0, 0.4, CLUTTER, room, pot, top_radius=0.22))
        parts.append(sphere((0, 0, 0.4 + (h - 0.4) / 2), (h - 0.4) / 2 * 1.05, CLUTTER, room, leaves,
                            squash=1.0))
    elif name == "boxes":
        z = 0.0
        for _ in range(int(rng.integers(1, 4))):
            sw, sd, sh = rng.uniform(0.3, w), rng.uniform(0.3, d), rng.uniform(0.15, 0.3)
            card = palette["card"]
            b(rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), z, sw, sd, sh, card)
            z += sh
        h = z
    elif name == "plinth":
        white = palette["white"]
        b(0, 0, 0.0, w, d, h, white)
        art = palette["paint"][rng.integers(len(palette["paint"]))]
        if rng.uniform() < 0.5:
            parts.append(sphere((0, 0, h + 0.2), 0.2, CLUTTER, room, art, squash=rng.uniform(0.6, 1.4)))
        else:
            parts.append(cylinder((0, 0), 0.12, h, h + rng.uniform(0.3, 0.6), CLUTTER, room, art,
                                  segments=int(rng.integers(3, 8)), top_radius=rng.uniform(0.0, 0.12)))
    elif name == "bench":
        b(0, 0, h - 0.06, w, d, 0.06, woodm)
        for sx in (-1, 1):
            b(sx * (w / 2 - 0.1), 0, 0, 0.06, d - 0.05, h - 0.06, paint)
    return parts, lights, h


def make_palette(bank: MaterialBank, style: str) -> dict:
    """Furniture materials shared by a room's objects (few bakes, coherent look)."""
    rng = bank.rng
    woods = []
    for _ in range(2):
        base, dark = wood_colors(rng)
        woods.append(bank.add("wood", base, dark, plank_width=0.3, plank_length=3.0, period=1.5))
    sat = 0.15 if style == "office" else 0.5
    fabrics = [bank.add("fabric", hsv(rng.uniform(0, 1), rng.uniform(0.1, sat + 0.1), rng.uniform(0.3, 0.75)),
                        hsv(rng.uniform(0, 1), 0.4, 0.4), scale=rng.uniform(0.6, 1.5),
                        striped=float(rng.uniform() < 0.4), period=1.5) for _ in range(2)]
    paints = [bank.add("painted", hsv(rng.uniform(0, 1), rng.uniform(0.0, sat), rng.uniform(0.35, 0.9)),
                       period=1.5) for _ in range(3)]
    return {
        "wood": woods, "fabric": fabrics, "paint": paints,
        "books": [bank.add("painted", hsv(rng.uniform(0, 1), rng.uniform(0.3, 0.8), rng.uniform(0.3, 0.9)),
                           period=0.5) for _ in range(5)],
        "lamp": bank.add("lamp", hsv(0.1, 0.25, 1.0), period=0.5),
        "card": bank.add("painted", hsv(0.08, rng.uniform(0.3, 0.5), rng.uniform(0.5, 0.7)), period=1.0),
        "white": bank.add("plain", hsv(0.1, 0.02, rng.uniform(0.85, 0.95)), period=1.0),
        "pot": bank.add("painted", hsv(rng.uniform(0.02, 0.08), 0.6, rng.uniform(0.4, 0.7)), period=1.0),
        "leaves": bank.add("carpet", hsv(rng.uniform(0.22, 0.38), 0.6, rng.uniform(0.3, 0.5)),
                           hsv(0.3, 0.7, 0.2), scale=0.3, period=1.0),
    }


def _transform(parts: list[Mesh], centre, yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    for m in parts:
        v = np.asarray(m.vertices, np.float64).copy()
        x, y = v[:, 0].copy(), v[:, 1].copy()
        v[:, 0] = centre[0] + c * x - s * y
        v[:, 1] = centre[1] + s * x + c * y
        m.vertices = v
    return parts


def _footprint(centre, w, d, yaw) -> Polygon:
    return affinity.rotate(box(centre[0] - w / 2, centre[1] - d / 2, centre[0] + w / 2, centre[1] + d / 2),
                           yaw, origin=(centre[0], centre[1]), use_radians=True)


def _edges(poly: Polygon):
    c = np.asarray(poly.exterior.coords)
    return [(a, b) for a, b in zip(c[:-1], c[1:], strict=True) if np.linalg.norm(b - a) > 1e-6]


def _inward(poly: Polygon, a, b) -> np.ndarray:
    d = (b - a) / np.linalg.norm(b - a)
    n = np.array([-d[1], d[0]])
    mid = 0.5 * (a + b)
    return n if poly.contains(Point(*(mid + n * 0.05))) else -n


def furnish(layout: Layout, style: str, bank: MaterialBank, clutter_per_room: int, posters: int,
            rugs: bool = True):
    """Meshes, clutter footprints and lamp positions for every room of a layout."""
    rng = bank.rng
    meshes, footprints, lamps = [], [], []
    door_zones = [g.rect(layout.thickness).buffer(0.9) for g in layout.doors]
    window_zones = [(g.rect(layout.thickness).buffer(0.25), g.z0) for g in layout.windows]
    catalog = CATALOG.get(style, CATALOG["apartment"])
    palette = make_palette(bank, style)
    for k, room in enumerate(layout.rooms):
        inner = room.buffer(-0.01)
        seen: set[str] = set()
        placed: list[Placed] = []
        budget = 0.33 * room.area
        used = 0.0
        names = [catalog[i] for i in rng.integers(0, len(catalog), clutter_per_room)]
        for name in names:
            if name in ONE_PER_ROOM and name in seen:
                continue
            seen.add(name)
            w, d, h, against = SIZES[name]
            scale = rng.uniform(0.85, 1.15)
            w, d = w * scale, d * scale
            if used + w * d > budget:
                continue
            for _try in range(30):
                if against:
                    edges = [e for e in _edges(room) if np.linalg.norm(e[1] - e[0]) > w + 0.2]
                    if not edges:
                        break
                    a, b = edges[rng.integers(len(edges))]
                    L = np.linalg.norm(b - a)
                    t = rng.uniform(w / 2 + 0.05, L - w / 2 - 0.05)
                    n = _inward(room, a, b)
                    centre = a + (b - a) / L * t + n * (d / 2 + 0.03)
                    yaw = float(np.arctan2(n[1], n[0]) - np.pi / 2)  # object +y faces the room
                else:
                    minx, miny, maxx, maxy = room.bounds
                    centre = np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)])
                    longest = max(_edges(room), key=lambda e: np.linalg.norm(e[1] - e[0]))
                    yaw = float(np.arctan2(*(longest[1] - longest[0])[::-1]) + rng.integers(4) * np.pi / 2
                                + rng.normal(0, 0.15))
                fp = _footprint(centre, w, d, yaw)
                if not inner.contains(fp):
                    continue
                if any(fp.intersects(z) for z in door_zones):
                    continue
                if any(h > sill - 0.05 and fp.intersects(z) for z, sill in window_zones):
                    continue
                if any(fp.buffer(0.08).intersects(p.footprint) for p in placed):
                    continue
                parts, lights, h_real = _parts(name, (w, d, h), rng, bank, k, palette)
                parts = _transform(parts, centre, yaw)
                for light in lights:
                    c, s = np.cos(yaw), np.sin(yaw)
                    lamps.append(np.array([centre[0] + c * light[0] - s * light[1],
                                           centre[1] + s * light[0] + c * light[1], light[2]]))
                placed.append(Placed(_merge(parts), fp, h_real))
                used += w * d
                break
        meshes += [p.mesh for p in placed]
        footprints += [np.asarray(p.footprint.exterior.coords)[:-1] for p in placed]
        meshes += _posters(rng, layout, k, bank, posters, placed)
        if rugs and style == "apartment" and rng.uniform() < 0.7:
            rug = _rug(rng, room, k, bank, door_zones)
            if rug is not None:
                meshes.append(rug)
        # a ceiling lamp near the room's centre
        centre = np.asarray(room.representative_point().coords[0]) if not room.contains(room.centroid) \
            else np.asarray(room.centroid.coords[0])
        meshes.append(cylinder(centre, 0.22, layout.height - 0.06, layout.height - 0.001, CLUTTER, k,
                               palette["lamp"], top_radius=0.16))
        lamps.append(np.array([centre[0], centre[1], layout.height - 0.35]))
    return meshes, footprints, lamps


def _merge(parts):
    from engine.scene_ops import merge_meshes

    return merge_meshes(parts)


def _posters(rng, layout: Layout, k: int, bank: MaterialBank, count: int, placed) -> list[Mesh]:
    room = layout.rooms[k]
    out = []
    taken: list[Polygon] = [g.rect(layout.thickness).buffer(0.2) for g in layout.gaps]
    tall = [(p.footprint.buffer(0.1), p.height) for p in placed]
    edges = [e for e in _edges(room) if np.linalg.norm(e[1] - e[0]) > 1.0]
    for _ in range(count):
        if not edges:
            break
        for _try in range(15):
            a, b = edges[rng.integers(len(edges))]
            L = float(np.linalg.norm(b - a))
            w = float(rng.uniform(0.4, min(1.4, L - 0.4)))
            hgt = float(np.clip(w * rng.uniform(0.6, 1.4), 0.35, 1.2))
            z0 = float(rng.uniform(1.0, max(1.05, min(1.6, layout.height - 0.3 - hgt))))
            t = rng.uniform(w / 2 + 0.15, L - w / 2 - 0.15)
            d = (b - a) / L
            n = _inward(room, a, b)
            p0 = a + d * (t - w / 2) + n * 0.008
            p1 = a + d * (t + w / 2) + n * 0.008
            strip = LineString([p0, p1]).buffer(0.05)
            if any(strip.intersects(z) for z in taken):
                continue
            if any(z0 < h and strip.intersects(fp) for fp, h in tall):
                continue
            taken.append(LineString([p0, p1]).buffer(0.1))
            tangent = np.array([-n[1], n[0]])
            if np.dot(p1 - p0, tangent) < 0:  # quad front (right of p0 -> p1) faces the room
                p0, p1 = p1, p0
            s = sorted([float(p0 @ tangent), float(p1 @ tangent)])
            mat = bank.add("poster", hsv(rng.uniform(0, 1), rng.uniform(0.2, 0.8), rng.uniform(0.3, 0.95)),
                           hsv(rng.uniform(0, 1), rng.uniform(0.3, 0.9), rng.uniform(0.2, 0.9)),
                           size_s=w, size_t=hgt, s0=s[0], t0=z0, repeat=0,
                           frame=rng.uniform(0.01, 0.05))
            out.append(vertical_quad(p0, p1, z0, z0 + hgt, CLUTTER, k, mat))
            break
    return out


def _rug(rng, room: Polygon, k: int, bank: MaterialBank, door_zones) -> Mesh | None:
    longest = max(_edges(room), key=lambda e: np.linalg.norm(e[1] - e[0]))
    yaw = float(np.arctan2(*(longest[1] - longest[0])[::-1]))
    for _ in range(20):
        w, d = rng.uniform(1.2, 2.6), rng.uniform(0.8, 1.8)
        minx, miny, maxx, maxy = room.bounds
        centre = np.array([rng.uniform(minx, maxx), rng.uniform(miny, maxy)])
        fp = _footprint(centre, w, d, yaw)
        if not room.buffer(-0.3).contains(fp) or any(fp.intersects(z) for z in door_zones):
            continue
        mat = bank.add("rug", hsv(rng.uniform(0, 1), rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.7)),
                       hsv(rng.uniform(0, 1), rng.uniform(0.3, 0.7), rng.uniform(0.5, 0.9)),
                       size_s=w, size_t=d, s0=-w / 2, t0=-d / 2, repeat=0, frame_yaw=yaw,
                       frame_x=centre[0], frame_y=centre[1], frame_z=0.0)
        return flat_region(fp, 0.005, True, SEM["floor"], k, mat)
    return None
