"""Density maps pinned exactly: `plugins.densitymap.roomformer.density_maps` against a plain reference
(float64 points, np.unique voxels, np.add.at counts) on box rooms whose range is closed-form, plus
the invariances its blockwise, threaded passes must keep (panorama order, block size, horizon)."""

import numpy as np
import pytest

from engine import geometry
from plugins.densitymap import roomformer as D
from plugins.densitymap import voxels as V

ROOM_LO, ROOM_HI = np.array([0.0, 0.0, 0.0]), np.array([6.0, 4.0, 2.5])


def box_range(height: int, pose: np.ndarray, lo=ROOM_LO, hi=ROOM_HI) -> np.ndarray:
    """Range panorama (height x 2 height) of the inside of the box [lo, hi] seen from `pose`."""
    d = geometry.equirect_rays(2 * height, height).reshape(-1, 3) @ pose[:3, :3].T
    c = pose[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        exit_t = np.where(d > 0, (hi - c) / d, np.where(d < 0, (lo - c) / d, np.inf))
    return exit_t.min(1).reshape(height, 2 * height).astype(np.float32)


def world_points(range_map: np.ndarray, pose: np.ndarray, min_range: float):
    """float64 world points of the pixels with range > min_range, and whether each lies below
    the horizon (rows from height // 2 on)."""
    h, w = range_map.shape
    r = range_map.reshape(-1).astype(np.float64)
    keep = r > min_range
    rays = geometry.equirect_rays(w, h).reshape(-1, 3)[keep]
    pts = (rays * r[keep, None]) @ pose[:3, :3].T + pose[:3, 3]
    return pts, np.flatnonzero(keep) >= (h // 2) * w


def away_from_ties(range_map, pose, steps=(0.01, 0.01, 0.1), margin=0.02, min_range=0.5):
    """The range with every pixel whose voxel coordinate lies within `margin` voxels of a rounding
    tie set to 0, so float32 (the code) and float64 (the reference) snap every point alike."""
    out = range_map.copy().reshape(-1)
    h, w = range_map.shape
    r = out.astype(np.float64)
    pts = (geometry.equirect_rays(w, h).reshape(-1, 3) * r[:, None]) @ pose[:3, :3].T + pose[:3, 3]
    frac = np.abs(np.mod(pts / np.array(steps), 1.0) - 0.5)
    out[(frac < margin).any(1) & (r > min_range)] = 0.0
    return out.reshape(h, w)


def reference_maps(ranges, poses, size=256, min_range=0.5, xy_step=0.01, z_step=0.1, pad=0.1,
                   floor_band=0.1):
    """The documented preprocessing written plainly (RoomFormer/HEAT: snap, deduplicate, pad the
    bounds 10 % per axis, round to pixels, count; below the horizon: distinct height bins above
    the floor band). Returns (full, below, origin, scale)."""
    parts = [world_points(r, p, min_range) for r, p in zip(ranges, poses, strict=True)]
    pts = np.concatenate([p for p, _ in parts])
    is_below = np.concatenate([b for _, b in parts])
    vox = np.rint(pts / np.array([xy_step, xy_step, z_step])).astype(np.int64)
    vlo, vhi = vox[:, :2].min(0) * xy_step, vox[:, :2].max(0) * xy_step
    blo, bhi = vlo - pad * (vhi - vlo), vhi + pad * (vhi - vlo)

    def pixels(v):  # (col, row) of voxels
        return np.clip(np.rint((v[:, :2] * xy_step - blo) / (bhi - blo) * size), 0, size - 1).astype(int)

    counts = np.zeros((size, size))
    uniq = np.unique(vox, axis=0)
    px = pixels(uniq)
    np.add.at(counts, (px[:, 1], px[:, 0]), 1)
    below_vox = vox[is_below]
    z = below_vox[:, 2]
    floor = z.min() + int(np.argmax(np.bincount(z - z.min())))
    high = below_vox[z > floor + int(round(floor_band / z_step))]
    occupancy = np.zeros((size, size))
    if len(high):
        px = pixels(high)
        pairs = np.unique(np.stack([px[:, 1], px[:, 0], high[:, 2]], 1), axis=0)
        np.add.at(occupancy, (pairs[:, 0], pairs[:, 1]), 1)
    full = (counts / counts.max()).astype(np.float32)
    below = (occupancy / max(occupancy.max(), 1.0)).astype(np.float32)
    return full, below, blo.tolist(), ((bhi - blo) / size).tolist()


def tilted(pose: np.ndarray, angle: float) -> np.ndarray:
    """The pose rolled about its x axis (no zero rotation terms left)."""
    out = pose.copy()
    c, s = np.cos(angle), np.sin(angle)
    out[:3, :3] = out[:3, :3] @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return out


@pytest.fixture(scope="module")
def noisy_room():
    """Two panoramas of the box room (one tilted, odd height), with range noise and holes."""
    rng = np.random.default_rng(7)
    poses = [geometry.yaw_pose(np.array([2.2, 1.7, 1.5]), 0.4),
             tilted(geometry.yaw_pose(np.array([4.1, 2.6, 1.4]), 2.0), 0.05)]
    ranges = []
    for height, pose in zip((64, 47), poses, strict=True):
        r = box_range(height, pose)
        r = r * (1 + 0.01 * rng.standard_normal(r.shape)).astype(np.float32)
        r[rng.random(r.shape) < 0.1] = 0.0
        ranges.append(away_from_ties(r, pose))
    return ranges, poses


def assert_same(maps, ref):
    full, below = maps
    np.testing.assert_array_equal(full.density, ref[0])
    np.testing.assert_array_equal(below.density, ref[1])
    assert full.origin == ref[2] and below.origin == ref[2]
    assert full.scale == ref[3] and below.scale == ref[3]


@pytest.mark.parametrize("flags", [True, False], ids=["voxel-flags", "sorted-keys"])
@pytest.mark.parametrize("chunk", [None, 777], ids=["default-blocks", "odd-blocks"])
def test_maps_equal_the_plain_reference(noisy_room, monkeypatch, flags, chunk):
    ranges, poses = noisy_room
    if not flags:
        monkeypatch.setattr(D, "MAX_BITMAP_CELLS", 0)
        monkeypatch.setattr(V, "MAX_BITMAP_CELLS", 0)
    if chunk:
        monkeypatch.setattr(V, "CHUNK", chunk)
    ref = reference_maps(ranges, poses)
    assert ref[0].max() == 1.0 and (ref[1] > 0).sum() > 50  # both maps have content
    assert_same(D.density_maps(ranges, poses), ref)


@pytest.mark.parametrize("floor_band", [0.3, -0.5], ids=["wide-band", "band-below-floor"])
def test_other_settings_equal_the_reference_too(noisy_room, floor_band):
    ranges, poses = noisy_room
    kw = {"size": 96, "min_range": 1.0, "xy_step": 0.02, "z_step": 0.05, "pad": 0.05,
          "floor_band": floor_band}
    ranges = [away_from_ties(r, p, steps=(0.02, 0.02, 0.05)) for r, p in zip(ranges, poses, strict=True)]
    assert_same(D.density_maps(ranges, poses, **kw), reference_maps(ranges, poses, **kw))


def test_panorama_order_does_not_matter(noisy_room):
    ranges, poses = noisy_room
    third = geometry.yaw_pose(np.array([1.0, 3.0, 1.6]), -1.0)
    ranges, poses = ranges + [box_range(32, third)], poses + [third]
    first = D.density_maps(ranges, poses)
    for order in ([2, 0, 1], [1, 2, 0]):
        again = D.density_maps([ranges[i] for i in order], [poses[i] for i in order])
        for a, b in zip(first, again, strict=True):
            np.testing.assert_array_equal(a.density, b.density)
            assert a.origin == b.origin and a.scale == b.scale


def test_box_room_seen_from_its_centre_has_its_walls_where_the_rounding_rule_puts_them():
    pose = geometry.yaw_pose(np.array([3.0, 2.0, 1.5]))
    full, below = D.density_maps([box_range(256, pose)], [pose])
    # points span x in [0, 6], y in [0, 4]: bounds padded 10 % per axis, so the walls x = 0 and
    # x = 6 land on columns round(0.1 / 1.2 * 256) = 21 and round(1.1 / 1.2 * 256) = 235, and
    # y = 0 and y = 4 on the same rows
    np.testing.assert_allclose(full.origin, [-0.6, -0.4], atol=0.011)
    np.testing.assert_allclose(np.array(full.scale) * 256, [7.2, 4.8], atol=0.03)
    walls = [21, 235]
    inner = slice(walls[0] + 3, walls[1] - 2)
    # a wall pixel stacks a column of 26 height voxels, a floor pixel only floor and ceiling
    assert sorted(np.argsort(full.density[inner].sum(0))[-2:]) == walls
    assert sorted(np.argsort(full.density[:, inner].sum(1))[-2:]) == walls
    # below the horizon every wall pixel occupies the same bins (from the floor band up to the
    # camera height), the open floor none
    on_wall = np.zeros((256, 256), bool)
    on_wall[walls, walls[0]:walls[1] + 1] = on_wall[walls[0]:walls[1] + 1, walls] = True
    assert set(np.unique(below.density)) == {0.0, 1.0}
    assert not below.density[~on_wall].any()
    assert below.density[on_wall].mean() > 0.5


def test_the_below_horizon_map_only_holds_points_below_the_horizon():
    pose = geometry.yaw_pose(np.array([2.5, 1.5, 1.5]), 0.3)
    r = box_range(128, pose)
    half = r.shape[0] // 2
    upper_only, lower_only = r.copy(), r.copy()
    upper_only[half:] = 0.0
    lower_only[:half] = 0.0
    full, below = D.density_maps([r], [pose])
    up_full, up_below = D.density_maps([upper_only], [pose])
    low_full, low_below = D.density_maps([lower_only], [pose])
    assert up_full.density.max() == 1.0 and not up_below.density.any()
    # the walls reach both halves, so dropping the upper half keeps the grid and the below map
    assert low_full.origin == full.origin and low_full.scale == full.scale
    np.testing.assert_array_equal(low_below.density, below.density)
    assert below.density.any()
