"""The `net` network: shapes, circular longitude padding, range upsampling."""

import pytest

torch = pytest.importorskip("torch")

from plugins.panodepth.net import new_model  # noqa: E402
from engine.gravity_net import upsample2x, upsample_range  # noqa: E402


@pytest.fixture(scope="module")
def model():
    torch.manual_seed(0)
    m = new_model()
    # non-trivial head and BN statistics, so the output depends on the input everywhere
    with torch.no_grad():
        m.head.weight.normal_(0.0, 0.1)
    m.train()
    m(torch.rand(2, 3, 32, 64))
    return m.eval()


def test_output_is_positive_range_of_input_size(model):
    for h in (32, 64):
        x = torch.rand(2, 3, h, 2 * h)
        with torch.no_grad():
            y = model(x)
        assert y.shape == (2, h, 2 * h)
        assert torch.isfinite(y).all() and (y > 0).all()


def test_rolled_input_gives_rolled_output(model):
    # a yaw of the camera is a horizontal roll; circular padding makes the network seamless, so
    # the output rolls with the input (rolls by multiples of the network's stride are exact)
    x = torch.rand(1, 3, 32, 64)
    shift = 2 * model.multiple
    with torch.no_grad():
        y, y_rolled = model(x), model(torch.roll(x, shift, dims=3))
    assert torch.allclose(y_rolled, torch.roll(y, shift, dims=2), rtol=1e-4, atol=1e-5)
    # and the seam columns depend on the opposite edge: changing the last columns changes column 0
    x2 = x.clone()
    x2[..., -4:] = 1.0 - x2[..., -4:]
    with torch.no_grad():
        assert not torch.allclose(model(x2)[..., 0], y[..., 0])


def test_zero_padding_would_break_the_roll_equivariance(model):
    # the check above can fail: the same roll on a border-padded copy of the input does not commute
    x = torch.rand(1, 3, 32, 64)
    shift = 2 * model.multiple
    with torch.no_grad():
        y = model(x)
        y_cut = model(torch.cat([x[..., :48], torch.zeros_like(x[..., 48:])], 3))
    assert not torch.allclose(torch.roll(y_cut, shift, 2), torch.roll(y, shift, 2))


def test_upsampling_wraps_in_longitude():
    low = torch.zeros(1, 4, 8)
    low[0, :, -1] = 1.0  # the last column: its neighbour across the seam is column 0
    up = upsample_range(low, 8, 16)
    assert up.shape == (1, 8, 16)
    assert up[0, 0, 0] > 0.2  # column 0 blends with the last column, not a replicated border
    assert torch.allclose(up[0, 0, -1], torch.tensor(0.75))
    x = torch.rand(1, 2, 4, 8)
    assert torch.allclose(upsample2x(torch.roll(x, 1, 3)), torch.roll(upsample2x(x), 2, 3), atol=1e-6)
    const = torch.full((1, 4, 8), 3.0)
    assert torch.allclose(upsample_range(const, 16, 32), torch.full((1, 16, 32), 3.0))
