"""inpainter/diffusers_inpaint with a tiny randomly initialised SD inpainting pipeline."""

import numpy as np
import pytest

from engine.artifacts import InpaintRequest
from engine.errors import InputError, PluginLoadError
from engine.registry import registry
from engine.testing import samples

pytest.importorskip("diffusers")


def build(**settings):
    return registry().build("inpainter", "diffusers_inpaint", settings)


def request(view=None, **kw):
    return InpaintRequest(view=view if view is not None else samples.frame(64, 48),
                          prompt="a plain wall", **{"candidates": 2, "seed": 3, **kw})


def test_candidates_keep_unmasked_pixels_exactly(tiny_inpaint):
    view = samples.frame(64, 48)
    out = build(**tiny_inpaint).inpaint(request(view, candidates=3))
    assert len(out) == 3
    for cand in out:
        assert cand.image.shape == (48, 64, 3) and cand.image.dtype == np.float32
        assert np.array_equal(cand.image[~view.mask], view.image[~view.mask])
        assert not np.allclose(cand.image[view.mask], view.image[view.mask])  # generated
        assert 0 <= cand.image.min() and cand.image.max() <= 1
        assert np.array_equal(cand.pose, view.pose) and np.array_equal(cand.mask, view.mask)
    assert not np.array_equal(out[0].image, out[1].image)  # candidates differ


def test_seeds(tiny_inpaint):
    p = build(**tiny_inpaint)
    a, b = p.inpaint(request(seed=5, candidates=1)), p.inpaint(request(seed=5, candidates=1))
    c = p.inpaint(request(seed=6, candidates=1))
    assert all(np.array_equal(x.image, y.image) for x, y in zip(a, b, strict=True))
    assert not np.array_equal(a[0].image, c[0].image)


def test_one_call_per_candidate_makes_candidate_k_independent_of_the_count(tiny_inpaint):
    p = build(**tiny_inpaint, per_call=1)
    two = p.inpaint(request(candidates=2))
    one = p.inpaint(request(candidates=1))
    assert np.array_equal(one[0].image, two[0].image)
    assert not np.array_equal(two[0].image, two[1].image)


def test_working_resolution_and_back(tiny_inpaint):
    from plugins.inpaint.diffusers_inpaint import working_size

    assert working_size(70, 50, 0, 8) == (72, 48)
    w, h = working_size(70, 50, 0, 4)
    assert w % 4 == 0 == h % 4 and abs(w - 70) <= 2 and abs(h - 50) <= 2
    assert working_size(320, 240, 512, 8) == (512, 384)
    view = samples.frame(70, 50)
    out = build(**{**tiny_inpaint, "resolution": 40}).inpaint(request(view))
    assert out[0].image.shape == (50, 70, 3)
    assert np.array_equal(out[0].image[~view.mask], view.image[~view.mask])


def test_empty_mask_returns_the_view_without_the_model(tiny_inpaint, monkeypatch):
    view = samples.frame(64, 48)
    view.mask[:] = False
    p = build(**tiny_inpaint)
    monkeypatch.setattr(p, "_load", lambda: (_ for _ in ()).throw(AssertionError("loaded")))
    out = p.inpaint(request(view))
    assert len(out) == 2 and np.array_equal(out[0].image, view.image)


def test_view_without_mask_is_refused(tiny_inpaint):
    view = samples.frame(64, 48, with_mask=False)
    with pytest.raises(InputError, match="no mask"):
        build(**tiny_inpaint).inpaint(request(view))


def test_missing_path_and_package(tiny_inpaint, hide_package):
    with pytest.raises(InputError, match=r"inpainter\.model=/nowhere/sd2: no such file or folder"):
        build(model="/nowhere/sd2")
    hide_package("diffusers")
    with pytest.raises(PluginLoadError, match=r"pip install 'doorway\[diffusers\]'"):
        build(**tiny_inpaint).inpaint(request())
