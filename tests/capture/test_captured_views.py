"""Captured photographs kept with a fused scene and projected onto it (renderer=captured_views),
and `doorway eval anchors` on the known box room."""

import dataclasses

import numpy as np
import pytest

from engine import scene_ops
from engine.artifacts import SPACE_A, SPACE_B, Frame
from engine.geometry import look_at
from engine.registry import registry
from plugins.capture.fusion import FusionCapture
from plugins.loaders.testing import room_captures as rc


def _noise_view(renderer, scene, camera, pose, seed=0) -> Frame:
    """A 'photograph' at `pose`: the scene's true depth with a random texture no mesh holds."""
    truth = renderer.render(scene, camera, pose)
    image = np.random.default_rng(seed).random((camera.height, camera.width, 3)).astype(np.float32)
    return Frame(image=image, camera=camera, pose=pose, depth=truth.depth.astype(np.float32))


@pytest.fixture
def wall():
    """A 4 x 4 m wall facing a camera 2 m away, labelled as scene A, and that camera."""
    from engine.artifacts import PinholeCamera
    from engine.geometry import intrinsics

    box = scene_ops.box_scene([2.0, -2.0, 0.0], [2.2, 2.0, 3.0])
    scene = scene_ops.compose([(box, SPACE_A)])
    camera = PinholeCamera(intrinsics(60.0, 60.0, 31.5, 23.5), 64, 48)
    pose = look_at(np.array([0.0, 0.0, 1.5]), np.array([2.0, 0.0, 1.5]))
    return scene, camera, pose


def test_a_render_at_a_photographs_pose_shows_the_photograph(wall):
    scene, camera, pose = wall
    raycast = registry().build("renderer", "raycast", {})
    view = _noise_view(raycast, scene, camera, pose)
    scene = scene_ops.compose([(dataclasses.replace(scene, views=[view]), SPACE_A)])
    out = registry().build("renderer", "captured_views", {}).render(scene, camera, pose)
    hit = out.depth > 0
    assert hit.mean() > 0.9
    assert np.abs(out.image[hit] - view.image[hit]).max() < 1e-4
    assert np.array_equal(out.depth, raycast.render(scene, camera, pose).depth)  # geometry as base
    # a nearby pose sees the same texture, moved: not the mesh's plain grey
    moved = look_at(np.array([0.0, 0.15, 1.5]), np.array([2.0, 0.15, 1.5]))
    near = registry().build("renderer", "captured_views", {}).render(scene, camera, moved)
    grey = raycast.render(scene, camera, moved).image
    assert np.abs(near.image - grey).mean() > 0.1


def test_only_photographs_of_a_pixels_own_space_colour_it(wall):
    scene, camera, pose = wall
    raycast = registry().build("renderer", "raycast", {})
    view = _noise_view(raycast, scene, camera, pose)
    as_b = scene_ops.compose([(dataclasses.replace(scene, views=[view]), SPACE_B)])
    geometry_a = scene_ops.compose([(scene, SPACE_A)])
    mixed = dataclasses.replace(geometry_a, views=as_b.views)  # A's wall, a photograph of B
    out = registry().build("renderer", "captured_views", {}).render(mixed, camera, pose)
    assert np.array_equal(out.image, raycast.render(mixed, camera, pose).image)


def test_an_occluded_point_keeps_the_base_colour(wall):
    scene, camera, pose = wall
    raycast = registry().build("renderer", "raycast", {})
    view = _noise_view(raycast, scene, camera, pose)
    view.depth[:, :32] = 0.5  # something stood in front of the left half when it was taken
    scene = scene_ops.compose([(dataclasses.replace(scene, views=[view]), SPACE_A)])
    out = registry().build("renderer", "captured_views", {}).render(scene, camera, pose)
    base = raycast.render(scene, camera, pose).image
    assert np.array_equal(out.image[:, :31], base[:, :31])
    assert np.abs(out.image[:, 33:] - view.image[:, 33:]).max() < 1e-4


def test_views_move_with_the_scene_and_keep_their_space(wall):
    scene, camera, pose = wall
    view = Frame(image=np.zeros((48, 64, 3), np.float32), camera=camera, pose=pose,
                 depth=np.ones((48, 64), np.float32))
    T = np.eye(4)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    T[:3, 3] = [1.0, 2.0, 0.0]
    moved = scene_ops.transform_scene(dataclasses.replace(scene, views=[view]), T)
    assert np.allclose(moved.views[0].pose, T @ pose)
    both = scene_ops.compose([(moved, SPACE_A), (dataclasses.replace(scene, views=[view]), SPACE_B)])
    assert [int(v.space.flat[0]) for v in both.views] == [SPACE_A, SPACE_B]


def test_the_fused_scene_keeps_evenly_spread_photographs(tmp_path):
    truth = rc.write_room_tum(str(tmp_path / "tum"), n=24, width=128, height=96, fx=80.0)
    cls = registry().get("scene_source", "rgbd").load_class()
    data = cls(cls.Config(**truth["config"])).load()
    out = FusionCapture(FusionCapture.Config(voxel_size=0.03, views=5, view_width=64)).build(data)
    views = out.scene.views
    assert len(views) == 5 and views[0].image.shape == (48, 64, 3) and views[0].depth.shape == (48, 64)
    fused = [f.pose for f in out.sequences[0].frames]
    assert np.allclose(views[0].pose, fused[0]) and np.allclose(views[-1].pose, fused[-1])
    assert abs(views[0].pose[2, 3] - 1.45) < 0.03  # in the aligned world (floor at 0)
    none = FusionCapture(FusionCapture.Config(voxel_size=0.03, views=0)).build(data)
    assert none.scene.views == []


@pytest.mark.slow
def test_eval_anchors_prints_one_row_per_renderer(tmp_path, capsys):
    from engine.cli import main

    truth = rc.write_room_tum(str(tmp_path / "tum"), n=48, width=160, height=120, fx=125.0, cell=0.03)
    K = truth["config"]["intrinsics"]
    code = main(["eval", "anchors", "scene_source=rgbd", f"scene_source.path={tmp_path / 'tum'}",
                 "scene_source.layout=tum", f"scene_source.intrinsics=[{','.join(str(float(k)) for k in K)}]",
                 "capture.voxel_size=0.03", "--width", "160", "--out", str(tmp_path / "out")])
    assert code == 0
    table = (tmp_path / "out" / "anchors.md").read_text()
    rows = {ln.split("|")[1].strip(): ln.split("|") for ln in table.splitlines() if ln.startswith("| `")}
    assert set(rows) == {"`raycast`", "`captured_views`"}
    psnr = {k: float(v[7]) for k, v in rows.items()}
    # the photographs' own texture beats the TSDF's voxel-averaged colours at their poses
    assert psnr["`captured_views`"] > psnr["`raycast`"] + 1.0
    assert "12 held-out photographs" in table and table in capsys.readouterr().out


def test_a_generated_scene_renders_exactly_as_raycast():
    """Scenes without photographs (every generated scene) are the base renderer's, bit for bit:
    the transition suite's figures do not move with the default renderer."""
    from engine.artifacts import PinholeCamera
    from engine.geometry import intrinsics
    from engine.testing import samples

    scene = samples.box_room_scene()
    camera = PinholeCamera(intrinsics(60.0, 60.0, 31.5, 23.5), 64, 48)
    pose = look_at(np.array([1.0, 1.0, 1.4]), np.array([2.5, 1.8, 1.2]))
    a = registry().build("renderer", "captured_views", {}).render(scene, camera, pose)
    b = registry().build("renderer", "raycast", {}).render(scene, camera, pose)
    assert scene.views == [] and np.array_equal(a.image, b.image) and np.array_equal(a.depth, b.depth)
