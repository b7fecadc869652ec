"""`panofloor.density.source`: `exact` replaces the full map's values by the map of the exact range
on the predicted map's grid (the ceiling of any denoiser); bad settings and homes without ground
truth are one line each."""

import numpy as np
import pytest

from engine.artifacts import Floorplan, Room
from engine.errors import ConfigError, InputError
from engine.testing import samples
from flows.panofloor.artifacts import HomeDepth
from flows.panofloor.density import build_density
from flows.panofloor.exact import beyond_walls_dropped
from plugins.densitymap import RoomformerDensityConfig
from plugins.densitymap.roomformer import RoomformerDensity, gt_on_grid

PARAMS = {"size": 64, "min_range": 0.5, "xy_step": 0.01, "z_step": 0.1, "pad": 0.1,
          "floor_band": 0.1}
MAPPER = RoomformerDensity(RoomformerDensityConfig(**PARAMS))
ROOM = np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]])


def home(**kw) -> HomeDepth:
    exact = np.asarray(samples.panorama(64).depth, np.float32)
    pose = np.asarray(samples.panorama(64).pose)
    # the predicted range: biased and noisy
    noisy = (exact * 1.08 + np.random.default_rng(0).normal(0, 0.05, exact.shape)).astype(np.float32)
    args = dict(ranges=[noisy], poses=[pose], gt_ranges=[exact],
                gt_floorplan=Floorplan([Room(ROOM, 0)]))
    return HomeDepth("h", **{**args, **kw})


def test_exact_source_is_the_exact_range_map_on_the_predicted_grid():
    predicted = build_density(home(), MAPPER, {})
    exact = build_density(home(), MAPPER, {"source": "exact"})
    d = exact.density
    assert d.origin == predicted.density.origin and d.scale == predicted.density.scale
    h = home()
    want = gt_on_grid(h.gt_ranges, h.poses, predicted.density, PARAMS)
    np.testing.assert_array_equal(d.density, want)
    assert not np.allclose(d.density, predicted.density.density, atol=1e-3)  # the values changed
    np.testing.assert_array_equal(exact.below.density, predicted.below.density)  # clutter: predicted
    # dropping what lies beyond the true walls: a room that ends at x = 1 loses the far points
    near = Floorplan([Room(ROOM * [0.75, 1.0] - [0.5, 0.0], 0)])
    cut = build_density(home(gt_floorplan=near), MAPPER, {"source": "exact", "exact_drop_beyond": 0.2})
    ranges = beyond_walls_dropped(near, h.gt_ranges, h.poses, 0.2)
    np.testing.assert_array_equal(cut.density.density, gt_on_grid(ranges, h.poses,
                                                                  predicted.density, PARAMS))
    assert not np.array_equal(cut.density.density, d.density)


def test_exact_source_without_ground_truth_is_one_line_naming_the_home():
    with pytest.raises(InputError) as err:  # that home fails, the batch goes on
        build_density(home(gt_ranges=[]), MAPPER, {"source": "exact"})
    message = str(err.value)
    assert "panofloor.density.source=exact" in message and "h:" in message and "\n" not in message


def test_unknown_source_is_one_config_line_when_the_flow_is_built():
    from tests.panofloor.test_flow import compose
    from engine.runner import build_flow

    with pytest.raises(ConfigError) as err:
        build_flow(compose(["panofloor.density.source=gt"]))
    assert "panofloor.density.source" in str(err.value) and "\n" not in str(err.value)
