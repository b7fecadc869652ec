"""pano_semantics/hf_segmentation with a tiny randomly initialised SegFormer (plumbing only)."""

import numpy as np
import pytest

from engine.artifacts import SEM
from engine.errors import ConfigError, InputError
from engine.registry import registry
from engine.testing import samples

pytest.importorskip("transformers")


def build(**settings):
    return registry().build("pano_semantics", "hf_segmentation", settings)


def test_ade20k_label_names_map_to_sem_codes():
    from plugins.panosemantics.hf_segmentation import label_codes

    ade = {0: "wall", 8: "windowpane;window", 14: "door;double;door", 3: "floor;flooring",
           58: "screen door;screen"}
    codes = label_codes(ade, {"door": ["door"], "window": ["window"], "floor": ["floor"]})
    assert len(codes) == 59
    assert codes[8] == SEM["window"] and codes[14] == SEM["door"] and codes[3] == SEM["floor"]
    assert codes[58] == SEM["door"] and codes[0] == SEM["none"] and codes[1] == SEM["none"]


def test_labels_cover_the_panorama_with_codes_of_the_mapped_classes(tiny_segmentation):
    labeller = build(**tiny_segmentation)
    pano = samples.panorama(32)
    labels = labeller.labels(pano)
    assert labels.shape == (32, 64) and labels.dtype == np.uint8
    assert set(np.unique(labels)) <= {SEM["none"], SEM["door"], SEM["window"], SEM["floor"]}
    assert np.array_equal(labels, labeller.labels(pano))
    # with every class mapped to `window`, every pixel the model gives a mapped label is window
    only = build(**tiny_segmentation, classes={"window": ["wall", "door", "window", "floor"]})
    assert (only.labels(pano) == SEM["window"]).all()


def test_bad_settings_get_one_line(tmp_path):
    with pytest.raises(InputError) as err:
        build(model=str(tmp_path / "missing_model"))
    assert "pano_semantics.model" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ConfigError, match="not SEM classes"):
        build(model=str(tmp_path), classes={"sofa": ["sofa"]})
