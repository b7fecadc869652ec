"""pano_depth `layout` (the real-photo route): a box room rendered by the raycast renderer, the
camera turned off the room's axes; the wall chain must find the walls and the ceiling from the
image, its pose and the camera height alone."""

import numpy as np
import pytest
from shapely.geometry import Polygon

from engine.artifacts import Panorama
from engine.errors import ConfigError, InputError
from engine.geometry import equirect_to_lonlat, yaw_pose
from engine.registry import registry
from engine.testing import samples

LO, HI, CEILING = np.array([-2.0, -1.5]), np.array([2.5, 2.0]), 2.8
CAMERA = np.array([0.3, 0.2, 1.55])
YAW = 0.35  # radians: the room's walls are not along the panorama's axes
WIDTH = 512
SETTINGS = {"width": 512, "columns": 256}


def box_distances(lon: np.ndarray) -> np.ndarray:
    """Horizontal distance from the camera to the box's walls along world-frame longitudes."""
    d = np.stack([np.cos(lon), np.sin(lon)], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tx = np.where(d[:, 0] > 0, (HI[0] - CAMERA[0]) / d[:, 0], (LO[0] - CAMERA[0]) / d[:, 0])
        ty = np.where(d[:, 1] > 0, (HI[1] - CAMERA[1]) / d[:, 1], (LO[1] - CAMERA[1]) / d[:, 1])
    return np.minimum(np.abs(tx), np.abs(ty))


@pytest.fixture(scope="module")
def panorama() -> Panorama:
    scene = samples.plaster_room(LO, HI, CEILING)
    pano = registry().build("renderer", "raycast").render_panorama(scene, WIDTH,
                                                                   yaw_pose(CAMERA, YAW))
    pano.depth = None  # a photograph: no range
    return pano


def test_walls_and_ceiling_from_the_photo(panorama):
    plugin = registry().build("pano_depth", "layout", SETTINGS)
    out = plugin.solve(panorama)
    lon = equirect_to_lonlat(np.arange(WIDTH), 0, WIDTH, WIDTH // 2)[0]
    truth = box_distances(lon + YAW)
    err = np.abs(out["distance"] - truth) / truth
    assert np.mean(err < 0.03) > 0.95, np.percentile(err, [50, 90, 99])
    assert abs(out["rho"] - (CEILING - CAMERA[2]) / CAMERA[2]) < 0.03
    # the walls' normals, world 0 and 90 degrees, lie at -YAW in the panorama's frame
    assert abs(((out["yaw"] + YAW + np.pi / 4) % (np.pi / 2)) - np.pi / 4) < np.radians(1.0)
    # the range is the layout: floor below the wall's foot, the wall, the ceiling above
    rng = out["range"]
    assert rng.shape == panorama.image.shape[:2] and (rng > 0).all()
    assert abs(rng[WIDTH // 4, 0] - out["distance"][0]) < 0.05  # horizon row: the wall
    # the outline is the box in the panorama's frame
    outline = plugin.estimate_with_outline(panorama)[2]
    box = Polygon([LO, [HI[0], LO[1]], HI, [LO[0], HI[1]]])
    c, s = np.cos(YAW), np.sin(YAW)
    world = np.asarray(outline) @ np.array([[c, s], [-s, c]]) + CAMERA[:2]
    found = Polygon(world)
    assert found.intersection(box).area / found.union(box).area > 0.95


def test_without_the_ceiling_boundary_the_floor_alone_still_finds_the_walls(panorama):
    out = registry().build("pano_depth", "layout", {**SETTINGS, "ceiling": False}).solve(panorama)
    lon = equirect_to_lonlat(np.arange(WIDTH), 0, WIDTH, WIDTH // 2)[0]
    truth = box_distances(lon + YAW)
    assert np.mean(np.abs(out["distance"] - truth) / truth < 0.03) > 0.9


def test_home_fusion_keeps_the_walls_and_finds_one_ceiling(panorama):
    """The same photograph twice, solved as one home: the home's ceiling ratio is the room's,
    and what the other view adds (the same evidence at the same places) moves no wall."""
    plugin = registry().build("pano_depth", "layout", SETTINGS)
    outs = plugin.solve_home([panorama, panorama])
    for out in outs:
        assert abs(out["rho"] - (CEILING - CAMERA[2]) / CAMERA[2]) < 0.03
    single = plugin.solve(panorama)
    assert np.median(np.abs(outs[0]["distance"] - single["distance"]) / single["distance"]) < 0.01


@pytest.mark.parametrize("width", [384, 600])
def test_a_width_the_columns_do_not_divide_is_averaged_into_them(width):
    """256 columns of 384 or 600 image columns (a panorama of any width): the walls, the
    ceiling and the labeller's door / window labels come out at the panorama's own size."""
    scene = samples.plaster_room(LO, HI, CEILING)
    pano = registry().build("renderer", "raycast").render_panorama(scene, width,
                                                                   yaw_pose(CAMERA, YAW))
    pano.depth = None
    out = registry().build("pano_depth", "layout", SETTINGS).solve(pano)
    lon = equirect_to_lonlat(np.arange(width), 0, width, width // 2)[0]
    truth = box_distances(lon + YAW)
    assert np.mean(np.abs(out["distance"] - truth) / truth < 0.03) > 0.95
    assert abs(out["rho"] - (CEILING - CAMERA[2]) / CAMERA[2]) < 0.03
    labels = registry().build("pano_semantics", "layout").labels_with_range(pano, out["range"])
    assert labels.shape == (width // 2, width) and labels.dtype == np.uint8


def test_bad_settings_and_poses_are_one_line(panorama):
    with pytest.raises(ConfigError, match="directions"):
        registry().build("pano_depth", "layout", {"directions": 6})
    tilted = Panorama(image=panorama.image, pose=np.eye(4), name="tilted")
    tilted.pose[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    with pytest.raises(InputError, match="gravity-aligned"):
        registry().build("pano_depth", "layout", SETTINGS).estimate(tilted)
    low = Panorama(image=panorama.image, pose=yaw_pose(np.array([0, 0, -1.0]), 0.0), name="low")
    with pytest.raises(InputError, match="above the floor"):
        registry().build("pano_depth", "layout", SETTINGS).estimate(low)
