"""The `ldm` denoiser plugin: grid untouched, seeded, weights loading and its error lines."""

import os

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from engine.artifacts import DensityMap  # noqa: E402
from engine.errors import InputError  # noqa: E402
from engine.registry import registry  # noqa: E402


def make(**cfg):
    cls = registry().get("denoiser", "ldm").load_class()
    return cls(cls.Config(**cfg))


def room_map(size=64, name="home"):
    d = np.zeros((size, size), np.float32)
    d[8:-8, 8:-8] = 0.1                      # floor
    d[8, 8:-8] = d[-9, 8:-8] = 1.0           # walls
    d[8:-8, 8] = d[8:-8, -9] = 1.0
    d[20:24, 30:34] = 0.6                    # speckle
    return DensityMap(d, origin=[-1.5, 2.0], scale=[0.04, 0.05], name=name)


def test_denoiser_keeps_shape_grid_and_range(tiny_weights):
    dm = room_map()
    out = make(weights=tiny_weights, steps=3).denoise(dm)
    assert out.density.shape == dm.density.shape and out.density.dtype == np.float32
    assert out.origin == dm.origin and out.scale == dm.scale and out.name == dm.name
    assert float(out.density.max()) == pytest.approx(1.0) and float(out.density.min()) >= 0.0
    assert np.array_equal(dm.density, room_map().density)  # input untouched


def test_empty_input_pixels_stay_empty_unless_confidently_filled(tiny_weights):
    dm = room_map()
    empty = dm.density == 0
    free = make(weights=tiny_weights, steps=2, fill_above=0.0, zero_below=0.0).denoise(dm).density
    assert (free[empty] > 0).any()  # the sigmoid background is never exactly 0
    out = make(weights=tiny_weights, steps=2, fill_above=0.5).denoise(dm).density
    kept = out[empty]
    assert ((kept == 0) | (kept >= 0.5)).all()


def test_maps_not_a_multiple_of_32_are_padded_and_cropped_back(tiny_weights):
    d = np.random.default_rng(0).random((70, 50)).astype(np.float32)
    out = make(weights=tiny_weights, steps=2).denoise(DensityMap(d, [0.0, 0.0], [0.1, 0.1]))
    assert out.density.shape == (70, 50)


def test_same_seed_same_map_other_seed_other_map(tiny_weights):
    dm = room_map()
    a = make(weights=tiny_weights, steps=4, seed=3).denoise(dm).density
    b = make(weights=tiny_weights, steps=4, seed=3).denoise(dm).density
    c = make(weights=tiny_weights, steps=4, seed=4).denoise(dm).density
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_residual_output_with_zero_correction_returns_the_input(tiny_weights):
    from plugins.density import ldm, ldm_nets

    ae, unet, _, _ = ldm.load_models(tiny_weights)
    with torch.no_grad():  # a UNet that predicts no difference: the residual map is the input
        unet.out.weight.zero_()
        unet.out.bias.zero_()
    path = tiny_weights.replace(".pt", "_zero.pt")
    ldm.save_weights(path, ae, unet, ldm_nets.NoiseSchedule(50), (1.0, 1.0), {})
    dm = room_map()
    out = make(weights=path, steps=2, output="residual", zero_below=0.0).denoise(dm)
    assert np.allclose(out.density, dm.density, atol=1e-5)


def test_strength_scales_the_correction_between_the_input_and_the_full_map(tiny_weights):
    dm = room_map()
    for output in ("residual", "decoded"):
        kw = dict(weights=tiny_weights, steps=2, output=output, zero_below=0.0, fill_above=0.0)
        full = make(**kw).denoise(dm).density
        none = make(strength=0.0, **kw).denoise(dm).density
        half = make(strength=0.5, **kw).denoise(dm).density
        np.testing.assert_allclose(none, dm.density, atol=1e-5)  # the input (its peak is 1)
        assert not np.allclose(full, dm.density, atol=1e-3)
        # half-way between them, up to the final normalisation to the peak
        mid = 0.5 * (dm.density + full * (half.max() / max(full.max(), 1e-9)))
        assert np.abs(half - mid).mean() < np.abs(half - full).mean()
        assert np.abs(half - mid).mean() < np.abs(half - dm.density).mean()


def test_correction_remove_only_lowers_and_add_only_raises_pixels(tiny_weights):
    dm = room_map()
    seen = dm.density > 0
    for output in ("residual", "decoded"):
        kw = dict(weights=tiny_weights, steps=2, output=output, zero_below=0.0, fill_above=0.0)
        # out = (d_in + c') / peak: the ratio to the input is 1 / peak wherever c' is 0, lower
        # where `remove` took density away, higher where `add` put some
        ratio = {k: make(correction=k, **kw).denoise(dm).density[seen] / dm.density[seen]
                 for k in ("remove", "add")}
        lowered = ratio["remove"] < ratio["remove"].max() - 1e-4
        raised = ratio["add"] > ratio["add"].min() + 1e-4
        assert lowered.any() and raised.any()  # the tiny model corrects both ways
        assert not (lowered & raised).any()  # a pixel's correction has one sign


@pytest.mark.parametrize("bad", [{"strength": -0.5}, {"strength": 1.5}, {"strength": float("nan")},
                                 {"output": "foo"}, {"correction": "fill"}])
def test_bad_settings_are_one_config_line_when_the_plugin_is_built(tiny_weights, bad):
    from engine.errors import ConfigError

    with pytest.raises(ConfigError) as err:  # before any map is denoised
        make(weights=tiny_weights, **bad)
    key = next(iter(bad))
    assert f"denoiser.{key}" in str(err.value) and "\n" not in str(err.value)


def test_missing_weights_is_one_line_naming_the_trainer(tmp_path):
    with pytest.raises(InputError) as err:
        make(weights=str(tmp_path / "nope.pt")).denoise(room_map())
    msg = str(err.value)
    assert "\n" not in msg and "nope.pt" in msg and "doorway train density" in msg


def test_corrupt_weights_is_one_line_naming_the_trainer(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(InputError) as err:
        make(weights=str(bad)).denoise(room_map())
    assert "\n" not in str(err.value) and "doorway train density" in str(err.value)


def test_empty_map_is_an_input_error(tiny_weights):
    with pytest.raises(InputError, match="empty"):
        make(weights=tiny_weights).denoise(DensityMap(np.zeros((32, 32), np.float32), [0, 0], [1, 1]))


def test_committed_weights_load_and_denoise_a_map():
    from plugins.density import ldm

    path = ldm.default_weights()
    assert os.path.isfile(path), f"{path} missing: run `doorway train density`"
    ae, unet, schedule, meta = ldm.load_models(path)
    assert meta["card"]["command"].startswith("doorway train density")
    assert os.path.getsize(path) <= 20e6
    out = make(steps=2).denoise(room_map(256))
    assert out.density.shape == (256, 256) and float(out.density.max()) == pytest.approx(1.0)


def test_without_torch_the_plugin_says_which_extra_to_install(monkeypatch):
    import sys

    from engine.errors import ConfigError

    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` now raises ImportError
    with pytest.raises(ConfigError) as err:
        make().denoise(room_map())
    assert "\n" not in str(err.value) and "doorway[torch]" in str(err.value)


def test_detail_autoencoder_round_trips_through_the_weights_file(tmp_path):
    from plugins.density import ldm, ldm_nets

    torch.manual_seed(0)
    ae = ldm_nets.GatedAutoencoder(width=8, detail=True)
    path = str(tmp_path / "detail.pt")
    ldm.save_weights(path, ae, ldm_nets.LatentUNet(width=8), ldm_nets.NoiseSchedule(20), (1.0, 1.0), {})
    loaded, _, _, _ = ldm.load_models(path)
    assert loaded.detail
    x = torch.from_numpy(room_map().density)[None, None]
    with torch.no_grad():
        assert torch.equal(loaded(x), ae.eval()(x))
    out = make(weights=path, steps=2).denoise(room_map())
    assert out.density.shape == (64, 64)


def test_finish_map_normalises_and_empties_the_decoders_floor():
    from plugins.density.ldm import finish_map

    d_in = np.array([[0.0, 0.5], [1.0, 0.0]], np.float32)
    out = finish_map(np.array([[0.2, 0.01], [2.0, 1.2]], np.float32), d_in, zero_below=0.01, fill_above=0.5)
    # /2: 0.1 (input empty, below fill_above -> 0), 0.005 (< zero_below -> 0), 1.0, 0.6 (kept)
    assert np.allclose(out, [[0.0, 0.0], [1.0, 0.6]])
    assert out.dtype == np.float32


def test_preset_ldm_walls_is_ldm_with_its_yaml_settings():
    """`denoiser=ldm_walls` (conf/denoiser/ldm_walls.yaml) composes into the ldm plugin with
    every setting the file names, each one different from the plugin's default."""
    from dataclasses import asdict

    from hydra import compose, initialize_config_module
    from omegaconf import OmegaConf

    from engine.registry import instantiate

    path = os.path.join(os.path.dirname(__file__), "..", "..", "conf", "denoiser", "ldm_walls.yaml")
    preset = OmegaConf.to_container(OmegaConf.load(path))
    preset.pop("defaults")
    cls = registry().get("denoiser", "ldm").load_class()
    defaults = asdict(cls.Config())
    assert preset and all(k in defaults and v != defaults[k] for k, v in preset.items())
    registry().register_configs()
    with initialize_config_module(config_module="conf", version_base="1.3"):
        node = compose(config_name="config", overrides=["flow=panofloor", "denoiser=ldm_walls"]).denoiser
    assert node._target_ == registry().get("denoiser", "ldm").target_path
    for key, value in {**defaults, **preset}.items():
        assert node[key] == value, key
    assert isinstance(instantiate(node), cls)
