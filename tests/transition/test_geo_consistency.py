"""Inliers / Reproj in the evaluation: the shared first video's frames as generated, each at the
method's pose for it, against the region's keyframes (seed Table 2 definition)."""

import numpy as np
import pytest

from engine.artifacts import Frame, Localization, Metrics
from engine.errors import InputError
from engine.geometry import make_pose
from engine.registry import registry
from flows.transition.anchoring import AnchoringResult, LocalizedFrame, RegionVideo
from flows.transition.evaluation import (first_video_at_estimated_poses, geometric_consistency,
                                         summarize)


def epipolar():
    cls = registry().get("metric", "epipolar").load_class()
    return cls(cls.Config())


def region(poses_by_index, later_video=None):
    """A plane seen by a keyframe and two generated frames (true poses known); the method's
    localized frames carry the given poses and a flat grey anchor image (so only the raw video
    frames can produce matches)."""
    frames, key, _ = epipolar().example_inputs()
    truth = [make_pose(np.eye(3), np.array([0.08 * (i + 1), 0.0, 0.0])) for i in range(2)]
    raw = [Frame(f.image, f.camera, np.full((4, 4), np.nan), name=f"v0/{i + 1}")
           for i, f in enumerate(frames)]
    video = RegionVideo("LEFT", None, [key] + raw + [key], [key.pose] + truth + [key.pose], [])
    grey = np.full_like(key.image, 0.5)

    def lf(pose, v, i):
        return LocalizedFrame(Frame(grey, key.camera, pose), pose, Localization(pose, True, "", 50, 40, 0.3),
                              v, i, "forward")

    loc = [lf(p, 0, i) for i, p in poses_by_index.items()]
    if later_video is not None:
        loc.append(lf(later_video, 1, 1))
    return AnchoringResult("LEFT", key, key, loc, []), video, truth


def test_scores_first_video_frames_at_the_methods_poses():
    _, _, truth = region({})
    res, video, truth = region({1: truth[0], 2: truth[1]}, later_video=np.eye(4))
    frames = first_video_at_estimated_poses(res, video)
    assert [f.name for f in frames] == ["v0/1", "v0/2"]  # keyframe ends and later videos left out
    np.testing.assert_array_equal(frames[1].pose, truth[1])
    assert frames[0].image is video.frames[1].image  # as generated, not the method's anchor image
    geo, per = geometric_consistency(res, video, epipolar(), per_frame=True)
    v = geo.values
    assert v["LEFT/geo_frames"] == 2 and len(per) == 2
    assert v["LEFT/inliers"] == pytest.approx(np.mean([m.values["geo_inliers"] for m in per]))
    # both frames at their true pose: nearly every anchor match is an inlier, sub-pixel error
    assert v["LEFT/inliers"] > 0.95 * v["LEFT/geo_matches"] > 100
    assert v["LEFT/reproj_px"] < 0.2

    wrong = truth[1] @ make_pose(np.eye(3), np.array([0.0, 0.05, 0.0]))  # 5 cm down
    res2, video2, _ = region({1: truth[0], 2: wrong})
    bad, _ = geometric_consistency(res2, video2, epipolar())
    assert bad.values["LEFT/inliers"] < v["LEFT/inliers"]


def test_a_method_without_first_video_poses_is_unavailable_with_a_reason():
    res, video, _ = region({})
    geo, per = geometric_consistency(res, video, epipolar())
    assert per == [] and geo.values["LEFT/geo_frames"] == 0
    assert "registered no inner frame" in geo.unavailable["LEFT/inliers"]
    other = RegionVideo("RIGHT", None, video.frames, video.gt, [])
    with pytest.raises(InputError, match="region RIGHT given for LEFT"):
        first_video_at_estimated_poses(res, other)


def test_summary_pools_inliers_per_frame_and_reprojection_per_inlier():
    regions = [Metrics({"LEFT/inliers": 100.0, "LEFT/geo_frames": 3.0, "LEFT/reproj_px": 0.5,
                        "LEFT/geo_inlier_total": 300.0, "LEFT/pnp_inliers": 50.0}),
               Metrics({"RIGHT/inliers": 20.0, "RIGHT/geo_frames": 1.0, "RIGHT/reproj_px": 0.9,
                        "RIGHT/geo_inlier_total": 20.0})]
    s = summarize([], regions)
    assert s.values["inliers"] == pytest.approx((3 * 100 + 20) / 4)  # per frame
    assert s.values["reproj_px"] == pytest.approx((300 * 0.5 + 20 * 0.9) / 320)  # per inlier
    assert s.values["geo_frames"] == 4
    none = summarize([], [Metrics({"LEFT/geo_frames": 0.0}, {"LEFT/inliers": "no frame"})])
    assert none.unavailable["inliers"] == "no frame" and "inliers" not in none.values
