"""Inpainter plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass, field

from engine.models import ModelLoadConfig
from engine.ranges import ranged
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
    implausible_every: int = ranged(3, "[0, inf)")
    """Candidate k is implausible when (k + 1) % implausible_every == 0 (0: never)."""
    implausible_offset: float = ranged(0.6, "[0, inf)")
    """How far (metres) an implausible candidate's structure leaves the blueprint."""
    wall_kinds: list = field(default_factory=lambda: ["plaster", "painted", "wallpaper", "concrete", "wood"])
    """Material kinds for walls (mixed with the anchors' own wall kinds)."""
    floor_kinds: list = field(default_factory=lambda: ["wood", "tiles", "carpet", "concrete"])
    """Material kinds for the BASE floor (mixed with the anchors' floor kinds)."""
    colour_jitter: float = ranged(0.12, "[0, inf)")
    """Per-candidate RGB jitter of the colours taken from the anchors."""
    trims: bool = True
    """Add baseboards to walls (small geometric detail that stays on the blueprint)."""
    seed: int = ranged(0, "[0, inf)")
    """Mixed into the request's seed."""


@dataclass
class OpenCVInpaintConfig:
    """Classical diffusion-based inpainting (OpenCV Telea / Navier-Stokes). Candidates alternate
    the methods and grow the radius; the depth is inpainted the same way (what a monocular
    estimator would see on such smooth fill)."""

    method: str = "both"
    """telea | ns | both (alternate per candidate)."""
    radius: float = ranged(5.0, "(0, inf)")
    """Inpainting radius in pixels of the first candidate."""
    radius_step: float = ranged(4.0, "[0, inf)")
    """Added per candidate."""
    seed: int = ranged(0, "[0, inf)")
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


@dataclass
class DiffusersInpaintConfig(ModelLoadConfig):
    """Stable-Diffusion-family inpainting pipelines from diffusers (AutoPipelineForInpainting:
    SD 1.5/2 inpainting, SDXL inpainting, Kandinsky, ...). Each candidate is seeded on its own;
    pixels outside the mask keep the request's RGB exactly. Candidates carry no depth: pair it with
    a monocular depth plugin (depth=depth_anything). Needs `pip install 'doorway[diffusers]'`."""

    model: str = "stabilityai/stable-diffusion-2-inpainting"
    """Local pipeline folder (save_pretrained layout with model_index.json), a single .safetensors
    /.ckpt file, or a hub id (from the local hub cache unless local_files_only=false)."""
    prompt: str = ""
    """Text added after the request's prompt (style words, e.g. "photorealistic interior")."""
    negative_prompt: str = "blurry, distorted, text, watermark, people"
    """Used when the request has no negative prompt."""
    steps: int = ranged(30, "[1, inf)")
    """Denoising steps."""
    guidance: float = ranged(7.5, "[0, inf)")
    """Classifier-free guidance scale (1: no guidance)."""
    strength: float = ranged(1.0, "(0, 1]")
    """How much of the masked content is re-noised (1: generate from pure noise)."""
    mask_dilation_px: int = ranged(4, "[0, inf)")
    """Dilation (working-resolution pixels) of the mask the model sees, so it does not copy the
    hole's edge; only the request's own mask is replaced in the output."""
    resolution: int = ranged(512, "[0, inf)")
    """Working resolution: long side in pixels (rounded to the VAE's multiple, 8 for SD); the result
    is resized back to the request's size. 0: the request's size (rounded)."""
    per_call: int = ranged(0, "[0, inf)")
    """Candidates per pipeline call (num_images_per_prompt, one seeded generator per candidate);
    0: all in one call. 1: one call per candidate, so candidate k is the same however many are
    asked for (a batched call is reproducible for the same request and settings). Smaller saves
    GPU memory."""
    scheduler: str = ""
    """diffusers scheduler class to swap in (e.g. DPMSolverMultistepScheduler); empty: the
    pipeline's own."""
    seed: int = ranged(0, "[0, inf)")
    """Mixed into the request's seed (candidate k uses SeedSequence(request seed, seed, k))."""


SPECS.append(PluginSpec(
    name="diffusers_inpaint",
    stage="inpainter",
    config=DiffusersInpaintConfig,
    target="plugins.inpaint.diffusers_inpaint.DiffusersInpainter",
    description="diffusers Stable-Diffusion-family inpainting (prompt, seeds, several candidates)",
    test_overrides={"device": "cpu", "steps": 2, "resolution": 0},
    fixture="plugins.inpaint.diffusers_inpaint.write_tiny_model",
    path_settings=("model",),
))
