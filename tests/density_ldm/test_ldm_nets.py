"""The ldm torch modules: autoencoder shapes and range, gating, the diffusion schedule."""

import pytest

torch = pytest.importorskip("torch")

from plugins.density import ldm_nets  # noqa: E402


def test_autoencoder_maps_256_to_the_seed_latent_and_back_in_sigmoid_range():
    torch.manual_seed(0)
    ae = ldm_nets.GatedAutoencoder()
    d = torch.rand(2, 1, 256, 256)
    with torch.no_grad():
        z = ae.encode(d)
        out = ae.decode(z)
    assert z.shape == (2, 32, 64, 64)
    assert out.shape == (2, 1, 256, 256)
    assert float(out.min()) > 0.0 and float(out.max()) < 1.0


def test_lwgc_gate_scales_the_features():
    torch.manual_seed(0)
    layer = ldm_nets.LWGC(3, 4)
    x = torch.randn(1, 3, 8, 8)
    feats = torch.nn.functional.elu(layer.features(x))
    with torch.no_grad():
        layer.gate.weight.zero_()
        layer.gate.bias.fill_(30.0)   # gate open: the features pass
        assert torch.allclose(layer(x), feats, atol=1e-6)
        layer.gate.bias.fill_(-30.0)  # gate closed: nothing passes
        assert float(layer(x).abs().max()) < 1e-9
        layer.gate.bias.fill_(0.0)    # half open
        assert torch.allclose(layer(x), 0.5 * feats, atol=1e-6)


@pytest.mark.parametrize("t", [0, 10, 500, 999])
def test_noising_then_the_closed_form_inverse_recovers_x0(t):
    sched = ldm_nets.NoiseSchedule(1000)
    gen = torch.Generator().manual_seed(t)
    x0 = torch.randn(2, 32, 8, 8, generator=gen)
    eps = torch.randn(2, 32, 8, 8, generator=gen)
    tt = torch.full((2,), t, dtype=torch.long)
    z_t = sched.add_noise(x0, eps, tt)
    # at t = 999 alpha_bar is ~1e-5: the inverse amplifies float32 rounding ~300x
    tol = 1e-4 if t < 999 else 5e-3
    assert torch.allclose(sched.x0_from_noise(z_t, eps, tt), x0, atol=tol)
    assert torch.allclose(sched.noise_from_x0(z_t, x0, tt), eps, atol=1e-4)
    assert not torch.allclose(z_t, x0, atol=1e-3)  # it did add noise


def test_schedule_is_monotone_and_the_sampler_runs_the_requested_steps():
    sched = ldm_nets.NoiseSchedule(1000)
    ab = sched.alpha_bar
    assert bool((ab[1:] <= ab[:-1]).all()) and float(ab[0]) > 0.99 and float(ab[-1]) < 1e-3
    steps = sched.sampling_steps(100)
    assert len(steps) == 100 and steps[0] == 999 and steps[-1] == 0
    assert steps == sorted(steps, reverse=True)


def test_gae_loss_is_zero_only_for_a_perfect_reconstruction():
    gen = torch.Generator().manual_seed(1)
    d = torch.rand(2, 1, 32, 32, generator=gen)
    assert float(ldm_nets.gae_loss(d, d)) == pytest.approx(0.0, abs=1e-5)
    assert float(ldm_nets.gae_loss(d.flip(-1), d)) > 0.05


@pytest.mark.parametrize("patch", [1, 2])
def test_unet_predicts_a_latent_of_the_input_shape(patch):
    torch.manual_seed(0)
    unet = ldm_nets.LatentUNet(width=8, patch=patch)
    z = torch.randn(2, 32, 16, 16)
    with torch.no_grad():
        out = unet(z, z, torch.tensor([0, 999]))
    assert out.shape == z.shape and torch.isfinite(out).all()
