"""Schema of the transition flow's own settings (conf/flow/transition.yaml, conf/structure/*.yaml).

These dataclasses give each key its type, valid range, default and meaning; engine.config_check
checks a run's config against them before any step runs (`flow.settings:
flows.transition.settings.SECTIONS`), and the steps read their sections through
engine.settings.as_settings (attributes, never a second default).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from engine.ranges import ranged
from engine.settings import ByKey


@dataclass
class StructureSettings:
    """`structure`: the transition structure preset (conf/structure/NAME.yaml)."""

    kind: str = "wing_wall"
    """wing_wall | pony_wall | internal_window."""
    depth: float = ranged(0.5, "(0, inf)")
    """Metres the structure spans along the passage (x)."""
    opening_width: float = ranged(1.8, "(0, inf)")
    """Metres, the walk-through opening between LEFT and RIGHT."""
    opening_offset: float = ranged(0.0, "any")
    """Metres, lateral shift of the opening."""
    width: Optional[float] = ranged(None, "(0, inf)")
    """Metres across (null: the wider anchor's width)."""
    height: Optional[float] = ranged(None, "(0, inf)")
    """Metres (null: the taller anchor's height)."""
    base_thickness: float = ranged(0.1, "(0, inf)")
    """Metres, thickness of the BASE floor slab."""
    prompt: Optional[str] = None
    """Text prompt (null: "a <kind> connecting two rooms")."""


@dataclass
class PonyWallSettings(StructureSettings):
    """`structure` of kind pony_wall: half-height walls beside the opening, open above."""

    kind: str = "pony_wall"
    """pony_wall."""
    depth: float = ranged(0.4, "(0, inf)")
    """Metres the structure spans along the passage (x)."""
    wall_height: float = ranged(1.1, "(0, inf)")
    """Metres, height of the half walls (below the structure's height)."""


@dataclass
class InternalWindowSettings(StructureSettings):
    """`structure` of kind internal_window: walls with an interior window beside the opening."""

    kind: str = "internal_window"
    """internal_window."""
    depth: float = ranged(0.4, "(0, inf)")
    """Metres the structure spans along the passage (x)."""
    sill_height: float = ranged(0.9, "(0, inf)")
    """Metres, top of the wall below the window."""
    head_height: float = ranged(2.0, "(0, inf)")
    """Metres, bottom of the wall above the window."""


STRUCTURES = ByKey("kind", {"wing_wall": StructureSettings, "pony_wall": PonyWallSettings,
                            "internal_window": InternalWindowSettings}, StructureSettings)
"""The structure's schema by its `kind` (an unknown kind is the compose step's error)."""


@dataclass
class LayoutSettings:
    """`layout`: where the two anchors are cut and placed around the transition."""

    cut_a: Optional[float] = ranged(None, "any")
    """x in scene A's own frame where A is cut (null: keep_fraction of it stays)."""
    cut_b: Optional[float] = ranged(None, "any")
    """x in scene B's own frame where B is cut (null: keep_fraction of it stays)."""
    keep_fraction: float = ranged(0.75, "(0, 1]")
    """Fraction of each anchor's extent along x kept when no cut is given (placement extent)."""
    placement: str = "auto"
    """extent (keep_fraction) | geometry (free floor in front of a wall) | auto (geometry for
    captures)."""
    free_strip: float = ranged(2.0, "(0, inf)")
    """Metres of floor in front of a wall scored as the transition's approach."""
    cut_inset: float = ranged(0.3, "[0, inf)")
    """Metres inside the chosen wall where a captured room is cut."""
    yaw_a: float = ranged(0.0, "any")
    """Degrees scene A is turned before cutting."""
    yaw_b: float = ranged(0.0, "any")
    """Degrees scene B is turned before cutting."""
    offset_a: float = ranged(0.0, "any")
    """Metres along x (negative moves A away from the transition)."""
    offset_b: float = ranged(0.0, "any")
    """Metres along x (positive moves B away from the transition)."""
    offset: list[float] = ranged([0.0, 0.0, 0.0], "any")
    """Metres [x, y, z] the transition boxes are moved by."""


@dataclass
class KeyframeSettings:
    """`keyframes`: the shared intrinsics and where the keyframe cameras stand."""

    width: int = ranged(320, "[1, inf)")
    """Image width in pixels."""
    height: int = ranged(240, "[1, inf)")
    """Image height in pixels."""
    hfov_deg: float = ranged(70.0, "(0, 180)")
    """Horizontal field of view in degrees."""
    camera_height: float = ranged(1.5, "(0, inf)")
    """Metres above the floor of the side keyframe cameras."""
    standoff: float = ranged(1.6, "(0, inf)")
    """Metres from the transition centre along x (front in A, rear in B)."""
    standoff_search: list[float] = ranged([1.2, 2.0, 0.9], "(0, inf)")
    """Further standoffs tried when a view is unusable, metres."""
    lateral_offset: float = ranged(0.3, "any")
    """Metres past the opening centre, away from the region."""
    lateral_search: list[float] = ranged([0.0, 0.7], "any")
    """Further lateral offsets tried when a view is unusable, metres."""
    arc_clearance: float = ranged(0.2, "[0, inf)")
    """Metres the camera arc keeps from the far side of the opening."""
    target_height: float = ranged(0.7, "[0, inf)")
    """Metres above the floor of the point the side cameras look at."""
    target_inset: float = ranged(0.5, "[0, inf)")
    """Metres the look-at point moves from the region towards the opening."""
    base_height: float = ranged(2.2, "(0, inf)")
    """Metres above the floor of the BASE downward view."""
    base_y: Optional[float] = ranged(None, "any")
    """y of the BASE view (null: the transition's centre)."""
    min_mask: float = ranged(0.06, "[0, 1]")
    """Least fraction of a view's pixels to generate (the transition) for it to be usable."""
    min_anchor: float = ranged(0.05, "[0, 1]")
    """Least fraction of a view's pixels showing each anchor."""
    min_anchor_balance: float = ranged(0.3, "[0, 1]")
    """Least ratio of the two anchors' pixel shares (localization needs both)."""
    min_clearance: float = ranged(0.5, "[0, inf)")
    """Metres: the nearest 5 % of a view's depth must lie beyond this (nothing at the lens)."""


@dataclass
class SelectionSettings:
    """`selection`: inpainting candidates per keyframe and how one is chosen."""

    candidates: int = ranged(3, "[1, inf)")
    """Inpainting candidates generated per keyframe view."""
    max_mae: float = ranged(0.25, "(0, inf)")
    """Metres: candidates whose aligned depth MAE inside the mask exceeds this are rejected."""
    choose: dict[str, int] = ranged({}, "[0, inf)")
    """Candidate index per view (e.g. {LEFT_front: 2}) instead of the best."""
    levels: int = ranged(5, "[1, inf)")
    """Levels of the Laplacian pyramid that blends the chosen candidate into the view."""
    seed: int = ranged(0, "[0, inf)")
    """Mixed into the inpainter's seed."""
    keep_candidates: bool = True
    """Keep every candidate in the result (false: only the chosen one)."""


@dataclass
class BaseSettings:
    """`base`: the BASE floor taken from the chosen downward keyframe."""

    grid_m: float = ranged(0.02, "(0, inf)")
    """Metres, grid step of the floor mesh."""
    max_tilt_deg: float = ranged(5.0, "[0, 90]")
    """Degrees the fitted floor plane may tilt from horizontal."""


@dataclass
class AnchoringSettings:
    """`anchoring`: Progressive Anchoring (generate, localize, blend, re-generate); its passes
    and what follows them are the `anchoring_policy` stage's (`anchoring_policy.meet_distance`)."""

    frames: int = ranged(16, "[2, inf)")
    """Frames of the first video per region (both ends included)."""
    iterative: bool = True
    """Re-generate between the last localized frames (false: one video)."""
    blending: bool = True
    """Blend anchors into the frames (false: anchors are the raw generated frames)."""
    max_iterations: int = ranged(4, "[1, inf)")
    """Videos generated per region at most."""
    heldout_every: int = ranged(4, "[0, inf)")
    """Every n-th frame of the first video is held out for evaluation (0: none)."""
    levels: int = ranged(5, "[1, inf)")
    """Levels of the Laplacian pyramid that blends anchors into frames."""
    seed: int = ranged(0, "[0, inf)")
    """Mixed into the video generator's seed."""
    require_localized: bool = True
    """A region whose video never localizes fails the run (false: it reports 0 frames)."""
    concurrent_passes: bool = True
    """Forward and backward passes on two threads (same results as sequential)."""


@dataclass
class EvaluationSettings:
    """`evaluation`: the per-region scores (no settings of its own; the metrics are plugins)."""


@dataclass
class ExportSettings:
    """`export`: files written into the run folder."""

    flythrough_frames: int = ranged(30, "[0, inf)")
    """Frames per region of the fly-through video (0 or 1: no video)."""
    fps: int = ranged(15, "[1, inf)")
    """Frame rate of the fly-through video."""


SECTIONS = {
    "structure": STRUCTURES,
    "layout": LayoutSettings,
    "keyframes": KeyframeSettings,
    "selection": SelectionSettings,
    "base": BaseSettings,
    "anchoring": AnchoringSettings,
    "evaluation": EvaluationSettings,
    "export": ExportSettings,
}
"""Top-level section -> its schema (a dataclass, or a ByKey choosing one)."""
