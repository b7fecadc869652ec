"""PSNR/SSIM inside masks, LPIPS availability and maths, depth errors: known answers."""

import numpy as np
import pytest

from engine.artifacts import Frame, PinholeCamera
from engine.errors import ConfigError, InputError
from engine.registry import registry


def metric(name, **overrides):
    cls = registry().get("metric", name).load_class()
    return cls(cls.Config(**overrides))


def images(h=48, w=64, seed=0):
    rng = np.random.default_rng(seed)
    ref = rng.random((h, w, 3)).astype(np.float32)
    return ref, ref.copy()


def test_psnr_counts_only_masked_pixels():
    ref, pred = images()
    pred[:, 32:] = np.clip(pred[:, 32:] + 0.25, 0, 1)  # damage the right half only
    left = np.zeros(ref.shape[:2], bool)
    left[:, :32] = True
    assert metric("psnr").compute(pred, ref, left).values["psnr"] == np.inf
    # known answer: a uniform error of 0.1 everywhere gives 20 dB
    uniform = np.full_like(ref, 0.5)
    value = metric("psnr").compute(uniform + 0.1, uniform).values["psnr"]
    assert value == pytest.approx(20.0, abs=1e-4)
    # unmasked equals the plain MSE formula over the damaged image
    mse = np.mean((pred.astype(np.float64) - ref) ** 2)
    assert metric("psnr").compute(pred, ref).values["psnr"] == pytest.approx(-10 * np.log10(mse))


def test_psnr_takes_frames_and_rejects_shape_mismatch():
    ref, pred = images()
    cam = PinholeCamera(np.eye(3), 64, 48)
    fa, fb = Frame(pred, cam, np.eye(4)), Frame(ref, cam, np.eye(4))
    assert metric("psnr").compute(fa, fb).values["psnr"] == np.inf
    with pytest.raises(InputError, match="differ in shape"):
        metric("psnr").compute(pred[:10], ref)
    empty = np.zeros(ref.shape[:2], bool)
    assert "psnr" in metric("psnr").compute(pred, ref, empty).unavailable


def test_ssim_in_a_mask_is_the_mean_of_the_map_there():
    from skimage.metrics import structural_similarity

    ref, pred = images(64, 64)
    rng = np.random.default_rng(1)
    pred[32:] = np.clip(pred[32:] + 0.3 * rng.standard_normal(pred[32:].shape), 0, 1)
    top = np.zeros((64, 64), bool)
    top[:20] = True  # far from the damaged rows (window radius 5)
    m = metric("ssim")
    assert m.compute(pred, ref, top).values["ssim"] == pytest.approx(1.0, abs=1e-6)
    damaged = m.compute(pred, ref, ~top).values["ssim"]
    assert damaged < 0.8
    _, smap = structural_similarity(ref, pred, data_range=1.0, channel_axis=-1, full=True,
                                    gaussian_weights=True, sigma=1.5, use_sample_covariance=False)
    assert damaged == pytest.approx(smap.mean(-1)[~top].mean())


def test_lpips_is_unavailable_without_weights():
    ref, pred = images()
    out = metric("lpips").compute(pred, ref)
    assert out.values == {} and "never computed with random weights" in out.unavailable["lpips"]


def test_lpips_missing_file_is_a_config_error(tmp_path):
    missing = tmp_path / "alexnet.pth"
    with pytest.raises(ConfigError, match="alexnet.pth' does not exist"):
        metric("lpips", backbone_path=str(missing))


def _alexnet_files(tmp_path):
    """A randomly initialised AlexNet + heads written in the torchvision / lpips key layouts; it
    only exercises the loading and the arithmetic (real use needs the real files)."""
    torch = pytest.importorskip("torch", reason="the LPIPS network needs the torch extra")

    from plugins.metrics.lpips import ALEX_CONVS

    g = torch.Generator().manual_seed(0)
    backbone = {}
    for idx, cin, cout, k, _, _ in ALEX_CONVS:
        backbone[f"features.{idx}.weight"] = torch.randn(cout, cin, k, k, generator=g) * 0.05
        backbone[f"features.{idx}.bias"] = torch.zeros(cout)
    backbone["classifier.1.weight"] = torch.zeros(4, 4)  # ignored
    heads = {f"lin{i}.model.1.weight": torch.rand(1, c[2], 1, 1, generator=g)
             for i, c in enumerate(ALEX_CONVS)}
    torch.save(backbone, tmp_path / "alex_backbone.pth")
    torch.save(heads, tmp_path / "lpips_heads.pth")
    torch.save({**backbone, **heads}, tmp_path / "combined.pth")
    return tmp_path / "alex_backbone.pth", tmp_path / "lpips_heads.pth", tmp_path / "combined.pth"


def test_lpips_with_local_weights(tmp_path):
    backbone, heads, combined = _alexnet_files(tmp_path)
    ref, _ = images(64, 96)
    rng = np.random.default_rng(3)
    pred = ref.copy()
    pred[:, 64:] = rng.random(pred[:, 64:].shape)  # change the right third
    m = metric("lpips", backbone_path=str(backbone), heads_path=str(heads))
    assert m.compute(ref, ref).values["lpips"] == pytest.approx(0.0, abs=1e-7)
    whole = m.compute(pred, ref).values["lpips"]
    assert whole > 0
    left = np.zeros(ref.shape[:2], bool)
    left[:, :24] = True
    assert m.compute(pred, ref, left).values["lpips"] < whole
    same = metric("lpips", backbone_path=str(combined)).compute(pred, ref).values["lpips"]
    assert same == pytest.approx(whole, rel=1e-6)
    with pytest.raises(ConfigError, match="no linear head lin0"):
        metric("lpips", backbone_path=str(backbone))


def test_depth_errors_known_answer_with_clamp_and_mask():
    gt = np.full((4, 5), 2.0, np.float32)
    gt[0, 0] = 0.0  # invalid ground truth: ignored
    pred = gt * 1.1
    pred[1, 1] = 20.0  # beyond dmax=10: clamped to 10
    mask = np.ones_like(gt, bool)
    mask[3] = False  # last row not evaluated
    v = metric("depth", max_depth=10.0).compute(pred, gt, mask).values
    n = 4 * 5 - 1 - 5  # minus the invalid pixel, minus the masked row
    errs = np.full(n, 0.2)
    errs[0] = 8.0  # the clamped outlier: |10 - 2|
    assert v["valid_pixels"] == n
    assert v["mae"] == pytest.approx(errs.mean())
    assert v["rmse"] == pytest.approx(np.sqrt(np.mean(errs ** 2)))
    assert v["delta1"] == pytest.approx((n - 1) / n)


def test_depth_without_valid_pixels_is_unavailable():
    gt = np.zeros((3, 3), np.float32)
    out = metric("depth").compute(np.ones((3, 3)), gt)
    assert set(out.unavailable) == {"mae", "rmse", "delta1"}
