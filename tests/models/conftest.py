"""Tiny randomly initialised models, built once per test session (outputs are meaningless: the
tests exercise the plumbing, never quality)."""

import pytest


@pytest.fixture(scope="session")
def models_dir(tmp_path_factory):
    return str(tmp_path_factory.mktemp("tiny_models"))


@pytest.fixture(scope="session")
def tiny_depth(models_dir):
    pytest.importorskip("transformers")
    from plugins.depth.depth_anything import write_tiny_model

    return write_tiny_model(models_dir)


@pytest.fixture(scope="session")
def tiny_segmentation(models_dir):
    pytest.importorskip("transformers")
    from plugins.panosemantics.hf_segmentation import write_tiny_model

    return write_tiny_model(models_dir)


@pytest.fixture(scope="session")
def tiny_inpaint(models_dir):
    pytest.importorskip("diffusers")
    from plugins.inpaint.diffusers_inpaint import write_tiny_model

    return write_tiny_model(models_dir)


@pytest.fixture(scope="session")
def tiny_video(models_dir):
    pytest.importorskip("diffusers")
    from plugins.video.diffusers_keyframes import write_tiny_model

    return write_tiny_model(models_dir)


@pytest.fixture(scope="session")
def tiny_loftr(models_dir):
    pytest.importorskip("kornia")
    from plugins.pose.learned_pnp import write_tiny_model

    return write_tiny_model(models_dir)


@pytest.fixture
def hide_package(monkeypatch):
    """hide_package(name): `import name` fails as if the package were not installed."""
    import sys

    def hide(name):
        for mod in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
            monkeypatch.delitem(sys.modules, mod)
        monkeypatch.setitem(sys.modules, name, None)

    return hide
