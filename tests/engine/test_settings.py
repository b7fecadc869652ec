"""engine.settings.as_settings: how a step reads its config section."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from engine.errors import ConfigError
from engine.settings import as_settings
from flows.panofloor.settings import TourSettings
from flows.transition.settings import STRUCTURES, KeyframeSettings, PonyWallSettings


def test_a_partial_section_takes_the_schema_defaults_for_what_it_lacks():
    k = as_settings(OmegaConf.create({"width": 64, "standoff_search": [1.0]}), KeyframeSettings)
    assert isinstance(k, KeyframeSettings)
    assert (k.width, k.standoff_search) == (64, [1.0])
    assert k.height == KeyframeSettings().height and k.target_height == KeyframeSettings().target_height


def test_nested_sections_become_their_dataclasses_and_instances_pass_through():
    t = as_settings({"stereo": {"width": 256}, "video": {"fps": 12}}, TourSettings)
    assert t.stereo.width == 256 and t.video.fps == 12 and t.video.crf == TourSettings().video.crf
    assert as_settings(t, TourSettings) is t


def test_a_by_key_schema_picks_the_dataclass_of_the_section_kind():
    st = as_settings({"kind": "pony_wall", "wall_height": 0.9}, STRUCTURES)
    assert isinstance(st, PonyWallSettings) and st.wall_height == 0.9


def test_a_key_the_schema_lacks_or_a_wrong_type_is_one_config_error():
    with pytest.raises(ConfigError, match="standof"):
        as_settings({"standof": 1.0}, KeyframeSettings)
    with pytest.raises(ConfigError, match="width"):
        as_settings({"width": "wide"}, KeyframeSettings)
