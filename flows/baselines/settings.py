"""Schema of the baselines flow's settings (conf/flow/baselines.yaml): the transition flow's
sections, which it shares, plus `baselines`. Checked by engine.config_check before any step runs
(`flow.settings: flows.baselines.settings.SECTIONS`); the steps read them through
engine.settings.as_settings.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Union

from engine.ranges import ranged
from flows.transition.settings import SECTIONS as TRANSITION_SECTIONS


@dataclass
class BaselinesSettings:
    """`baselines`: which pose-estimation method runs, on which pair."""

    method: str = "anchoring"
    """anchoring | forward_only | a slot under `estimators` (colmap, sift_chain, prescribed)."""
    pair: Optional[Union[int, str]] = ranged(None, "[0, inf)")
    """A pair of conf/suite/transition_pairs.yaml, by index or name (null: scene_a/scene_b)."""
    ablation: str = "none"
    """none | no_iterative | no_blending (Table 2)."""
    timeout_s: float = ranged(0, "[0, inf)")
    """Seconds per region; a slower method is recorded as failed (0: no limit)."""
    end_gap_for: list[str] = field(default_factory=lambda: ["forward_only", "colmap", "sift_chain"])
    """Methods whose poses start at the front keyframe only (scored by End-Gap)."""


@dataclass
class MethodRun:
    """What a `method` step reads besides the anchoring settings: which method, its time limit,
    whether End-Gap scores it (taken from BaselinesSettings by flows.baselines.build)."""

    method: str = "anchoring"
    timeout_s: float = 0.0
    end_gap_for: list[str] = field(default_factory=list)
    heldout_every: int = 4
    """Every Nth generated frame held out of the evaluation (estimators; the anchoring loop
    reads its own `anchoring.heldout_every`)."""


RUN_KEYS = ("method", "timeout_s", "end_gap_for", "heldout_every")
"""MethodRun's keys, which ride in a method step's params beside the anchoring section's."""


SECTIONS = {**TRANSITION_SECTIONS, "baselines": BaselinesSettings}
"""Top-level section -> its schema."""
