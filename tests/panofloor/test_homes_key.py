"""The panofloor `homes` step's key covers the suite file it reads: later steps key their list
elements by position, so a grown split must change this key (else stale homes come back)."""

from flows.panofloor import homes_params
from flows.scenes import load_suite


def test_homes_settings_carry_the_suite_document():
    params = homes_params({"suite": "homes", "split": "test", "seeds": []})
    assert params["suite_doc"] == load_suite("homes")
    assert params["split"] == "test"


def test_explicit_seeds_need_no_suite():
    assert "suite_doc" not in homes_params({"suite": None, "seeds": [1, 2]})
