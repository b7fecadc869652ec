"""Video generator plugins (keyframe to keyframe): specs here, implementations in submodules.
Generated frames carry the pose they were really produced at and the depth of what they show
(the offline generators know both); `poses_known` is False: flows keep those poses for
evaluation only and read the depth only through the `oracle` depth plugin."""

from dataclasses import dataclass, field

from engine.models import ModelLoadConfig
from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class WarpVideoConfig:
    """Depth-based view interpolation: both RGB-D keyframes are forward-warped (z-buffered) into
    every trajectory pose, blended by their distance in time, and the holes filled (OpenCV Telea)."""

    hole_radius: float = ranged(3.0, "(0, inf)")
    """Telea inpainting radius for pixels neither keyframe reaches."""
    depth_tolerance: float = ranged(0.05, "[0, inf)")
    """Relative depth difference under which both warps count as the same surface and are mixed."""
    seed: int = ranged(0, "[0, inf)")
    """Unused (deterministic); kept for the seeded-stage convention."""


@dataclass
class BlueprintVideoConfig:
    """Renders the composite scene along a hidden trajectory (the request's arc plus smooth jitter
    the flow never sees); the generated region carries the two keyframes' content (projected onto
    the blueprint surfaces, weighted by time: the video is conditioned on both ends), and what
    neither keyframe saw gets a structure dressed in their mean colour. An inconsistency model
    mimics video diffusion: drift of the generated region growing away from the keyframes,
    lighting shifts, hallucinated blobs in T and anchor regions, occasional broken frames. The
    first and last frames are the given keyframes."""

    renderer: str = "raycast"
    """Renderer plugin (by name) that draws the hidden world."""
    jitter_m: float = ranged(0.03, "[0, inf)")
    """Hidden trajectory: smooth position jitter (metres, std) around the requested arc."""
    jitter_deg: float = ranged(0.6, "[0, inf)")
    """Hidden trajectory: smooth rotation jitter (degrees, std)."""
    drift_m: float = ranged(0.03, "[0, inf)")
    """Geometric drift of the generated structure (metres) at the middle of the video."""
    drift_deg: float = ranged(0.4, "[0, inf)")
    """Rotational drift of the generated structure (degrees) at the middle of the video."""
    lighting_shift: float = ranged(0.06, "[0, inf)")
    """Smooth per-frame per-channel gain changes (std, relative)."""
    blob_rate: float = ranged(0.3, "[0, inf)")
    """Expected hallucinated blobs per frame (in T and anchor regions)."""
    blob_radius_px: float = ranged(10.0, "(0, inf)")
    """Typical blob radius in pixels (at 320 px width; scaled with the image)."""
    broken_rate: float = ranged(0.06, "[0, 1]")
    """Probability that an inner frame is broken (melted, smeared, colour-shifted)."""
    seed: int = ranged(0, "[0, inf)")
    """Mixed into the request's seed."""


SPECS: list = [
    PluginSpec(
        name="warp",
        stage="video",
        config=WarpVideoConfig,
        target="plugins.video.warp.WarpVideo",
        description="Depth-based interpolation: z-buffered forward warping of both keyframes + hole filling",
        test_overrides={},
    ),
    PluginSpec(
        name="blueprint",
        stage="video",
        config=BlueprintVideoConfig,
        target="plugins.video.blueprint.BlueprintVideo",
        description="Keyframe-conditioned render along a hidden trajectory with a video-diffusion "
                    "inconsistency model (drift, lighting, blobs, broken frames)",
        test_overrides={},
    ),
]


@dataclass
class DiffusersKeyframesConfig(ModelLoadConfig):
    """First-last-frame video diffusion from diffusers: image-to-video pipelines that take a
    `last_image` (WanImageToVideoPipeline with Wan2.1-FLF2V). Frames come back at the keyframes'
    resolution; their poses are placeholders (the requested trajectory) and they carry no depth:
    pair it with a monocular depth plugin (depth=depth_anything). Needs
    `pip install 'doorway[diffusers]'`."""

    model: str = "Wan-AI/Wan2.1-FLF2V-14B-720P-diffusers"
    """Local pipeline folder (save_pretrained layout with model_index.json) or a hub id (from the
    local hub cache unless local_files_only=false)."""
    prompt: str = ""
    """Text added after the request's prompt."""
    negative_prompt: str = ""
    """Negative prompt (empty: none)."""
    steps: int = ranged(30, "[1, inf)")
    """Denoising steps."""
    guidance: float = ranged(5.0, "[0, inf)")
    """Classifier-free guidance scale."""
    max_area: int = ranged(0, "[0, inf)")
    """Working resolution as a pixel count (e.g. 1280*720 for the 720P model), keyframes' aspect,
    sides rounded to the model's multiple (Wan: 16); 0: the keyframes' size (rounded)."""
    max_sequence_length: int = ranged(512, "[1, inf)")
    """Text tokens given to the text encoder."""
    keep_keyframes: bool = True
    """Return the given keyframes as the first and last frames (the model only approximates them)."""
    cpu_offload: bool = False
    """On CUDA: diffusers enable_model_cpu_offload (needs accelerate), so a 14B model fits one GPU."""
    float32_components: list = field(default_factory=lambda: ["vae", "image_encoder"])
    """Pipeline components kept in float32 whatever `dtype` is (the Wan model cards load the VAE
    and the CLIP image encoder in float32); components a pipeline lacks are skipped."""
    fps: float = ranged(16.0, "(0, inf)")
    """Frame rate recorded with the sequence (Wan generates 16 fps)."""
    seed: int = ranged(0, "[0, inf)")
    """Mixed into the request's seed."""


SPECS.append(PluginSpec(
    name="diffusers_keyframes",
    stage="video",
    config=DiffusersKeyframesConfig,
    target="plugins.video.diffusers_keyframes.DiffusersKeyframesVideo",
    description="diffusers first-last-frame video diffusion (Wan2.1-FLF2V): keyframe to keyframe",
    test_overrides={"device": "cpu", "steps": 2, "max_sequence_length": 16},
    fixture="plugins.video.diffusers_keyframes.write_tiny_model",
    path_settings=("model",),
))
