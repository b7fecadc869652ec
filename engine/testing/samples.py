"""Small, deterministic sample artifacts for contract tests (numpy only, no plugins)."""

from __future__ import annotations

import numpy as np

from engine import geometry
from engine.artifacts import (
    SEM, DensityMap, Floorplan, Frame, FrameSequence, GraphNode, Material, Mesh, NavGraph, Opening,
    Panorama, PinholeCamera, Room, Scene,
)

ROOM_HALF = 2.0  # the sample room spans [-2, 2] x [-2, 2] x [0, 2.5]
ROOM_HEIGHT = 2.5


def camera(width: int = 64, height: int = 48, hfov_deg: float = 70.0) -> PinholeCamera:
    return PinholeCamera(geometry.intrinsics_from_fov(width, height, np.radians(hfov_deg)), width, height)


def box_room_mesh() -> Mesh:
    """An axis-aligned room (inward-facing quads) with vertex colours and per-face labels."""
    h, z = ROOM_HALF, ROOM_HEIGHT
    c = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0],
                  [-h, -h, z], [h, -h, z], [h, h, z], [-h, h, z]], dtype=np.float64)
    quads = {"floor": [0, 3, 2, 1], "ceiling": [4, 5, 6, 7], "wall": None}
    faces, sem = [], []
    for a, b, cc, d in ([0, 3, 2, 1], [4, 5, 6, 7]):
        faces += [[a, b, cc], [a, cc, d]]
    sem += [SEM["floor"]] * 2 + [SEM["ceiling"]] * 2
    for i in range(4):  # walls, normals pointing inwards
        a, b = i, (i + 1) % 4
        faces += [[a, b, b + 4], [a, b + 4, a + 4]]
        sem += [SEM["wall"]] * 2
    del quads
    rng = np.random.default_rng(0)
    colors = rng.uniform(0.2, 0.9, size=(8, 3)).astype(np.float32)
    return Mesh(c, np.asarray(faces, dtype=np.int32), vertex_colors=colors,
                face_semantic=np.asarray(sem, dtype=np.uint8),
                face_room=np.zeros(len(faces), np.int16), face_space=np.ones(len(faces), np.uint8))


def box_room_scene() -> Scene:
    poly = np.array([[-ROOM_HALF, -ROOM_HALF], [ROOM_HALF, -ROOM_HALF], [ROOM_HALF, ROOM_HALF],
                     [-ROOM_HALF, ROOM_HALF]])
    return Scene("box_room", mesh=box_room_mesh(), materials=[Material("plaster", [0.8, 0.8, 0.8])],
                 floorplan=Floorplan([Room(poly, 0, "room")]))


def plaster_room(lo, hi, ceiling: float, boxes=()) -> Scene:
    """A plain plaster room over the floor-plan rectangle `lo`..`hi` (metres), ceiling at
    `ceiling`, on a dark floor slab (the floor-wall edge a layout estimator looks for), with
    optional `boxes` [(lo3, hi3, rgb)]. The box starts below the slab, so no two faces coincide
    at z = 0."""
    from engine.scene_ops import box_mesh, compose

    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    room = Scene(name="room", mesh=box_mesh([*lo, -0.02], [*hi, ceiling], semantic=SEM["wall"],
                                            material=0),
                 materials=[Material("plaster", [0.85, 0.82, 0.78])])
    floor = Scene(name="floor", mesh=box_mesh([*(lo - 0.1), -0.05], [*(hi + 0.1), 0.0],
                                              semantic=SEM["floor"], material=0),
                  materials=[Material("plain", [0.35, 0.2, 0.1])])
    extra = [(Scene(name=f"box{i}", mesh=box_mesh(b_lo, b_hi, material=0),
                    materials=[Material("plain", list(rgb))]), None)
             for i, (b_lo, b_hi, rgb) in enumerate(boxes)]
    return compose([(room, None), (floor, None), *extra])


def textured_image(width: int = 64, height: int = 48, seed: int = 0) -> np.ndarray:
    """Blob texture with strong corners (SIFT finds features in it)."""
    import cv2

    rng = np.random.default_rng(seed)
    img = rng.uniform(0, 1, size=(height // 4 + 1, width // 4 + 1, 3)).astype(np.float32)
    img = cv2.resize(img, (width, height), interpolation=cv2.INTER_NEAREST)
    return cv2.GaussianBlur(img, (3, 3), 0.7)


def frame(width: int = 64, height: int = 48, depth: float = 2.0, seed: int = 0,
          with_mask: bool = True) -> Frame:
    """A fronto-parallel textured plane `depth` metres in front of a camera at the origin."""
    mask = None
    if with_mask:
        mask = np.zeros((height, width), dtype=bool)
        mask[height // 4: 3 * height // 4, width // 4: 3 * width // 4] = True
    space = np.full((height, width), 1, np.uint8)
    space[:, width // 2:] = 2
    return Frame(textured_image(width, height, seed), camera(width, height),
                 geometry.look_at(np.zeros(3), np.array([1.0, 0.0, 0.0])),
                 depth=np.full((height, width), depth, np.float32),
                 semantic=np.full((height, width), SEM["wall"], np.uint8), space=space, mask=mask,
                 name=f"sample{seed}")


def sequence(n: int = 5, width: int = 64, height: int = 48) -> FrameSequence:
    frames = []
    for i in range(n):
        f = frame(width, height, seed=0, with_mask=False)
        f.pose = geometry.look_at(np.array([0.0, 0.05 * i, 0.0]), np.array([1.0, 0.05 * i, 0.0]))
        frames.append(f)
    return FrameSequence(frames, fps=10.0, name="sample")


def panorama(height: int = 32) -> Panorama:
    """A panorama at the centre of the sample room with exact range depth."""
    width = 2 * height
    rays = geometry.equirect_rays(width, height)
    with np.errstate(divide="ignore"):
        tx = np.where(np.abs(rays[..., 0]) > 1e-9, ROOM_HALF / np.abs(rays[..., 0]), np.inf)
        ty = np.where(np.abs(rays[..., 1]) > 1e-9, ROOM_HALF / np.abs(rays[..., 1]), np.inf)
        zc = 1.6
        tz = np.where(rays[..., 2] > 1e-9, (ROOM_HEIGHT - zc) / rays[..., 2],
                      np.where(rays[..., 2] < -1e-9, zc / -rays[..., 2], np.inf))
    rng_map = np.minimum(np.minimum(tx, ty), tz).astype(np.float32)
    image = np.clip(0.5 + 0.4 * rays, 0, 1).astype(np.float32)
    return Panorama(image, geometry.yaw_pose(np.array([0.0, 0.0, 1.6])), depth=rng_map, name="pano0")


def density_map(size: int = 64) -> DensityMap:
    """Two rooms side by side as wall outlines (density peaks on walls)."""
    d = np.zeros((size, size), np.float32)
    q = size // 8
    d[q, q:-q] = d[-q, q:-q] = 1.0
    d[q:-q, q] = d[q:-q, -q] = d[q:-q, size // 2] = 1.0
    d[size // 2 - 3: size // 2 + 3, size // 2] = 0.0  # a door gap
    return DensityMap(d, origin=[-4.0, -4.0], scale=[8.0 / size, 8.0 / size], name="two_rooms")


def nav_graph() -> NavGraph:
    fp = Floorplan(
        [Room(np.array([[0, 0], [3, 0], [3, 3], [0, 3]], float), 0),
         Room(np.array([[3, 0], [6, 0], [6, 3], [3, 3]], float), 1)],
        [Opening(np.array([[3.0, 1.0], [3.0, 2.0]]), "door", [0, 1])])
    nodes = [GraphNode(0, np.array([1.5, 1.5, 1.6]), 0, "pano0"),
             GraphNode(1, np.array([4.5, 1.5, 1.6]), 1, "pano1")]
    return NavGraph(nodes, [], fp)
