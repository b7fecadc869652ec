"""video/diffusers_keyframes with a tiny randomly initialised Wan first-last-frame pipeline."""

import numpy as np
import pytest

from engine import geometry
from engine.artifacts import VideoRequest
from engine.errors import ConfigError, InputError
from engine.registry import registry
from engine.testing import samples

pytest.importorskip("diffusers")


def build(**settings):
    return registry().build("video", "diffusers_keyframes", settings)


def request(n=5, seed=1, width=64, height=48, with_trajectory=True):
    start = samples.frame(width, height, seed=0, with_mask=False)
    end = samples.frame(width, height, seed=1, with_mask=False)
    end.pose = geometry.look_at(np.array([0.0, 0.3, 0.0]), np.array([1.0, 0.3, 0.0]))
    traj = geometry.interpolate_poses(start.pose, end.pose, np.linspace(0, 1, n)) if with_trajectory else []
    return VideoRequest(start, end, frames=n, prompt="a corridor", seed=seed, trajectory=traj)


def test_frames_at_keyframe_resolution_with_keyframes_at_the_ends(tiny_video):
    req = request(width=70, height=50)  # not a multiple of 16: generated at 64x48, resized back
    seq = build(**tiny_video).generate(req)
    assert len(seq.frames) == 5 and not seq.poses_known
    for f, pose in zip(seq.frames, req.trajectory, strict=True):
        assert f.image.shape == (50, 70, 3) and f.image.dtype == np.float32
        assert 0 <= f.image.min() and f.image.max() <= 1 and f.depth is None
        assert np.array_equal(f.pose, pose)  # placeholders: the requested path
    assert np.array_equal(seq.frames[0].image, req.start.image)
    assert np.array_equal(seq.frames[-1].image, req.end.image)
    assert [f.timestamp for f in seq.frames] == [0.0, 0.25, 0.5, 0.75, 1.0]


def test_frame_counts_the_model_cannot_make_are_resampled(tiny_video):
    from plugins.video.diffusers_keyframes import model_frame_count, resample_indices

    assert model_frame_count(7, 4) == 9 and model_frame_count(25, 4) == 25
    assert list(resample_indices(9, 7)) == [0, 1, 3, 4, 5, 7, 8]
    seq = build(**tiny_video).generate(request(n=7, with_trajectory=False))
    assert len(seq.frames) == 7
    # without a trajectory the placeholders interpolate the keyframes' poses
    assert np.allclose(seq.frames[-1].pose, request().end.pose)


def test_seeds(tiny_video):
    p = build(**tiny_video)
    a, b, c = p.generate(request(seed=1)), p.generate(request(seed=1)), p.generate(request(seed=2))
    assert all(np.array_equal(x.image, y.image) for x, y in zip(a.frames, b.frames, strict=True))
    assert not np.array_equal(a.frames[2].image, c.frames[2].image)


def test_keyframes_from_the_model_when_asked(tiny_video):
    req = request()
    seq = build(**tiny_video, keep_keyframes=False).generate(req)
    assert not np.array_equal(seq.frames[0].image, req.start.image)


def test_bfloat16_with_a_float32_vae(tiny_video):
    import torch

    p = build(**tiny_video, dtype="bfloat16")
    seq = p.generate(request())
    pipe = p._pipe.get()[0]
    assert pipe.transformer.dtype == torch.bfloat16 and pipe.vae.dtype == torch.float32
    assert all(f.image.dtype == np.float32 and np.isfinite(f.image).all() for f in seq.frames)


def test_pipeline_without_a_last_frame_is_refused(tiny_inpaint):
    p = build(model=tiny_inpaint["model"], device="cpu", steps=2)
    with pytest.raises(ConfigError, match="takes no last frame"):
        p.generate(request())


def test_missing_path():
    with pytest.raises(InputError, match=r"video\.model=/nowhere/wan: no such file or folder"):
        build(model="/nowhere/wan")
