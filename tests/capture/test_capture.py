"""Capture -> scene (stage `capture`, plugin `fusion`): every capture format of the known box
room (plugins.loaders.testing.room_captures) comes back as a mesh in Doorway's world."""

import numpy as np
import pytest

from engine.artifacts import SEM, SceneData
from engine.errors import ConfigError, InputError
from engine.registry import registry
from plugins.capture.fusion import FusionCapture
from plugins.loaders.testing import room_captures as rc


def _load(fmt, root, **over):
    truth = rc.WRITERS[fmt](str(root / fmt))
    spec = registry().specs["scene_source"][rc.SOURCE_OF[fmt]]
    cls = spec.load_class()
    return cls(cls.Config(**{**truth["config"], **over})).load(), truth


def _build(data, **over):
    return FusionCapture(FusionCapture.Config(voxel_size=0.03, **over)).build(data)


def _check_room(out, truth, floor_tol=0.02, wall_tol=0.03):
    """Floor at z = 0 within floor_tol, walls within wall_tol of the truth mapped through the
    estimated alignment (which must be a turn about z by a multiple of 90 deg + a shift)."""
    A = np.asarray(out.meta["capture"]["T_world_capture"])
    M = A @ truth["T_capture_room"]
    s = np.cbrt(np.linalg.det(M[:3, :3]))
    R = M[:3, :3] / s
    assert abs(s - 1) < 0.01, f"scale {s}"
    assert abs(R[2, 2] - 1) < 1e-3, f"up off by {np.degrees(np.arccos(min(1, R[2, 2]))):.2f} deg"
    yaw = np.degrees(np.arctan2(R[1, 0], R[0, 0]))
    assert abs((yaw + 45) % 90 - 45) < 0.5, f"walls not on the axes: yaw {yaw:.2f} deg"
    assert abs(M[2, 3]) < floor_tol, f"truth floor lands at z = {M[2, 3]:.3f}"
    mesh = out.scene.mesh
    v = mesh.vertices[mesh.faces].mean(axis=1)
    floor = mesh.face_semantic == SEM["floor"]
    assert floor.sum() > 100
    assert np.percentile(np.abs(v[floor, 2]), 95) < floor_tol
    walls = mesh.face_semantic == SEM["wall"]
    lo, hi = np.asarray(truth["room"]["lo"]), np.asarray(truth["room"]["hi"])
    # truth wall planes in the world: x = lo/hi, y = lo/hi of the room, moved by M
    corners = np.array([[x, y, 0.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])]) @ M[:3, :3].T + M[:3, 3]
    xs, ys = np.unique(np.round(corners[:, 0], 4)), np.unique(np.round(corners[:, 1], 4))
    d = np.minimum(np.abs(v[walls, 0:1] - xs[None]).min(1), np.abs(v[walls, 1:2] - ys[None]).min(1))
    tab = np.asarray(truth["table"]["hi"])[2] + 0.05  # the table's sides are walls too
    d = d[v[walls, 2] > tab]
    assert len(d) > 100
    assert np.percentile(d, 95) < wall_tol, f"walls off by {np.percentile(d, 95):.3f} m"


@pytest.mark.parametrize("fmt", ["tum", "redwood", "scannet", "nerfstudio", "colmap"])
def test_rgbd_captures_become_the_known_room(fmt, tmp_path):
    data, truth = _load(fmt, tmp_path)
    over = {"camera_height": truth["config"].get("camera_height", 1.45)} if fmt == "colmap" else {}
    out = _build(data, **over)
    _check_room(out, truth)
    # frames move with the scene: a fused frame's centre sits at the camera height
    f = out.sequences[0].frames[0]
    assert abs(f.pose[2, 3] - 1.45) < 0.02
    assert abs(np.linalg.det(f.pose[:3, :3]) - 1) < 1e-6


def test_mesh_file_y_up_is_aligned_with_up_y(tmp_path):
    data, truth = _load("mesh", tmp_path)
    out = _build(data, up="y")
    _check_room(out, truth, floor_tol=0.005, wall_tol=0.005)


def test_colmap_without_scale_says_how_to_give_one(tmp_path):
    data, _ = _load("colmap", tmp_path)
    with pytest.raises(ConfigError, match="camera_height"):
        _build(data)


def test_colmap_without_dense_depth_names_both_ways_forward(tmp_path):
    data, _ = _load("colmap", tmp_path, depth_maps=None)
    with pytest.raises(InputError, match="patch_match_stereo.*monocular depth"):
        _build(data)


def test_no_floor_is_refused(tmp_path):
    data, _ = _load("redwood", tmp_path)
    # keep only what lies above the floor: every depth pixel that sees the floor is dropped
    for f in data.sequences[0].frames:
        v, u = np.mgrid[0:f.depth.shape[0], 0:f.depth.shape[1]]
        K = f.camera.K
        ray = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1)
        p = (ray * f.depth[..., None]) @ f.pose[:3, :3].T + f.pose[:3, 3]
        M = np.linalg.inv(rc.capture_transform())
        z = p @ M[2, :3] + M[2, 3]
        f.depth[z < 0.3] = 0
    with pytest.raises(InputError, match="no floor found"):
        _build(data)


def test_generated_scenes_pass_unchanged():
    from engine.testing import samples

    data = SceneData(name="gen", scene=samples.box_room_scene())
    assert _build(data) is data


def test_rgbd_loader_layouts_agree(tmp_path):
    """The three RGB-D layouts of the same frames load the same poses, depth and intrinsics."""
    loaded = {f: _load(f, tmp_path)[0].sequences[0].frames for f in ("tum", "redwood", "scannet")}
    ref = loaded["redwood"]
    for fmt in ("tum", "scannet"):
        frames = loaded[fmt]
        assert len(frames) == len(ref)
        for a, b in zip(frames, ref, strict=True):
            assert np.allclose(a.pose, b.pose, atol=1e-5)
            assert np.allclose(a.camera.K, b.camera.K)
            assert np.abs(a.depth - b.depth).max() < 1.1e-3  # mm vs 1/5000 m quantisation
            assert a.image.shape == b.image.shape


def test_decimated_room_keeps_its_floor_and_walls(tmp_path):
    data, truth = _load("redwood", tmp_path)
    full = _build(data)
    out = _build(data, max_faces=8000)
    assert len(out.scene.mesh.faces) <= 8000 < len(full.scene.mesh.faces)
    assert out.scene.mesh.vertex_colors is not None
    _check_room(out, truth)
