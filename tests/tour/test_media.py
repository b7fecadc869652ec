"""MCOP stereo geometry, video frames and H.264 encoding, bicubic upsampling, the tour export."""

import io
import json
import math
import os

import av
import cv2
import numpy as np
import pytest

from engine import geometry
from engine.artifacts import CameraPath, GraphArc, Panorama
from engine.errors import InputError
from engine.testing import samples
from flows.panofloor.stereo import mcop_pair, mcop_views
from flows.panofloor.videos import encode_mp4, frame_positions
from plugins.export.tour import TourExporter
from plugins.upsample.bicubic import Bicubic
from plugins.viewsynth.forward_warp import ForwardWarp


def test_mcop_slices_cover_both_eyes():
    n, dtheta = mcop_views(56.0, 0.10, 0.065)
    assert dtheta == pytest.approx(math.atan2(0.0325, 0.10)) and math.degrees(dtheta) == pytest.approx(18.0, abs=0.1)
    assert n == 19  # the smallest n with 2 dtheta + 360/n <= 56 deg (dtheta is 18.004 deg)


def test_left_eye_sees_from_the_left():
    """The image encodes each wall point's world y; looking along +x (longitude 0) the left eye
    sits at +y (z up, counter-clockwise longitude), so its centre column shows larger y."""
    p = samples.panorama(256)  # 0.7 deg pixels: 2.5 cm on the wall, finer than the eye offset
    pts, idx = geometry.backproject_equirect(p.depth, p.pose)
    img = np.zeros((p.depth.size, 3), np.float32)
    img[idx, 0] = np.clip((pts[:, 1] + 2.0) / 4.0, 0, 1)
    src = Panorama(img.reshape(p.image.shape), p.pose, depth=p.depth)
    left, right = mcop_pair(src, ForwardWarp())
    h, w = p.depth.shape
    col = w // 2  # longitude ~0 (pi / w): the wall x = +2 at y ~ 2 pi / w
    y_left = left[h // 2, col, 0] * 4 - 2 - 2 * np.pi / w
    y_right = right[h // 2, col, 0] * 4 - 2 - 2 * np.pi / w
    expected = 0.10 * math.sin(2 * math.pi / 19)  # the view nearest +dtheta is phi = 18.9 deg
    assert y_left == pytest.approx(expected, abs=0.02) and y_right == pytest.approx(-expected, abs=0.02)


def test_frames_are_evenly_timed_and_end_at_the_nodes():
    poses = [geometry.yaw_pose(np.array([x, 0.0, 1.5])) for x in np.linspace(0, 3, 31)]

    pos, frac = frame_positions(CameraPath(poses), fps=30, speed=1.5)
    assert len(pos) == 61 and frac[0] == 0 and frac[-1] == 1
    np.testing.assert_allclose(pos[0], [0, 0, 1.5]) and np.testing.assert_allclose(pos[-1], [3, 0, 1.5])
    np.testing.assert_allclose(np.diff(pos[:, 0]), 0.05, atol=1e-9)
    # a trimmed stretch (a jump) takes no time
    cut = poses[:10] + poses[20:]
    pos, _ = frame_positions(CameraPath(cut), fps=30, speed=1.5)
    assert len(pos) == 39  # 0.9 m + 1.0 m travelled at 1.5 m/s, 30 fps, plus the first frame


def test_h264_round_trip_with_pyav():
    frames = [np.full((32, 64, 3), k / 10, np.float32) for k in range(10)]
    data = encode_mp4(frames, 30)

    with av.open(io.BytesIO(data.tobytes())) as c:
        s = c.streams.video[0]
        assert s.codec_context.name == "h264" and (s.width, s.height) == (64, 32)
        decoded = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    assert len(decoded) == 10
    assert abs(decoded[5].mean() / 255 - 0.5) < 0.03


def test_bicubic_is_seam_aware():
    u = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    img = np.repeat((0.5 + 0.4 * np.sin(u))[None, :, None], 32, axis=0).repeat(3, axis=2).astype(np.float32)
    up = Bicubic()
    a = up.upsample(np.roll(img, 5, axis=1), 2)
    b = np.roll(up.upsample(img, 2), 10, axis=1)
    np.testing.assert_allclose(a, b, atol=1e-5)
    assert up.upsample(img, 2).shape == (64, 128, 3)
    with pytest.raises(InputError, match="factor"):
        up.upsample(img, 0)


def test_tour_export_writes_the_schema_and_copies_media(tmp_path):
    g = samples.nav_graph()
    g.arcs = [GraphArc(0, 1, 0, np.array([[1.5, 1.5, 1.6], [3.0, 1.5, 1.6], [4.5, 1.5, 1.6]]))]
    src = tmp_path / "media"
    src.mkdir()
    for name in ("s0.jpg", "m0.jpg", "v.mp4"):
        (src / name).write_bytes(b"x")
    media = {"node/0/stereo": str(src / "s0.jpg"), "node/0/mono": str(src / "m0.jpg"),
             "arc/0_1/video": str(src / "v.mp4"), "arc/0_1/duration_s": "2.5"}
    out = TourExporter().export(g, media, str(tmp_path / "out"))
    doc = json.load(open(tmp_path / "out" / "tour" / "tour.json"))
    assert doc["version"] == 1 and doc["start"] == 0 and doc["unreachable"] == []
    assert set(doc) >= {"version", "floorplan", "nodes", "arcs", "start", "unreachable"}
    assert doc["nodes"][0] == {**doc["nodes"][0], "id": 0, "room": 0, "position": [1.5, 1.5, 1.6],
                               "stereo": "panos/node_0_stereo.jpg", "mono": "panos/node_0.jpg"}
    assert doc["nodes"][1]["stereo"] == ""  # no media: listed, file name empty
    arc = doc["arcs"][0]
    assert (arc["source"], arc["target"], arc["door"], arc["video"], arc["duration_s"]) == \
        (0, 1, 0, "videos/arc_0_1.mp4", 2.5)
    assert arc["path"][1] == [3.0, 1.5, 1.6]
    assert doc["floorplan"]["openings"][0]["kind"] == "door" and doc["floorplan"]["openings"][0]["rooms"] == [0, 1]
    assert doc["floorplan"]["rooms"][1]["polygon"][0] == [3.0, 0.0]
    for rel in out.files:
        assert os.path.exists(tmp_path / "out" / rel)
    with pytest.raises(InputError, match="missing file"):
        TourExporter().export(g, {"node/0/mono": str(src / "nope.jpg")}, str(tmp_path / "out2"))


def test_the_mono_panorama_is_the_photo_turned_world_aligned():
    from flows.panofloor.stereo import world_aligned

    rng = np.random.default_rng(3)
    small = rng.random((16, 32, 3)).astype(np.float32)
    img = np.clip(cv2.resize(small, (128, 64), interpolation=cv2.INTER_CUBIC), 0, 1)
    quarter = world_aligned(img, geometry.yaw_pose(np.zeros(3), np.pi / 2))
    # the photo's column of longitude 0 looks along world +90 deg: it moves a quarter turn right
    np.testing.assert_allclose(quarter, np.roll(img, 32, axis=1), atol=1e-6)
    yaw = 0.7
    flat = world_aligned(img, geometry.yaw_pose(np.zeros(3), yaw))
    tilt = 1e-4  # off the yaw-only path: the general resampling along the rotation
    T = geometry.yaw_pose(np.zeros(3), yaw)
    T[:3, :3] = T[:3, :3] @ np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    np.testing.assert_allclose(world_aligned(img, T)[4:-4], flat[4:-4], atol=0.03)
