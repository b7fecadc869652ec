"""Anchoring policies: which frames each pass of Progressive Anchoring localizes, in which order,
and what the loop does once a video's passes have ended (engine.stages.AnchoringPolicy). The
transition flow generates, localizes and blends (flows/transition/anchoring.py)."""

from __future__ import annotations

from engine.artifacts import AnchoringProgress
from engine.stages import AnchoringPolicy
from plugins.anchoring import BidirectionalConfig, ForwardOnlyConfig


class Bidirectional(AnchoringPolicy):
    """See plugins.anchoring.BidirectionalConfig: forward over frames 1..m and backward over
    n-2..m+1 (m the middle of the n frames); done when no frame is left between the passes,
    closing when their last anchors are within `meet_distance`, else a new video over the gap."""

    Config = BidirectionalConfig

    def passes(self, frames: int) -> list[tuple[list[int], str]]:
        last = frames - 1
        mid = last // 2
        return [(list(range(1, mid + 1)), "forward"), (list(range(last - 1, mid, -1)), "backward")]

    def next_step(self, progress: AnchoringProgress) -> str:
        if progress.remaining == 0:
            return "done"
        if self.config.closing and progress.gap_m <= self.config.meet_distance:
            return "close"
        return "densify"


class ForwardOnly(AnchoringPolicy):
    """See plugins.anchoring.ForwardOnlyConfig."""

    Config = ForwardOnlyConfig

    def passes(self, frames: int) -> list[tuple[list[int], str]]:
        return [(list(range(1, frames)), "forward")]

    def next_step(self, progress: AnchoringProgress) -> str:
        return "done" if progress.remaining == 0 else "densify"
