"""Valid ranges of numeric settings, declared next to the field they constrain.

    @dataclass
    class MyConfig:
        width: int = ranged(320, "[1, inf)")
        \"\"\"Image width in pixels.\"\"\"
        confidence: float = ranged(0.999, "(0, 1)")
        \"\"\"RANSAC confidence.\"\"\"
        offset: float = ranged(0.0, "any")
        \"\"\"Metres along x; any value.\"\"\"

An interval is written as in mathematics: "(0, inf)", "[0, 1]", "[1, inf)"; "any" declares that
every number is valid. `None` is always accepted for Optional fields (it means "unset").
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import re
from dataclasses import dataclass
from typing import Any

RANGE_KEY = "range"

_INTERVAL = re.compile(r"^\s*([\[(])\s*([^,\s]+)\s*,\s*([^\])\s]+)\s*([\])])\s*$")


@dataclass(frozen=True)
class Interval:
    """A closed, open or half-open interval of numbers; `text` is how it was declared."""

    low: float
    high: float
    low_closed: bool
    high_closed: bool
    text: str

    @classmethod
    def parse(cls, text: str) -> Interval:
        if text.strip() == "any":
            return cls(-math.inf, math.inf, False, False, "any")
        m = _INTERVAL.match(text)
        if not m:
            raise ValueError(f"range {text!r} is not an interval such as '(0, inf)', '[0, 1]' or 'any'")
        low, high = _number(m.group(2)), _number(m.group(3))
        if low > high:
            raise ValueError(f"range {text!r}: lower bound above upper bound")
        return cls(low, high, m.group(1) == "[", m.group(4) == "]", text.strip())

    def contains(self, value: float) -> bool:
        if isinstance(value, float) and math.isnan(value):
            return False
        above = value >= self.low if self.low_closed else value > self.low
        below = value <= self.high if self.high_closed else value < self.high
        return above and below

    def __str__(self) -> str:
        return self.text


def _number(text: str) -> float:
    text = text.strip().lower()
    if text in ("inf", "+inf"):
        return math.inf
    if text == "-inf":
        return -math.inf
    return float(text)


def ranged(default: Any, interval: str, **field_kwargs) -> Any:
    """A dataclass field whose valid values lie in `interval` (see the module docstring). For a
    list or dict of numbers the interval holds for every number in it; such a default is copied
    for each instance (a default_factory), as dataclasses require of mutable defaults."""
    metadata = dict(field_kwargs.pop("metadata", {}) or {})
    metadata[RANGE_KEY] = Interval.parse(interval)
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=functools.partial(copy.deepcopy, default),
                                 metadata=metadata, **field_kwargs)
    return dataclasses.field(default=default, metadata=metadata, **field_kwargs)


def field_default(f: dataclasses.Field) -> Any:
    """A dataclass field's default (its default_factory's value if it has one; MISSING if
    neither)."""
    if f.default is not dataclasses.MISSING:
        return f.default
    return f.default_factory() if f.default_factory is not dataclasses.MISSING else dataclasses.MISSING


def field_range(f: dataclasses.Field) -> Interval | None:
    """The interval declared on a dataclass field, or None."""
    return f.metadata.get(RANGE_KEY) if f.metadata else None


SETTINGS_OF_KEY = "settings_of"


def plugin_settings(stage: str, name_field: str) -> Any:
    """A dataclass field holding the settings of another plugin, the one of `stage` named by the
    sibling field `name_field` (e.g. a wrapper's `base` renderer): the composed config's check
    (engine.config_check) holds them to that plugin's types and ranges."""
    return dataclasses.field(default_factory=dict, metadata={SETTINGS_OF_KEY: (stage, name_field)})


def settings_of(f: dataclasses.Field) -> tuple[str, str] | None:
    """(stage, name field) of a `plugin_settings` field, else None."""
    return f.metadata.get(SETTINGS_OF_KEY) if f.metadata else None
