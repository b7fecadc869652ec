"""The seed's Inliers / Reproj (epipolar metric) on a rendered synthetic room with known poses."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from engine.artifacts import SPACE_A, SPACE_B, SPACE_T, Frame, PinholeCamera
from engine.errors import InputError
from engine.geometry import intrinsics_from_fov, look_at, make_pose
from engine.registry import registry

W, H = 320, 240  # the keyframes' size in the flows: SIFT needs the detail


def plugin(stage, name, **overrides):
    cls = registry().get(stage, name).load_class()
    return cls(cls.Config(**overrides))


@pytest.fixture(scope="module")
def room():
    """A textured synthetic room whose faces are A (x below the middle) or B (above)."""
    data = plugin("scene_source", "synthetic", seed=3, style="apartment", clutter=4, posters=4,
                  sequences={"count": 0}, panoramas={"per_room": 0}).load()
    scene = data.scene
    centres = np.asarray(scene.mesh.vertices)[scene.mesh.faces].mean(axis=1)
    mid = 0.5 * (centres[:, 0].min() + centres[:, 0].max())
    labels = np.where(centres[:, 0] < mid, SPACE_A, SPACE_B).astype(np.uint8)
    return dataclasses.replace(scene, mesh=dataclasses.replace(scene.mesh, face_space=labels))


@pytest.fixture(scope="module")
def renderer():
    return plugin("renderer", "raycast", max_texels=200_000)


@pytest.fixture(scope="module")
def views(room, renderer):
    """(keyframe, frame at its true pose): 0.25 m apart, both looking across the room."""
    lo, hi = np.asarray(room.mesh.vertices).min(axis=0), np.asarray(room.mesh.vertices).max(axis=0)
    c = 0.5 * (lo + hi)
    cam = PinholeCamera(intrinsics_from_fov(W, H, np.radians(70.0)), W, H)
    eye = np.array([lo[0] + 0.8, c[1] - 0.3, 1.5])
    target = np.array([hi[0] - 0.5, c[1], 0.9])
    key = renderer.render(room, cam, look_at(eye, target))
    key.name = "key"
    truth = look_at(eye + np.array([0.15, 0.2, 0.0]), target + np.array([0.0, 0.3, 0.0]))
    frame = renderer.render(room, cam, truth)
    return key, Frame(frame.image, cam, truth, name="frame")


def at(frame, pose):
    return Frame(frame.image, frame.camera, pose, name=frame.name)


def pitched(pose, deg):
    """The pose turned about its camera x axis: points move across the (near-horizontal)
    epipolar lines of this sideways baseline, which is what the epipolar test can see."""
    return pose @ make_pose(Rotation.from_euler("x", deg, degrees=True).as_matrix(), np.zeros(3))


def test_true_pose_gives_many_subpixel_inliers(views):
    key, frame = views
    m = plugin("metric", "epipolar").compute([frame], [key])
    assert m.values["geo_frames"] == 1.0
    assert m.values["geo_inliers"] >= 100
    assert m.values["geo_inliers"] >= 0.6 * m.values["geo_matches"]
    assert m.values["geo_reproj_px"] < 0.6  # SIFT keypoint noise on rendered texture


def test_one_degree_error_loses_inliers_and_raises_reprojection(views):
    key, frame = views
    epi = plugin("metric", "epipolar")
    good = epi.compute([frame], [key]).values
    bad = epi.compute([at(frame, pitched(frame.pose, 1.0))], [key])
    assert bad.values["geo_matches"] == good["geo_matches"]  # same images: same matches
    assert bad.values["geo_inliers"] < 0.5 * good["geo_inliers"]
    if "geo_reproj_px" in bad.values:  # survivors lie along the epipolar lines, far in 2D
        assert bad.values["geo_reproj_px"] > 2 * good["geo_reproj_px"]
    # a yaw error slides points along these near-horizontal epipolar lines: the epipolar test
    # misses part of it, the 2D reprojection error does not
    yawed = frame.pose @ make_pose(Rotation.from_euler("y", 1.0, degrees=True).as_matrix(),
                                   np.zeros(3))
    slid = epi.compute([at(frame, yawed)], [key]).values
    assert slid["geo_inliers"] < good["geo_inliers"]
    assert slid["geo_reproj_px"] > 2 * good["geo_reproj_px"]
    # translation error: 5 cm sideways
    moved = frame.pose.copy()
    moved[:3, 3] += 0.05 * moved[:3, 1]  # along the camera's y (down) axis
    worse = epi.compute([at(frame, moved)], [key]).values
    assert worse["geo_inliers"] < good["geo_inliers"]


def test_transition_and_masked_keyframe_pixels_are_never_counted(views):
    key, frame = views
    epi = plugin("metric", "epipolar")
    assert epi.compute([frame], [key]).values["geo_matches"] > 0
    all_t = dataclasses.replace(key, space=np.full_like(key.space, SPACE_T))
    m = epi.compute([frame], [all_t])
    assert m.values["geo_matches"] == 0 and m.values["geo_inliers"] == 0
    assert "geo_reproj_px" in m.unavailable
    # half T: only matches whose keyframe pixel is A/B remain, and fewer of them
    half = key.space.copy()
    half[:, : W // 2] = SPACE_T
    partial = epi.compute([frame], [dataclasses.replace(key, space=half)]).values
    assert 0 < partial["geo_matches"] < epi.compute([frame], [key]).values["geo_matches"]
    # the inpaint mask excludes pixels the same way
    masked = dataclasses.replace(key, mask=np.ones(key.space.shape, bool))
    assert epi.compute([frame], [masked]).values["geo_matches"] == 0


def test_frames_per_keyframe_sum_and_mask_selects_frames(views):
    key, frame = views
    epi = plugin("metric", "epipolar")
    one = epi.compute([frame], [key]).values["geo_inliers"]
    assert epi.compute([frame], [key, key]).values["geo_inliers"] == 2 * one
    skewed = at(frame, pitched(frame.pose, 3.0))
    both = epi.compute([frame, skewed], [key]).values
    only = epi.compute([frame, skewed], [key], mask=[True, False]).values
    assert only["geo_frames"] == 1 and only["geo_inliers"] == one
    assert both["geo_frames"] == 2 and both["geo_inliers"] < one
    # Reproj pools every inlier of every frame (not a mean of per-frame means)
    errors = np.concatenate([epi.score(f, [key]).errors for f in (frame, skewed)])
    assert both["geo_inlier_total"] == len(errors)
    assert both["geo_reproj_px"] == pytest.approx(errors.mean())
    assert both["geo_reproj_median_px"] == pytest.approx(np.median(errors))
    nothing = epi.compute([frame], [key], mask=[False])
    assert not nothing.values and "none registered" in nothing.unavailable["geo_inliers"]


def test_textureless_frame_scores_zero_without_error(views):
    key, frame = views
    flat = Frame(np.full((H, W, 3), 0.5, np.float32), frame.camera, frame.pose, name="flat")
    m = plugin("metric", "epipolar").compute([flat], [key])
    assert m.values["geo_inliers"] == 0 and m.values["geo_frames"] == 1
    assert "geo_reproj_px" in m.unavailable


def test_features_are_cached_by_image_content(views):
    key, frame = views
    epi = plugin("metric", "epipolar")
    a = epi.features(frame.image)
    assert epi.features(frame.image.copy()) is a  # same content, another array: one extraction
    assert epi.features(key.image) is not a


def test_plane_example_known_answer():
    epi = plugin("metric", "epipolar")
    frames, key, _ = epi.example_inputs()
    true, off = (epi.score(f, [key]) for f in frames)
    assert true.inliers >= 0.95 * true.matches > 100 and true.reproj_px < 0.2
    assert off.inliers == 0  # 2 degrees across the epipolar lines


def test_sampson_distance_is_zero_on_the_epipolar_line_and_grows_off_it():
    epi = plugin("metric", "epipolar")
    K = intrinsics_from_fov(W, H, np.radians(70.0))
    T = make_pose(np.eye(3), np.array([-0.2, 0.0, 0.0]))  # frame 0.2 m to the right of the key
    F = epi.fundamental(K, K, T)
    x_key = np.array([[40.0, 30.0], [100.0, 90.0]])
    x_frame = x_key - np.array([10.0, 0.0])  # horizontal disparity: on the epipolar line
    np.testing.assert_allclose(epi.sampson_distance(F, x_key, x_frame), 0.0, atol=1e-9)
    # d px across the (horizontal) line in the frame only: Sampson = d / sqrt(2)
    d = epi.sampson_distance(F, x_key, x_frame + np.array([0.0, 2.0]))
    np.testing.assert_allclose(d, 2.0 / np.sqrt(2.0), rtol=1e-9)


def test_bad_input_is_one_clear_line(views):
    key, frame = views
    epi = plugin("metric", "epipolar")
    with pytest.raises(InputError, match="4x4"):
        epi.compute([at(frame, np.eye(4)[:3])], [key])
    with pytest.raises(InputError, match="non-finite"):
        epi.compute([at(frame, np.full((4, 4), np.nan))], [key])
    small = Frame(frame.image[::2, ::2].copy(), frame.camera, frame.pose, name="small")
    with pytest.raises(InputError, match="share intrinsics"):
        epi.compute([small], [key])
    with pytest.raises(InputError, match="depth and space labels"):
        epi.compute([frame], [dataclasses.replace(key, depth=None)])
    with pytest.raises(InputError, match="mask has 2 entries"):
        epi.compute([frame], [key], mask=[True, False])
    with pytest.raises(InputError, match="list of Frames"):
        epi.compute(np.zeros((4, 4)), [key])
    with pytest.raises(InputError) as err:
        epi.compute([at(frame, np.eye(3))], [key])
    assert "\n" not in str(err.value) and "(3, 3)" in str(err.value)
