"""The seed's depth loss terms (plugins/panodepth/losses.py) on constructed inputs."""

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from plugins.panodepth.losses import berhu, density_term, depth_loss, floor_density, splat, ssim  # noqa: E402


def box_room_range(h=32, w=64, half=(2.0, 1.5), cam_height=1.5, ceiling=2.8):
    """Exact range of a box room seen from inside (camera at the origin of the floor plan)."""
    lon = (np.arange(w) + 0.5) / w * 2 * np.pi - np.pi
    lat = np.pi / 2 - (np.arange(h) + 0.5) / h * np.pi
    lon, lat = np.meshgrid(lon, lat)
    d = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], -1)
    with np.errstate(divide="ignore"):
        t = np.stack([half[0] / np.abs(d[..., 0]), half[1] / np.abs(d[..., 1]),
                      np.where(d[..., 2] > 0, (ceiling - cam_height) / d[..., 2], cam_height / -d[..., 2])], -1)
    return torch.tensor(np.min(t, -1), dtype=torch.float32)[None]


def test_berhu_known_values():
    pred = torch.tensor([1.0, 2.0, 3.0, 11.0])
    gt = torch.tensor([1.0, 1.0, 1.0, 1.0])  # errors 0, 1, 2, 10 -> c = 0.2 * 10 = 2
    # |e| <= c: |e|; above: (e^2 + c^2) / (2c) = (100 + 4) / 4 = 26
    assert berhu(pred, gt).item() == pytest.approx((0 + 1 + 2 + 26) / 4)
    mask = torch.tensor([True, True, False, False])  # errors 0, 1 -> c = 0.2: 0 and (1 + .04)/.4
    assert berhu(pred, gt, mask).item() == pytest.approx((0 + 1.04 / 0.4) / 2)
    assert berhu(gt, gt).item() == 0.0


def test_ssim_is_one_for_identical_maps_and_drops_with_structure_change():
    torch.manual_seed(0)
    a = torch.rand(2, 32, 64)
    assert ssim(a, a).item() == pytest.approx(1.0, abs=1e-5)
    noisy = (a + 0.3 * torch.randn_like(a)).clamp(0, 1)
    assert ssim(a, noisy).item() < 0.8
    assert ssim(a, noisy).item() < ssim(a, 0.5 * a + 0.5 * noisy).item()


def test_splat_conserves_mass_and_puts_it_at_the_right_pixel():
    lo, hi = torch.tensor([[0.0, 0.0]]), torch.tensor([[4.0, 4.0]])
    x, y = torch.tensor([[1.0, 2.5]]), torch.tensor([[3.0, 0.0]])  # size 4: 1 m per pixel
    m = splat(x, y, torch.ones(1, 2), lo, hi, 4)
    assert m.sum().item() == pytest.approx(2.0)
    assert m[0, 3, 1].item() == pytest.approx(1.0)  # (x=1, y=3): column 1, row 3
    assert m[0, 0, 2].item() == pytest.approx(0.5) and m[0, 0, 3].item() == pytest.approx(0.5)


def test_density_term_is_zero_for_identical_ranges_and_grows_with_scale_error():
    gt = box_room_range()
    assert density_term(gt, gt).item() == 0.0
    errors = [density_term(gt * s, gt).item() for s in (1.02, 1.05, 1.1)]
    assert 0 < errors[0] < errors[1] < errors[2]
    d_pred, d_gt = floor_density(gt, gt)
    assert d_gt.max().item() == pytest.approx(1.0)
    # the walls of a box room are where the mass is: the map's border rows/columns inside the pad
    assert d_gt[0, :, :5].sum() == 0  # the 10 % padding stays empty


def test_density_term_gradient_pulls_a_scaled_prediction_back():
    # the term is differentiable in the range: its gradient w.r.t. a global scale points back to 1
    gt = box_room_range()
    for start, sign in ((1.05, 1.0), (0.95, -1.0)):
        scale = torch.tensor(start, requires_grad=True)
        density_term(gt * scale, gt).backward()
        assert sign * scale.grad.item() > 0


def test_depth_loss_combines_the_terms_with_the_seed_weights():
    gt = box_room_range()
    pred = gt * 1.05
    loss, terms = depth_loss(pred, gt)
    assert terms["loss"] == pytest.approx(terms["berhu"] - 0.5 * terms["ssim"] + terms["density"], abs=1e-5)
    assert loss.item() == pytest.approx(terms["loss"], abs=1e-6)
    same, t0 = depth_loss(gt, gt)
    assert t0["berhu"] == 0 and t0["density"] == 0 and t0["ssim"] == pytest.approx(1.0, abs=1e-5)
    assert same.item() == pytest.approx(-0.5, abs=1e-5) and loss.item() > same.item()
    assert math.isfinite(loss.item())
