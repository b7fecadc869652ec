"""TSDF fusion against analytically rendered depth of a known box room."""

import numpy as np
import open3d as o3d
import open3d.core as o3c
import pytest

from engine.artifacts import Frame, PinholeCamera, Scene
from engine.errors import InputError
from engine.geometry import intrinsics_from_fov, invert_pose, look_at
from engine.registry import registry

ROOM_MIN = np.array([-2.0, -1.5, 0.0])
ROOM_SIZE = np.array([4.0, 3.0, 2.5])
VOXEL = 0.04


@pytest.fixture(scope="module")
def room():
    box = o3d.geometry.TriangleMesh.create_box(*ROOM_SIZE)
    box.translate(ROOM_MIN)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(box))
    return scene


def render_frames(scene, count=10, width=96, height=72):
    """z-depth frames looking around the room; space label 1 where the hit has x < 0, else 2."""
    K = intrinsics_from_fov(width, height, np.radians(75))
    frames = []
    for i, yaw in enumerate(np.linspace(0, 2 * np.pi, count, endpoint=False)):
        eye = np.array([0.4 * np.cos(yaw), 0.3 * np.sin(yaw), 1.3])
        T = look_at(eye, eye + np.array([np.cos(yaw), np.sin(yaw), -0.25]))
        rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            o3c.Tensor(K), o3c.Tensor(invert_pose(T)), width, height)
        hit = scene.cast_rays(rays)
        depth = hit["t_hit"].numpy().astype(np.float32)  # unit camera-z rays: t is z-depth
        depth[~np.isfinite(depth)] = 0
        pts = rays.numpy()[..., :3] + rays.numpy()[..., 3:] * depth[..., None]
        space = np.where(pts[..., 0] < 0, 1, 2).astype(np.uint8)
        rng = np.random.default_rng(i)
        image = np.clip(0.5 + 0.1 * rng.standard_normal((height, width, 3)), 0, 1)
        frames.append(Frame(image.astype(np.float32), PinholeCamera(K, width, height), T,
                            depth=depth, space=space, name=f"f{i}"))
    return frames


def make(**overrides):
    cls = registry().get("reconstructor", "tsdf").load_class()
    return cls(cls.Config(**{"voxel_size": VOXEL, "block_count": 4000, **overrides}))


@pytest.fixture(scope="module")
def fused(room):
    frames = render_frames(room)
    return frames, make().reconstruct(frames)


def test_mesh_lies_on_the_true_surface(room, fused):
    _, scene = fused
    mesh = scene.mesh
    assert len(mesh.faces) > 1000
    dist = room.compute_distance(o3c.Tensor(mesh.vertices.astype(np.float32))).numpy()
    assert dist.max() < 1.5 * VOXEL
    # every wall of the room is reconstructed, not just some of it
    for axis in (0, 1):
        for side, coord in ((0, ROOM_MIN[axis]), (1, ROOM_MIN[axis] + ROOM_SIZE[axis])):
            assert (np.abs(mesh.vertices[:, axis] - coord) < VOXEL).sum() > 200, (axis, side)
    assert mesh.vertex_colors is not None and mesh.vertex_colors.shape == mesh.vertices.shape
    assert abs(float(mesh.vertex_colors.mean()) - 0.5) < 0.05


def test_space_labels_follow_the_frames(fused):
    _, scene = fused
    mesh = scene.mesh
    assert mesh.face_space is not None and len(mesh.face_space) == len(mesh.faces)
    cx = mesh.vertices[mesh.faces].mean(axis=1)[:, 0]
    clear = np.abs(cx) > 3 * VOXEL  # away from the label border
    expected = np.where(cx < 0, 1, 2)
    agree = (mesh.face_space[clear] == expected[clear]).mean()
    assert agree > 0.97
    assert set(np.unique(scene.tsdf.space)) <= {0, 1, 2}


def test_frames_without_labels_give_no_space_labels(fused):
    frames, _ = fused
    plain = [Frame(f.image, f.camera, f.pose, depth=f.depth, name=f.name) for f in frames[:3]]
    scene = make().reconstruct(plain)
    assert scene.tsdf.space is None and scene.mesh.face_space is None
    assert len(scene.mesh.faces) > 0


def test_volume_round_trip_rebuilds_the_same_grid(fused):
    from engine.tsdf import extract_mesh, grid_to_volume, volume_to_grid

    _, scene = fused
    vol = scene.tsdf
    grid = volume_to_grid(vol)
    again = grid_to_volume(grid, vol.voxel_size, vol.block_resolution)
    for name in ("block_keys", "tsdf", "weight", "color", "space"):
        np.testing.assert_array_equal(getattr(again, name), getattr(vol, name), err_msg=name)
    mesh = extract_mesh(grid, again)

    def canon(m):
        tri = np.round(m.vertices[m.faces].reshape(len(m.faces), -1), 5)
        return tri[np.lexsort(tri.T[::-1])]

    np.testing.assert_allclose(canon(mesh), canon(scene.mesh), atol=1e-5)


def test_continuing_a_base_volume_equals_one_pass(room, fused):
    frames, whole = fused
    first = make().reconstruct(frames[:5])
    base = Scene(name="cached", tsdf=first.tsdf, style="kept")
    continued = make().reconstruct(frames[5:], base=base)
    assert continued.style == "kept"
    np.testing.assert_array_equal(continued.tsdf.block_keys, whole.tsdf.block_keys)
    np.testing.assert_allclose(continued.tsdf.tsdf, whole.tsdf.tsdf, atol=1e-5)
    np.testing.assert_allclose(continued.tsdf.weight, whole.tsdf.weight, atol=1e-5)


def test_a_small_initial_capacity_grows_without_changing_the_result(fused):
    frames, whole = fused
    small = make(block_count=50).reconstruct(frames)
    assert len(small.tsdf.block_keys) > 50
    np.testing.assert_array_equal(small.tsdf.block_keys, whole.tsdf.block_keys)
    np.testing.assert_array_equal(small.tsdf.tsdf, whole.tsdf.tsdf)
    np.testing.assert_array_equal(small.tsdf.space, whole.tsdf.space)


def test_bad_inputs_say_what_is_wrong(room, fused):
    frames, whole = fused
    no_depth = Frame(frames[0].image, frames[0].camera, frames[0].pose, name="nodepth")
    with pytest.raises(InputError, match="nodepth.*no depth"):
        make().reconstruct([no_depth])
    with pytest.raises(InputError, match="voxel size"):
        make(voxel_size=0.05).reconstruct(frames[:1], base=whole)
    with pytest.raises(InputError, match="no frames"):
        make().reconstruct([])
    with pytest.raises(InputError, match="has no TsdfVolume to continue"):
        make().reconstruct(frames[:1], base=Scene(name="meshonly", mesh=whole.mesh))
