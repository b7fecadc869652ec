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


def test_detail_path_carries_each_pixel_through_the_latent_exactly():
    """Hand-set weights that use only the detail path: encode is space-to-depth, decode is
    depth-to-space then the sigmoid, so D(E(d)) = sigmoid(d) pixel for pixel (a 1 px wall keeps
    its position and height)."""
    torch.manual_seed(0)
    ae = ldm_nets.GatedAutoencoder(width=8, detail=True)
    w = 8
    with torch.no_grad():
        ae.to_latent.weight.zero_()
        ae.to_latent.bias.zero_()
        for k in range(16):  # latent channel k <- pixel k of each 4x4 block
            ae.to_latent.weight[k, w + k] = 1.0
        ae.to_detail.weight.zero_()
        ae.to_detail.bias.zero_()
        for k in range(16):
            ae.to_detail.weight[k, k, 1, 1] = 1.0
        ae.dec3.features.weight.zero_()
        ae.dec3.features.bias.zero_()
        ae.dec3.features.weight[0, w // 4, 1, 1] = 1.0  # the detail channel only
        ae.dec3.gate.weight.zero_()
        ae.dec3.gate.bias.fill_(30.0)                   # gate open
    d = torch.zeros(1, 1, 32, 32)
    d[0, 0, 5, :] = 1.0    # a one-pixel wall
    d[0, 0, 10:20, 13] = 0.4
    with torch.no_grad():
        z = ae.encode(d)
        out = ae.decode(z)
    assert z.shape == (1, 32, 8, 8)
    assert torch.allclose(z[:, :16], torch.nn.functional.pixel_unshuffle(d, 4))
    assert torch.allclose(out, torch.sigmoid(d), atol=1e-6)
    plain = ldm_nets.GatedAutoencoder(width=8)
    assert plain.to_latent.in_channels == 8 and not plain.detail  # the committed weights' shape


def test_one_step_sampler_returns_the_unets_x0_at_the_last_timestep():
    """x0 parameterisation: with one DDIM step the sample is the network's x0 prediction from
    the seeded noise at t = T - 1 (its conditional estimate), nothing else."""
    torch.manual_seed(0)
    unet = ldm_nets.LatentUNet(width=8)
    sched = ldm_nets.NoiseSchedule(50)
    z_in = torch.randn(1, 32, 16, 16)
    got = ldm_nets.sample_difference(unet, sched, z_in, 1, torch.Generator().manual_seed(5))
    noise = torch.randn(z_in.shape, generator=torch.Generator().manual_seed(5))
    with torch.no_grad():
        want = unet(noise, z_in, torch.tensor([49]))
    assert torch.allclose(got, want)
    more = ldm_nets.sample_difference(unet, sched, z_in, 10, torch.Generator().manual_seed(5))
    assert not torch.allclose(more, want)
