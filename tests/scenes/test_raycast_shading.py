"""The raycast renderer's lighting: what it computes once per face matches the per-pixel formula."""

import numpy as np
import pytest

from engine.artifacts import SEM, Lighting, Material, PinholeCamera, Scene
from engine.geometry import equirect_rays, intrinsics_from_fov, look_at, pixel_grid, pixels_to_rays
from engine.scene_ops import box_mesh, merge_meshes

GREY = 0.6  # albedo of faces without a material and without vertex colours
RADIUS = 2.5  # RaycastConfig.light_radius default


def _grey_scene(block: bool = True) -> Scene:
    """Untextured faces (grey albedo): a room and, optionally, a free-standing block (its far
    faces turn their backs on the camera)."""
    parts = [box_mesh([-3, -3, 0], [3, 3, 3], semantic=SEM["wall"], material=-1)]
    if block:
        parts.append(box_mesh([0.8, -0.6, 0.0], [1.4, 0.4, 1.2], semantic=SEM["clutter"],
                              material=-1))
    lighting = Lighting(ambient=0.3, direction=[0.4, -0.2, -0.9], intensity=0.5,
                        color=[1.0, 0.9, 0.8],
                        point_lights=[[0.5, 1.0, 2.6, 0.9], [-1.5, -1.0, 1.0, 0.4, 0.2, 0.4, 1.0]])
    return Scene(name="grey", mesh=merge_meshes(parts), lighting=lighting)


def _expected(points, normals, lighting: Lighting) -> np.ndarray:
    """Per-pixel reference: grey x (ambient + Lambert + point lights / ((1 + d^2/r^2) d)),
    clipped at 1, from the renderer's own hit points and viewer-facing normals."""
    color = np.asarray(lighting.color)
    light = lighting.ambient * (0.5 + 0.5 * color) * np.ones_like(points)
    d = np.asarray(lighting.direction) / np.linalg.norm(lighting.direction)
    light += np.maximum(normals @ -d, 0)[:, None] * lighting.intensity * color
    for pl in lighting.point_lights:
        to_light = np.asarray(pl[:3]) - points
        dist = np.linalg.norm(to_light, axis=1)
        cos = np.maximum(np.einsum("ij,ij->i", normals, to_light), 0) / dist
        tint = np.asarray(pl[4:7]) if len(pl) >= 7 else color
        light += (pl[3] * cos / (1 + dist**2 / RADIUS**2))[:, None] * tint
    return np.minimum(GREY * light, 1.0)


@pytest.mark.parametrize("eye", [[-2.0, 1.5, 1.6], [2.5, -2.5, 0.5]])
def test_pinhole_lighting_matches_the_per_pixel_formula(renderer, eye):
    scene = _grey_scene()
    cam = PinholeCamera(intrinsics_from_fov(64, 48, np.radians(90)), 64, 48)
    pose = look_at(np.array(eye), np.array([1.0, 0.0, 0.8]))
    f = renderer.render(scene, cam, pose)
    u, v = pixel_grid(64, 48)
    rays = pixels_to_rays(cam.K, np.stack([u, v], -1)).reshape(-1, 3)
    points = (pose[:3, :3] @ (rays * f.depth.reshape(-1, 1)).T).T + pose[:3, 3]
    normals = f.normals.reshape(-1, 3).astype(np.float64)
    # the normals face the viewer: the block's far sides and the room's walls alike
    view_dirs = points - pose[:3, 3]
    assert (np.einsum("ij,ij->i", normals, view_dirs) < 0).all()
    np.testing.assert_allclose(f.image.reshape(-1, 3), _expected(points, normals, scene.lighting),
                               atol=1e-5)


def test_panorama_lighting_matches_the_per_pixel_formula(renderer):
    scene = _grey_scene(block=False)
    pose = look_at(np.array([-1.0, -1.5, 1.4]), np.array([1.0, 0.0, 1.4]))
    p = renderer.render_panorama(scene, 128, pose)
    dirs = equirect_rays(128, 64).reshape(-1, 3)
    points = (pose[:3, :3] @ (dirs * p.depth.reshape(-1, 1)).T).T + pose[:3, 3]
    # a Panorama has no normals: every hit is on a wall of the room, whose normal faces inwards
    gap = np.concatenate([points - [-3.0, -3.0, 0.0], [3.0, 3.0, 3.0] - points], axis=1)
    k = np.argmin(np.abs(gap), axis=1)
    normals = np.zeros_like(points)
    normals[np.arange(len(k)), k % 3] = np.where(k < 3, 1.0, -1.0)
    np.testing.assert_allclose(p.image.reshape(-1, 3), _expected(points, normals, scene.lighting),
                               atol=1e-5)


def test_emissive_faces_show_their_albedo_whatever_the_light(renderer):
    wall = box_mesh([-3, -3, 0], [3, 3, 3], semantic=SEM["wall"], material=0)
    pane = box_mesh([2.9, -1.0, 0.8], [2.95, 1.0, 2.2], semantic=SEM["window"], material=1)
    materials = [Material("plaster", [0.7, 0.7, 0.7]), Material("window", [0.5, 0.7, 0.9])]
    cam = PinholeCamera(intrinsics_from_fov(48, 36, np.radians(50)), 48, 36)
    pose = look_at(np.array([0.0, 0.0, 1.5]), np.array([1.0, 0.0, 1.5]))
    images = []
    for lighting in (Lighting(ambient=0.2, intensity=0.1),
                     Lighting(ambient=0.9, intensity=0.8, point_lights=[[2.0, 0.0, 1.5, 2.0]])):
        scene = Scene(name="window", mesh=merge_meshes([wall, pane]), materials=materials,
                      lighting=lighting)
        images.append(renderer.render(scene, cam, pose))
    glass = images[0].semantic == SEM["window"]
    assert glass.mean() > 0.3
    np.testing.assert_array_equal(images[0].image[glass], images[1].image[glass])
    assert images[1].image[~glass].mean() > images[0].image[~glass].mean() + 0.1


def test_large_mesh_seen_by_few_rays_gets_the_same_face_terms(renderer, room_scene):
    """With more faces than rays only the faces hit are lit per view; those terms equal the
    ones of the all-faces path."""
    prep = renderer.prepared(room_scene)
    M = len(prep.faces)
    pose = look_at(np.array([1.0, 1.0, 1.5]), np.array([2.0, 1.5, 1.4]))
    hit = np.array([0, 5, 17, M - 1, 17, 0xFFFFFFFF], np.uint32)  # a few faces and a miss
    few = prep._view(room_scene.lighting, renderer.config, pose, hit)
    everything = np.concatenate([hit, np.zeros(M, np.uint32)])  # more rays than faces
    full = prep._view(room_scene.lighting, renderer.config, pose, everything)
    faces = [0, 5, 17, M - 1, M]  # M: the miss row
    np.testing.assert_array_equal(few.sign[faces], full.sign[faces])
    np.testing.assert_array_equal(few.base[:, faces], full.base[:, faces])
    assert len(few.numer) == len(room_scene.lighting.point_lights) > 0
    np.testing.assert_array_equal(few.numer[:, faces], full.numer[:, faces])
    assert few.sign[M] == 0 and not few.base[:, M].any()
