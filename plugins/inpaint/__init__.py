"""Inpainter plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass, field

from engine.registry import PluginSpec


@dataclass
class BlueprintInpaintConfig:
    """Model-free inpainting: dresses the transition blueprint (the T placeholder boxes of the
    request's context scene) with plausible geometry (trims) and materials drawn from the anchors'
    appearance, renders it and fills the masked pixels. Every candidate is seeded and different;
    some are deliberately implausible (geometry off the blueprint) so selection has work to do.
    Candidates carry the depth of what they show, which the `oracle` depth plugin reads."""

    renderer: str = "raycast"
    """Renderer plugin (by name) that draws the dressed blueprint."""
    implausible_every: int = 3
    """Candidate k is implausible when (k + 1) % implausible_every == 0 (0: never)."""
    implausible_offset: float = 0.6
    """How far (metres) an implausible candidate's structure leaves the blueprint."""
    wall_kinds: list = field(default_factory=lambda: ["plaster", "painted", "wallpaper", "concrete", "wood"])
    """Material kinds for walls (mixed with the anchors' own wall kinds)."""
    floor_kinds: list = field(default_factory=lambda: ["wood", "tiles", "carpet", "concrete"])
    """Material kinds for the BASE floor (mixed with the anchors' floor kinds)."""
    colour_jitter: float = 0.12
    """Per-candidate RGB jitter of the colours taken from the anchors."""
    trims: bool = True
    """Add baseboards to walls (small geometric detail that stays on the blueprint)."""
    seed: int = 0
    """Mixed into the request's seed."""


@dataclass
class OpenCVInpaintConfig:
    """Classical diffusion-based inpainting (OpenCV Telea / Navier-Stokes). Candidates alternate
    the methods and grow the radius; the depth is inpainted the same way (what a monocular
    estimator would see on such smooth fill)."""

    method: str = "both"
    """telea | ns | both (alternate per candidate)."""
    radius: float = 5.0
    """Inpainting radius in pixels of the first candidate."""
    radius_step: float = 4.0
    """Added per candidate."""
    seed: int = 0
    """Unused by the algorithm (deterministic); kept for the seeded-stage convention."""


SPECS: list = [
    PluginSpec(
        name="blueprint",
        stage="inpainter",
        config=BlueprintInpaintConfig,
        target="plugins.inpaint.blueprint.BlueprintInpainter",
        description="Model-free: dresses the transition blueprint with anchor-like materials and renders it",
        test_overrides={},
    ),
    PluginSpec(
        name="opencv",
        stage="inpainter",
        config=OpenCVInpaintConfig,
        target="plugins.inpaint.opencv.OpenCVInpainter",
        description="OpenCV Telea / Navier-Stokes inpainting (classical baseline)",
        test_overrides={},
    ),
]
