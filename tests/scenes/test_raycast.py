"""The raycast renderer: depth conventions, labels, vertex colours, TSDF scenes, caching."""

import numpy as np
import pytest

from engine.artifacts import SEM, Material, Mesh, PinholeCamera, Scene
from engine.errors import InputError
from engine.geometry import (dir_to_equirect, equirect_rays, intrinsics_from_fov, look_at,
                             yaw_pose)
from engine.scene_ops import box_mesh, merge_meshes


def _room(half=2.0, height=3.0):
    """A closed box room (inward faces do not matter: shading is two-sided)."""
    mesh = box_mesh([-half, -half, 0], [half, half, height], semantic=SEM["wall"], material=0)
    return Scene(name="box", mesh=mesh, materials=[Material("plaster", [0.7, 0.7, 0.7])])


def test_pinhole_depth_is_z_depth_everywhere(renderer):
    scene = _room()
    cam = PinholeCamera(intrinsics_from_fov(64, 48, np.radians(90)), 64, 48)
    f = renderer.render(scene, cam, look_at(np.array([0.0, 0, 1.5]), np.array([1.0, 0, 1.5])))
    # the wall x = 2 fills the view: every pixel's z-depth is 2 even at the corners
    np.testing.assert_allclose(f.depth, 2.0, atol=1e-5)
    assert f.depth.dtype == np.float32 and not f.mask.any()
    assert f.semantic.dtype == np.uint8 and (f.semantic == SEM["wall"]).all()
    # normals: world frame, unit, facing the camera (-x for the wall at +x)
    np.testing.assert_allclose(f.normals.reshape(-1, 3), [[-1, 0, 0]] * f.depth.size, atol=1e-5)


def test_panorama_depth_is_range_and_follows_the_equirect_convention(renderer):
    scene = _room(half=2.0, height=4.0)
    centre = np.array([0.0, 0.0, 2.0])  # room centre: the box spans +-2 in every axis around it
    p = renderer.render_panorama(scene, 128, yaw_pose(centre))
    d = equirect_rays(128, 64)
    expected = 2.0 / np.abs(d).max(axis=-1)  # range to the cube's surface along each ray
    np.testing.assert_allclose(p.depth, expected, rtol=1e-4)
    # pixel of direction +x (longitude 0) sits at column W/2 - 0.5: its range is 2
    u, v = dir_to_equirect(np.array([1.0, 0.0, 0.0]), 128, 64)
    assert abs(p.depth[int(round(v)), int(round(u))] - 2.0) < 0.01
    # a yawed panorama sees the same world: turning by yaw shifts the image by yaw / 2pi * W
    q = renderer.render_panorama(scene, 128, yaw_pose(centre, np.pi / 2))
    np.testing.assert_allclose(np.roll(q.depth, 32, axis=1), p.depth, rtol=1e-4)


def test_vertex_coloured_mesh_shows_interpolated_colours_unlit(renderer):
    v = np.array([[2, -5, -5], [2, 5, -5], [2, 0, 8]], np.float64)
    colors = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    scene = Scene(name="tri", mesh=Mesh(v, np.array([[0, 1, 2]], np.int32), vertex_colors=colors))
    cam = PinholeCamera(intrinsics_from_fov(32, 32, np.radians(20)), 32, 32)
    f = renderer.render(scene, cam, look_at(np.zeros(3), np.array([1.0, 0, 0])))
    # the view centre (0, 0) is at barycentrics solving v0 + u (v1 - v0) + w (v2 - v0) = (y, z)
    A = np.array([[10.0, 5.0], [0.0, 13.0]])
    u, w = np.linalg.solve(A, [5.0, 5.0])
    expected = (1 - u - w) * colors[0] + u * colors[1] + w * colors[2]
    np.testing.assert_allclose(f.image[16, 16], expected, atol=0.03)


def test_point_light_brightens_nearby_surfaces(renderer):
    scene = _room()
    scene.lighting.point_lights = []
    cam = PinholeCamera(intrinsics_from_fov(32, 24, np.radians(60)), 32, 24)
    pose = look_at(np.array([0.0, 0, 1.5]), np.array([1.0, 0, 1.5]))
    dark = renderer.render(scene, cam, pose).image.mean()
    lit = Scene(name="box2", mesh=scene.mesh, materials=scene.materials)
    lit.lighting.point_lights = [[1.5, 0.0, 1.5, 0.8]]
    assert renderer.render(lit, cam, pose).image.mean() > dark + 0.05


def test_shadows_darken_what_an_occluder_hides(renderer):
    from engine.artifacts import Lighting
    from plugins.render.raycast import RaycastRenderer

    wall = box_mesh([-3, -3, 0], [3, 3, 3], semantic=SEM["wall"], material=0)
    blocker = box_mesh([1.0, -0.5, 1.0], [1.2, 0.5, 2.0], material=0)
    scene = Scene(name="shadow", mesh=merge_meshes([wall, blocker]),
                  materials=[Material("plain", [0.8, 0.8, 0.8])],
                  lighting=Lighting(ambient=0.2, intensity=0.0, point_lights=[[0.5, 0.0, 1.5, 1.5]]))
    cam = PinholeCamera(intrinsics_from_fov(32, 24, np.radians(40)), 32, 24)
    pose = look_at(np.array([-2.5, 0, 1.5]), np.array([3.0, 0, 1.5]))
    shadowed = RaycastRenderer(shadows=True)
    # the wall x = 3 right behind the blocker: lit without shadows, dark with them
    plain = renderer.render(scene, cam, pose)
    with_shadow = shadowed.render(scene, cam, pose)
    assert np.allclose(plain.depth, with_shadow.depth)
    behind = plain.depth > 5.0  # the far wall around the blocker: inside its shadow from the lamp
    assert behind.mean() > 0.3
    assert with_shadow.image[behind].mean() < plain.image[behind].mean() - 0.1


def test_tsdf_only_scene_renders_through_its_mesh(renderer):
    from engine.registry import registry
    from engine.errors import UnknownPluginError

    try:
        spec = registry().get("reconstructor", "tsdf")
    except UnknownPluginError:
        pytest.skip("no tsdf reconstructor installed")
    recon = spec.load_class()(spec.load_class().Config(voxel_size=0.05))
    scene = _room()
    cam = PinholeCamera(intrinsics_from_fov(80, 60, np.radians(70)), 80, 60)
    frames = [renderer.render(scene, cam, look_at(np.array([0.0, 0, 1.5]),
                                                  np.array([np.cos(a), np.sin(a), 1.4])))
              for a in np.linspace(-0.4, 0.4, 3)]
    fused = recon.reconstruct(frames)
    tsdf_only = Scene(name="tsdf", tsdf=fused.tsdf)
    f = renderer.render(tsdf_only, cam, frames[1].pose)
    valid = (f.depth > 0) & (frames[1].depth > 0)
    assert valid.mean() > 0.8
    assert np.median(np.abs(f.depth[valid] - frames[1].depth[valid])) < 0.05


def test_prepared_scene_is_cached_per_scene_object(renderer, room_scene):
    assert renderer.prepared(room_scene) is renderer.prepared(room_scene)
    other = Scene(name=room_scene.name, mesh=room_scene.mesh, materials=room_scene.materials)
    assert renderer.prepared(other) is not renderer.prepared(room_scene)


def test_bad_inputs_are_reported(renderer):
    with pytest.raises(InputError, match="even"):
        renderer.render_panorama(_room(), 101, np.eye(4))
    with pytest.raises(InputError, match="4x4"):
        renderer.render(_room(), PinholeCamera(np.eye(3), 4, 4), np.eye(3))
    with pytest.raises(InputError, match="neither a mesh nor a TSDF"):
        renderer.render(Scene(name="empty"), PinholeCamera(np.eye(3), 4, 4), np.eye(4))


def test_composite_of_a_vertex_coloured_and_a_textured_mesh_shows_both(renderer):
    from engine.artifacts import SPACE_A, SPACE_T
    from engine.scene_ops import box_scene, compose

    scan = box_scene([2.0, -3.0, 0.0], [2.2, -0.01, 3.0])  # a "reconstruction": colours only
    scan.mesh.vertex_colors = np.tile(np.float32([[0.1, 0.8, 0.1]]), (len(scan.mesh.vertices), 1))
    scan.mesh.face_material[:] = -1
    block = box_scene([2.0, 0.01, 0.0], [2.2, 3.0, 3.0], material=Material("plain", [0.9, 0.1, 0.1]))
    scene = compose([(scan, SPACE_A), (block, SPACE_T)])
    cam = PinholeCamera(intrinsics_from_fov(64, 48, np.radians(60)), 64, 48)
    f = renderer.render(scene, cam, look_at(np.array([0.0, 0, 1.5]), np.array([1.0, 0, 1.5])))
    # image right is -y from here: the scan (y < 0) on the right, the block on the left
    left, right = f.image[24, 8], f.image[24, 56]
    np.testing.assert_allclose(right, [0.1, 0.8, 0.1], atol=0.02)  # captured colour, unlit
    assert left[0] > 0.3 and left[0] > 3 * left[1]  # lit red material
    assert f.space[24, 56] == SPACE_A and f.space[24, 8] == SPACE_T
