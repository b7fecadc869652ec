"""A COLMAP model without dense depth enters the capture stage through a monocular depth plugin
(capture.depth): each frame's estimate is scaled to the SfM points it sees, then fused."""

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest

from engine.artifacts import PointCloud
from engine.errors import InputError
from engine.ranges import ranged
from engine.registry import PluginSpec, registry
from engine.stages import DepthEstimator
from plugins.capture.fusion import FusionCapture, sfm_scale
from test_capture import _check_room, _load

TRUTH: dict[str, np.ndarray] = {}  # frame name -> its true depth (SfM units)


@dataclass
class ScaledTruthConfig:
    """A stand-in monocular model that is right up to a scale it does not know: what is tested
    is the scale fit to the SfM points and the plumbing, not a model's error."""

    factor: float = ranged(0.7, "(0, inf)")
    """The estimate's scale against the truth (unknown to the capture stage)."""


class ScaledTruthDepth(DepthEstimator):
    Config = ScaledTruthConfig

    def estimate(self, frame):
        return (TRUTH[frame.name] * self.config.factor).astype(np.float32)


SPEC = PluginSpec("scaled_truth", "depth", ScaledTruthConfig, f"{__name__}.ScaledTruthDepth",
                  "the true depth at an unknown scale (tests)")


@pytest.fixture
def sparse_room(tmp_path):
    """The COLMAP box room with its depth taken away and SfM-like points (every 9th pixel of
    every frame, back-projected), as a sparse model without MVS gives it."""
    registry().add(SPEC)
    data, truth = _load("colmap", tmp_path)
    frames = data.sequences[0].frames
    pts = []
    for f in frames:
        v, u = np.mgrid[3:f.depth.shape[0]:9, 3:f.depth.shape[1]:9]
        d = f.depth[v, u]
        K = f.camera.K
        cam = np.stack([(u - K[0, 2]) / K[0, 0] * d, (v - K[1, 2]) / K[1, 1] * d, d], -1)[d > 0]
        pts.append(cam @ f.pose[:3, :3].T + f.pose[:3, 3])
    TRUTH.clear()
    TRUTH.update({f.name: f.depth.copy() for f in frames})
    seq = dataclasses.replace(data.sequences[0], frames=[dataclasses.replace(f, depth=None) for f in frames])
    sparse = dataclasses.replace(data, sequences=[seq], points=PointCloud(np.concatenate(pts)))
    yield sparse, truth
    registry().remove("depth", "scaled_truth")


def test_a_sparse_model_becomes_the_known_room_through_monocular_depth(sparse_room):
    data, truth = sparse_room
    out = FusionCapture(FusionCapture.Config(voxel_size=0.03, camera_height=1.45,
                                             depth="scaled_truth")).build(data)
    _check_room(out, truth)
    assert out.meta["capture"]["monocular_depth"] == {"plugin": "scaled_truth", "frames": 24,
                                           "frames_without_scale": 0}


def test_without_a_depth_plugin_or_points_the_capture_is_refused(sparse_room):
    data, _ = sparse_room
    with pytest.raises(InputError, match="capture_a.depth=depth_anything"):
        FusionCapture(FusionCapture.Config(voxel_size=0.03, camera_height=1.45)).build(data)
    with pytest.raises(InputError, match="has none"):
        FusionCapture(FusionCapture.Config(voxel_size=0.03, camera_height=1.45, depth="scaled_truth")
                      ).build(dataclasses.replace(data, points=None))


def test_the_scale_fit_refuses_an_estimate_that_is_not_the_scene(sparse_room):
    data, _ = sparse_room
    f = data.sequences[0].frames[0]
    points = np.asarray(data.points.points)
    truth = TRUTH[f.name]
    assert sfm_scale(truth * 0.5, f, points, 30) == pytest.approx(2.0, rel=1e-3)
    noise = np.random.default_rng(0).uniform(0.1, 5.0, truth.shape).astype(np.float32)
    assert sfm_scale(noise, f, points, 30) is None  # no scale makes it agree with the points
    assert sfm_scale(truth, f, points[:5], 30) is None  # too few points
