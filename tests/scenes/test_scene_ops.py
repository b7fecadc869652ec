"""engine.scene_ops: compose, prune, boxes, bounds, moving a scene."""

import numpy as np
import pytest

from engine.artifacts import SEM, SPACE_A, SPACE_B, Material, Scene
from engine.errors import InputError
from engine.geometry import look_at
from engine.scene_ops import (bounds, box_mesh, box_scene, compose, face_normals, prune,
                              transform_scene)


def _area(mesh):
    v = mesh.vertices[mesh.faces]
    return 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1).sum()


def test_box_mesh_is_closed_outward_and_labelled():
    m = box_mesh([0, 0, 0], [2, 1, 3], semantic=SEM["clutter"], space=SPACE_B, room=4, material=2)
    assert len(m.faces) == 12
    assert np.isclose(_area(m), 2 * (2 * 1 + 2 * 3 + 1 * 3))
    centroids = m.vertices[m.faces].mean(axis=1)
    outward = np.einsum("ij,ij->i", face_normals(m), centroids - [1.0, 0.5, 1.5])
    assert (outward > 0).all()
    assert set(m.face_space) == {SPACE_B} and set(m.face_room) == {4} and set(m.face_material) == {2}
    with pytest.raises(InputError, match="must exceed"):
        box_mesh([0, 0, 0], [1, -1, 1])


def test_compose_reindexes_materials_rooms_and_sets_space_labels():
    a = box_scene([0, 0, 0], [1, 1, 1], material=Material("plain", [1, 0, 0]), name="a")
    b = box_scene([3, 0, 0], [4, 1, 1], material=Material("plain", [0, 0, 1]), name="b")
    b.mesh.face_room[:] = 0
    a.mesh.face_room[:] = 0
    out = compose([(a, SPACE_A), (b, SPACE_B)])
    assert len(out.mesh.faces) == 24 and len(out.materials) == 2
    np.testing.assert_array_equal(out.mesh.face_space, [SPACE_A] * 12 + [SPACE_B] * 12)
    np.testing.assert_array_equal(out.mesh.face_material, [0] * 12 + [1] * 12)
    np.testing.assert_array_equal(out.mesh.face_room, [0] * 12 + [1] * 12)
    assert out.materials[1].base_color == [0, 0, 1]
    lo, hi = bounds(out)
    np.testing.assert_allclose(lo, [0, 0, 0]) and np.testing.assert_allclose(hi, [4, 1, 1])
    # None keeps a scene's own labels
    kept = compose([(out, None)])
    np.testing.assert_array_equal(kept.mesh.face_space, out.mesh.face_space)


def test_composite_scene_renders_space_labels(renderer, camera_320):
    a = box_scene([-1, -3, 0], [1, -0.05, 2], material=Material("plain", [1, 0, 0]))
    b = box_scene([-1, 0.05, 0], [1, 3, 2], material=Material("plain", [0, 0, 1]))
    scene = compose([(a, SPACE_A), (b, SPACE_B)])
    # from x = 4 looking along -x the image's right is +y: box a (y < 0) left, box b right
    f = renderer.render(scene, camera_320, look_at(np.array([4.0, 0, 1]), np.array([0.0, 0, 1])))
    assert f.space[120, 40] == SPACE_A and f.space[120, 280] == SPACE_B
    assert f.image[120, 40, 0] > f.image[120, 40, 2] and f.image[120, 280, 2] > f.image[120, 280, 0]
    assert f.mask[5, 160] and f.space[5, 160] == 0 and f.depth[5, 160] == 0  # sky: a miss


@pytest.mark.parametrize("keep", ["positive", "negative"])
def test_prune_clips_faces_at_the_plane(keep):
    scene = box_scene([-1, -1, -1], [1, 1, 1], space=SPACE_A)
    out = prune(scene, plane_point=[0.25, 0, 0], plane_normal=[1, 0, 0], keep=keep)
    x = out.mesh.vertices[:, 0]
    if keep == "positive":
        assert x.min() >= 0.25 - 1e-9
        width = 0.75
    else:
        assert x.max() <= 0.25 + 1e-9
        width = 1.25
    # the open box part: 4 sides of width `width` plus the far cap (the cut itself is open)
    assert np.isclose(_area(out.mesh), 4 * 2 * width + 4)
    assert (out.mesh.face_space == SPACE_A).all()
    assert len(out.mesh.face_semantic) == len(out.mesh.faces)


def test_prune_drop_and_keep_straddling_faces():
    scene = box_scene([-1, -1, -1], [1, 1, 1])
    dropped = prune(scene, [0, 0, 0], [1, 0, 0], straddling="drop")
    assert np.isclose(_area(dropped.mesh), 4)  # only the x = +1 cap lies fully on the kept side
    kept = prune(scene, [0, 0, 0], [1, 0, 0], straddling="keep")
    assert len(kept.mesh.faces) == 10  # everything except the x = -1 cap
    with pytest.raises(InputError, match="keep"):
        prune(scene, [0, 0, 0], [1, 0, 0], keep="left")
    with pytest.raises(InputError, match="zero"):
        prune(scene, [0, 0, 0], [0, 0, 0])


def test_prune_interpolates_vertex_colours():
    scene = box_scene([0, 0, 0], [2, 1, 1])
    right = scene.mesh.vertices[:, :1] > 1
    scene.mesh.vertex_colors = np.where(right, 1.0, 0.0).repeat(3, 1).astype(np.float32)
    out = prune(scene, [1.5, 0, 0], [1, 0, 0])
    cut = np.isclose(out.mesh.vertices[:, 0], 1.5)
    assert cut.any()
    np.testing.assert_allclose(out.mesh.vertex_colors[cut], 0.75, atol=1e-6)


def test_moving_a_scene_keeps_its_look(room_scene, renderer, camera_320):
    c = np.asarray(room_scene.floorplan.rooms[0].polygon).mean(axis=0)
    pose = look_at(np.array([c[0], c[1], 1.4]), np.array([c[0] + 1.0, c[1] + 0.4, 1.2]))
    yaw = 0.7
    T = np.eye(4)
    T[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    T[:3, 3] = [5.0, -2.0, 0.0]
    moved = transform_scene(room_scene, T)
    before = renderer.render(room_scene, camera_320, pose)
    after = renderer.render(moved, camera_320, T @ pose)
    np.testing.assert_allclose(after.depth, before.depth, atol=1e-4)
    assert np.abs(after.image - before.image).mean() < 0.01
    fp_before = np.asarray(room_scene.floorplan.rooms[0].polygon)
    np.testing.assert_allclose(moved.floorplan.rooms[0].polygon, fp_before @ T[:2, :2].T + T[:2, 3])
    with pytest.raises(InputError, match="rotating about z"):
        tilt = np.eye(4)
        tilt[1:3, 1:3] = [[0, -1], [1, 0]]
        transform_scene(room_scene, tilt)


def test_bounds_of_an_empty_scene_is_an_error():
    with pytest.raises(InputError, match="empty"):
        bounds(Scene(name="nothing"))
