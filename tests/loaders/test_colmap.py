"""COLMAP loader on models written by pycolmap (binary and text, 4.x and 3.x layouts)."""

import os
import shutil

import numpy as np
import pytest

from engine.errors import InputError
from engine.registry import registry
from plugins.loaders.testing.fixtures import write_colmap


def load(**cfg):
    cls = registry().get("scene_source", "colmap").load_class()
    return cls(cls.Config(**cfg)).load()


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return write_colmap(str(tmp_path_factory.mktemp("colmap")))


@pytest.mark.parametrize("fmt", ["bin", "txt"])
def test_reads_poses_intrinsics_images_points(model, fmt):
    data = load(path=model[fmt])
    frames = data.sequences[0].frames
    assert [f.name for f in frames] == [t["name"] for t in model["frames"]]
    for f, t in zip(frames, model["frames"], strict=True):
        np.testing.assert_allclose(f.pose, t["pose"], atol=1e-9)
        np.testing.assert_allclose(f.camera.K, t["K"], atol=1e-9)
        assert f.image.dtype == np.float32 and f.image.shape == (30, 40, 3)
        assert np.abs(f.image - t["image"]).max() <= 0.5 / 255 + 1e-6
    order = np.lexsort(model["points"].T)
    got = np.lexsort(data.points.points.T)
    np.testing.assert_allclose(data.points.points[got], model["points"][order], atol=1e-9)
    np.testing.assert_allclose(data.points.colors[got], model["colors"][order], atol=1e-6)
    assert data.meta["distorted_cameras"] == [2]  # SIMPLE_RADIAL k = 0.01 is not undistorted
    assert data.meta["num_frames"] == 3 and data.meta["num_rigs"] == 2
    # 4.x writer output: rigs and frames files are there
    assert os.path.isfile(os.path.join(model[fmt], f"frames.{fmt}"))


def test_projection_agrees_with_colmap(model):
    """A world point projects to the same pixel with our K/pose as with pycolmap (minus 0.5)."""
    import pycolmap

    rec = pycolmap.Reconstruction(model["bin"])
    frame = load(path=model["bin"]).sequences[0].frames[0]
    im = rec.images[1]
    X = np.array([0.2, -0.1, 0.9])
    uv_colmap = np.asarray(rec.cameras[im.camera_id].img_from_cam(
        (im.cam_from_world() * X).reshape(1, 3)))[0]
    p = np.linalg.inv(frame.pose) @ np.append(X, 1)
    uv = (frame.camera.K @ p[:3])[:2] / p[2]
    np.testing.assert_allclose(uv, uv_colmap - 0.5, atol=1e-9)


def test_reads_a_3x_model_without_rigs_and_frames(model, tmp_path):
    old = tmp_path / "sparse" / "0"
    shutil.copytree(model["txt"], old)
    (old / "rigs.txt").unlink()
    (old / "frames.txt").unlink()
    data = load(path=str(old), images_dir=os.path.join(os.path.dirname(model["bin"]), "..",
                                                        "images"))
    np.testing.assert_allclose(data.sequences[0].frames[2].pose, model["frames"][2]["pose"],
                               atol=1e-9)


def test_partial_or_malformed_models_name_the_file(model, tmp_path):
    part = tmp_path / "part"
    shutil.copytree(model["bin"], part)
    (part / "points3D.bin").unlink()
    with pytest.raises(InputError, match=r"lacks points3D\.bin"):
        load(path=str(part))
    (part / "images.bin").unlink()
    (part / "cameras.bin").unlink()
    with pytest.raises(InputError, match="holds no COLMAP model"):
        load(path=str(part))
    half = tmp_path / "half"
    shutil.copytree(model["bin"], half)
    (half / "frames.bin").unlink()
    with pytest.raises(InputError, match=r"has rigs\.bin but no frames\.bin"):
        load(path=str(half))
    bad = tmp_path / "bad"
    shutil.copytree(model["txt"], bad)
    (bad / "cameras.txt").write_text("1 PINHOLE 40 30 36\n")  # too few parameters
    with pytest.raises(InputError, match=r"malformed model file .*cameras\.txt"):
        load(path=str(bad))
    with pytest.raises(InputError, match="does not exist"):
        load(path=str(tmp_path / "nowhere"))


def test_missing_image_is_named(model, tmp_path):
    root = tmp_path / "proj"
    shutil.copytree(os.path.dirname(os.path.dirname(model["bin"])), root)
    (root / "images" / "view_01.png").unlink()
    with pytest.raises(InputError, match=r"missing file '.*view_01\.png'"):
        load(path=str(root / "sparse" / "0"))
