"""nerfstudio transforms.json loader on a written fixture."""

import json
import shutil

import numpy as np
import pytest

from engine.errors import InputError
from engine.registry import registry
from plugins.loaders.testing.fixtures import write_nerfstudio


def load(**cfg):
    cls = registry().get("scene_source", "nerfstudio").load_class()
    return cls(cls.Config(**cfg)).load()


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_nerfstudio(str(tmp_path_factory.mktemp("ns")))


def test_poses_become_opencv_and_intrinsics_per_frame(dataset):
    data = load(path=dataset["path"])
    train, test = data.sequences
    assert test.name == "test" and len(train.frames) == 3 and len(test.frames) == 1
    for f, t in zip(train.frames + test.frames, dataset["frames"], strict=True):
        np.testing.assert_allclose(f.pose, t["pose"], atol=1e-12)
        np.testing.assert_allclose(f.camera.K, t["K"], atol=1e-12)
        np.testing.assert_allclose(f.depth, t["depth"], atol=1e-6)
        assert f.depth[0, 0] == 0.0  # invalid stays invalid
    # OpenCV camera looks along +z towards the orbit's centre
    f = train.frames[0]
    forward = f.pose[:3, 2]
    to_centre = np.array([0, 0, 0.8]) - f.pose[:3, 3]
    assert forward @ to_centre / np.linalg.norm(to_centre) > 0.999
    np.testing.assert_allclose(data.meta["applied_transform"], dataset["applied_transform"])


def test_undo_applied_transform(dataset):
    data = load(path=dataset["path"], undo_applied_transform=True, include_test_frames=False)
    A = dataset["applied_transform"]
    frames = data.sequences[0].frames
    assert len(frames) == 3  # the train frames; the test frame is left out
    for f, t in zip(frames, dataset["frames"][:3], strict=True):
        np.testing.assert_allclose(A @ f.pose, t["pose"], atol=1e-12)


def test_bad_files_are_named(dataset, tmp_path):
    with pytest.raises(InputError, match=r"missing file '.*transforms\.json'"):
        load(path=str(tmp_path))
    (tmp_path / "transforms.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load(path=str(tmp_path))
    copy = tmp_path / "copy"
    shutil.copytree(dataset["path"], copy)
    doc = json.load(open(copy / "transforms.json"))
    doc["frames"][1]["file_path"] = "images/nope.png"
    (copy / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"frames\[1\]: missing file '.*nope\.png'"):
        load(path=str(copy))
    (copy / "depth" / "frame_00000.png").unlink()
    with pytest.raises(InputError, match=r"frames\[0\]: missing file '.*depth/frame_00000\.png'"):
        load(path=str(copy))
    doc["frames"] = [{"file_path": "x.png"}]
    (copy / "transforms.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="needs 'file_path' and 'transform_matrix'"):
        load(path=str(copy))


def _smooth(h, w):
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    img = np.stack([0.5 + 0.4 * np.sin(u / 5.0), 0.5 + 0.4 * np.cos(v / 6.0),
                    0.5 + 0.3 * np.sin((u + v) / 9.0)], axis=-1)
    return img.astype(np.float32)


@pytest.mark.parametrize("model", ["OPENCV_FISHEYE", "OPENCV"])
def test_undistort_recovers_the_pinhole_image(tmp_path, model):
    """Distort a known pinhole image with OpenCV's model, write it as a nerfstudio frame, and
    check `undistort` brings it back (centre region; two bilinear resamplings)."""
    import cv2

    from plugins.loaders.files import write_rgb

    h, w = 60, 80
    K = np.array([[50.0, 0, 39.5], [0, 50.0, 29.5], [0, 0, 1]])
    truth = _smooth(h, w)
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    pts = np.stack([u.ravel(), v.ravel()], axis=-1)[:, None, :]
    if model == "OPENCV_FISHEYE":
        coeffs = {"k1": 0.12, "k2": -0.03, "k3": 0.0, "k4": 0.0}
        D = np.array([0.12, -0.03, 0.0, 0.0])
        und = cv2.fisheye.undistortPoints(pts, K, D, P=K)
    else:
        coeffs = {"k1": -0.2, "k2": 0.05, "p1": 0.001, "p2": -0.001}
        D = np.array([-0.2, 0.05, 0.001, -0.001, 0.0])
        und = cv2.undistortPoints(pts, K, D, P=K)
    maps = und.reshape(h, w, 2).astype(np.float32)
    distorted = cv2.remap(truth, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR)
    write_rgb(str(tmp_path / "img.png"), distorted)
    doc = {"camera_model": model, "fl_x": 50.0, "fl_y": 50.0, "cx": 40.0, "cy": 30.0, "w": w,
           "h": h, **coeffs,
           "frames": [{"file_path": "img.png", "transform_matrix": np.eye(4).tolist()}]}
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    plain = load(path=str(tmp_path))
    fixed = load(path=str(tmp_path), undistort=True)
    assert plain.meta["distorted_frames"] == 1 and fixed.meta["distorted_frames"] == 0
    inner = (slice(6, 54), slice(8, 72))  # away from the border, where the samples leave the image
    err_fixed = np.abs(fixed.sequences[0].frames[0].image - truth)[inner].mean()
    err_plain = np.abs(plain.sequences[0].frames[0].image - truth)[inner].mean()
    assert err_fixed < 0.01 and err_fixed < err_plain / 4
