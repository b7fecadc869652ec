"""The synthetic generator: determinism, ground truth round trips, floorplan, doors, labels."""

import numpy as np
import pytest
from shapely.geometry import LineString, Point, Polygon

from engine.artifacts import SEM
from engine.errors import ConfigError
from engine.geometry import backproject_depth, backproject_equirect, look_at
from scenekit_helpers import distance_to_mesh, mesh_raycaster, synthetic


def test_same_seed_same_scene_and_captures():
    cfg = dict(seed=11, clutter=3, posters=1, sequences={"count": 1, "frames": 2, "width": 48,
                                                         "height": 36},
               panoramas={"per_room": 1, "width": 64})
    a, b = synthetic(**cfg).load(), synthetic(**cfg).load()
    np.testing.assert_array_equal(a.scene.mesh.vertices, b.scene.mesh.vertices)
    np.testing.assert_array_equal(a.scene.mesh.face_material, b.scene.mesh.face_material)
    assert a.scene.materials == b.scene.materials and a.scene.lighting == b.scene.lighting
    np.testing.assert_array_equal(a.sequences[0].frames[1].image, b.sequences[0].frames[1].image)
    np.testing.assert_array_equal(a.panoramas[0].depth, b.panoramas[0].depth)
    c = synthetic(**{**cfg, "seed": 12}).load()
    assert c.scene.mesh.vertices.shape != a.scene.mesh.vertices.shape or \
        not np.allclose(c.scene.mesh.vertices, a.scene.mesh.vertices)


def test_pinhole_depth_back_projects_onto_the_mesh(home):
    raycaster = mesh_raycaster(home.scene.mesh)
    for seq in home.sequences:
        for f in seq.frames:
            assert f.mask.mean() < 0.01  # a closed home: (almost) every ray hits
            pts, idx = backproject_depth(f.camera.K, f.depth, f.pose)
            assert len(idx) > 0.99 * f.depth.size
            assert distance_to_mesh(raycaster, pts).max() < 0.01


def test_panorama_range_back_projects_onto_the_mesh(home):
    raycaster = mesh_raycaster(home.scene.mesh)
    assert len(home.panoramas) == len(home.floorplan.rooms)  # at least one per room
    for p in home.panoramas:
        assert p.image.shape == (64, 128, 3) and p.depth.shape == (64, 128)
        assert 1.5 <= p.pose[2, 3] <= 1.7
        np.testing.assert_allclose(p.pose[:3, 2], [0, 0, 1], atol=1e-12)  # gravity aligned
        pts, idx = backproject_equirect(p.depth, p.pose)
        assert len(idx) == p.depth.size
        assert distance_to_mesh(raycaster, pts).max() < 0.01
        room = Polygon(home.floorplan.rooms[p.room_id].polygon)
        assert room.contains(Point(p.pose[0, 3], p.pose[1, 3]))


def test_wall_faces_lie_on_their_room_polygon(home):
    mesh, fp = home.scene.mesh, home.floorplan
    walls = np.flatnonzero((mesh.face_semantic == SEM["wall"]) & (mesh.face_room >= 0))
    assert len(walls) > 12
    tri = mesh.vertices[mesh.faces[walls]]
    for k, room in enumerate(fp.rooms):
        boundary = Polygon(room.polygon).exterior
        mine = tri[mesh.face_room[walls] == k]
        assert len(mine), f"room {k} has no wall faces"
        d = [boundary.distance(Point(*v[:2])) for v in mine.reshape(-1, 3)]
        assert max(d) < 1e-6
    # every room-polygon edge is covered by wall faces of that room (floorplan matches the walls)
    for k, room in enumerate(fp.rooms):
        poly = np.asarray(room.polygon)
        mine = tri[mesh.face_room[walls] == k]
        for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
            c = mine[:, :, :2].mean(axis=1) - a
            e = b - a
            near = np.abs(e[0] * c[:, 1] - e[1] * c[:, 0]) / np.linalg.norm(e)
            assert near.min() < 1e-6, f"room {k}: no wall on edge {a} -> {b}"


def test_rooms_are_one_wall_thickness_apart_and_doors_join_two(home):
    fp = home.floorplan
    rooms = [Polygon(r.polygon) for r in fp.rooms]
    doors = [o for o in fp.openings if o.kind == "door"]
    assert len(doors) >= len(rooms) - 1  # connected: at least a spanning tree of doors
    for door in doors:
        a, b = door.rooms
        assert a != b
        mid = Point(*np.asarray(door.segment).mean(axis=0))
        for k in (a, b):
            assert abs(rooms[k].distance(mid) - fp.wall_thickness / 2) < 1e-6
        assert abs(rooms[a].distance(rooms[b]) - fp.wall_thickness) < 1e-6
    windows = [o for o in fp.openings if o.kind == "window"]
    assert windows and all(len(w.rooms) == 1 for w in windows)


def test_the_renderer_sees_through_a_door_but_not_through_the_wall_beside_it(home, renderer,
                                                                             camera_320):
    fp = home.floorplan
    door = next(o for o in fp.openings if o.kind == "door")
    a, b = door.rooms
    room_a, room_b = Polygon(fp.rooms[a].polygon), Polygon(fp.rooms[b].polygon)
    seg = np.asarray(door.segment)
    mid = seg.mean(axis=0)
    along = (seg[1] - seg[0]) / np.linalg.norm(seg[1] - seg[0])
    normal = np.array([-along[1], along[0]])
    if not room_a.contains(Point(*(mid + 0.5 * normal))):
        normal = -normal  # towards room a
    eye = np.array([*(mid + 0.7 * normal), 1.0])
    f = renderer.render(home.scene, camera_320, look_at(eye, np.array([*mid, 1.0])))
    pts, idx = backproject_depth(f.camera.K, f.depth, f.pose)
    centre = pts[np.searchsorted(idx, 120 * 320 + 160)]
    assert f.depth[120, 160] > 0.7 + fp.wall_thickness
    # the centre ray ends beyond the door's wall, on room b's side (in b or further through it)
    assert np.dot(centre[:2] - mid, -normal) > fp.wall_thickness
    assert not room_a.buffer(0.01).contains(Point(*centre[:2]))
    assert room_b.buffer(0.02).intersects(LineString([mid, centre[:2]]))
    # the same view shifted along the wall past the door hits the wall of room a
    width = np.linalg.norm(seg[1] - seg[0])
    shift = np.array([*(along * (width / 2 + 0.3)), 0.0])
    f2 = renderer.render(home.scene, camera_320,
                         look_at(eye + shift, np.array([*mid, 1.0]) + shift))
    # the opening segment is on the wall's centre line; the wall face is half a thickness nearer
    assert abs(f2.depth[120, 160] - (0.7 - fp.wall_thickness / 2)) < 1e-3
    assert f2.semantic[120, 160] == SEM["wall"]


def test_semantic_classes_are_all_present(home):
    sem = home.scene.mesh.face_semantic
    for name in ("wall", "floor", "ceiling", "door", "window", "clutter"):
        assert (sem == SEM[name]).any(), name
    seen = np.unique(np.concatenate([p.semantic.ravel() for p in home.panoramas]))
    for name in ("wall", "floor", "ceiling", "clutter"):
        assert SEM[name] in seen, name
    assert home.scene.mesh.face_room.max() == len(home.floorplan.rooms) - 1
    assert len(home.floorplan.clutter) > 0


def test_a_textured_wall_has_hundreds_of_sift_keypoints(room_scene, renderer, camera_320):
    import cv2

    poly = np.asarray(room_scene.floorplan.rooms[0].polygon)
    edges = list(zip(poly, np.roll(poly, -1, axis=0), strict=True))
    a, b = max(edges, key=lambda e: np.linalg.norm(e[1] - e[0]))
    mid = 0.5 * (a + b)
    d = (b - a) / np.linalg.norm(b - a)
    inward = np.array([-d[1], d[0]])  # room polygons are counter-clockwise
    eye = np.array([*(mid + 1.5 * inward), 1.5])
    f = renderer.render(room_scene, camera_320, look_at(eye, np.array([*mid, 1.5])))
    assert (f.semantic == SEM["wall"]).mean() > 0.9
    gray = cv2.cvtColor((f.image * 255).astype(np.uint8), cv2.COLOR_RGB2GRAY)
    assert len(cv2.SIFT_create().detect(gray)) >= 300


def test_two_seeds_look_clearly_different(renderer):
    looks = []
    for seed in (21, 22):
        data = synthetic(seed=seed, sequences={"count": 0},
                         panoramas={"per_room": 1, "width": 128, "random_yaw": False}).load()
        looks.append((data.scene.lighting, data.panoramas[0].image))
    (la, ia), (lb, ib) = looks
    assert not np.allclose(la.color, lb.color) and la.direction != lb.direction
    mean_a, mean_b = ia.reshape(-1, 3).mean(axis=0), ib.reshape(-1, 3).mean(axis=0)
    assert np.abs(mean_a - mean_b).max() > 0.03
    hist = [np.histogram(i.mean(axis=2), bins=16, range=(0, 1))[0] / i[..., 0].size for i in (ia, ib)]
    assert 0.5 * np.abs(hist[0] - hist[1]).sum() > 0.15  # total variation of brightness


def test_trajectories_stay_in_free_space(home):
    fp = home.floorplan
    rooms = [Polygon(r.polygon) for r in fp.rooms]
    clutter = [Polygon(c) for c in fp.clutter]
    for seq in home.sequences:
        centres = np.array([f.pose[:3, 3] for f in seq.frames])
        steps = np.linalg.norm(np.diff(centres, axis=0), axis=1)
        # constant walking speed along the spline (default walk: 1.0-2.5 m per sequence)
        assert steps.max() <= 2.5 / (len(centres) - 1) + 0.05
        assert steps.std() < 0.25 * steps.mean()
        for c in centres:
            p = Point(*c[:2])
            assert any(r.buffer(-0.3).contains(p) for r in rooms)
            assert all(obj.distance(p) > 0.3 for obj in clutter)
            assert 1.3 < c[2] < 1.75


@pytest.mark.parametrize("override, words", [
    ({"room_size": [-1.0, 4.0]}, "room_size"),
    ({"room_size": [5.0, 4.0]}, "room_size"),
    ({"style": "castle"}, "style"),
    ({"kind": "flat"}, "kind"),
    ({"sequences": {"hfov": 0.5}}, "hfov"),
    ({"panoramas": {"width": 101}}, "panoramas.width"),
    ({"slanted_walls": 2.0}, "slanted_walls"),
    ({"clutter": -1}, "clutter"),
])
def test_bad_settings_fail_with_one_clear_line(override, words):
    with pytest.raises(ConfigError) as err:
        synthetic(**override)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_slanted_walls_make_non_manhattan_rooms():
    scene, _ = synthetic(seed=5, kind="home", rooms=4, slanted_walls=1.0, clutter=0, posters=0,
                         sequences={"count": 0}, panoramas={"per_room": 0}).build_scene()
    angles = []
    for room in scene.floorplan.rooms:
        p = np.asarray(room.polygon)
        e = np.roll(p, -1, axis=0) - p
        angles += list(np.degrees(np.arctan2(e[:, 1], e[:, 0])) % 90)
    off = [min(a, 90 - a) for a in angles]
    assert max(off) > 5.0


def test_a_cached_scene_renders_exactly_like_the_original(home, renderer, tmp_path):
    from engine import store

    store.save(home, str(tmp_path / "scene"))
    back = store.load(str(tmp_path / "scene"))
    f = home.sequences[0].frames[0]
    again = renderer.render(back.scene, f.camera, f.pose)
    np.testing.assert_array_equal(again.image, f.image)
    np.testing.assert_array_equal(again.depth, f.depth)
    assert back.floorplan.openings[0].kind == home.floorplan.openings[0].kind
