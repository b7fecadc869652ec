"""First-last-frame video diffusion (diffusers image-to-video pipelines that take `last_image`,
e.g. WanImageToVideoPipeline with Wan2.1-FLF2V) as a `video` generator.

Both keyframes are resized to a working resolution (a multiple of the VAE's spatial factor x the
transformer's patch), the model generates the nearest frame count it supports (Wan: 4k + 1) and
the result is resampled to the requested count and resized back to the keyframes' resolution.
A real generator does not know where its camera went: frames carry the requested trajectory's
poses (or an interpolation between the keyframes) only as placeholders, `poses_known` is False,
and they carry no depth (the flows estimate it with the `depth` plugin, e.g. depth_anything)."""

from __future__ import annotations

import inspect
import os

import cv2
import numpy as np

from engine.artifacts import Frame, FrameSequence, VideoRequest
from engine.errors import ConfigError, InputError
from engine.geometry import interpolate_poses
from engine.models import (LazyModel, load_pretrained, require, resolve_device, resolve_dtype,
                           resolve_model, torch_generator)
from engine.stages import VideoGenerator
from plugins.video import DiffusersKeyframesConfig

NAME = "video/diffusers_keyframes"


def model_frame_count(n: int, temporal: int) -> int:
    """Smallest count >= n that the model generates (temporal x k + 1)."""
    temporal = max(1, int(temporal))
    return int(np.ceil(max(0, n - 1) / temporal)) * temporal + 1


def resample_indices(generated: int, wanted: int) -> np.ndarray:
    """`wanted` indices into `generated` frames, evenly spaced, first and last included."""
    return np.rint(np.linspace(0, generated - 1, wanted)).astype(int)


def working_size(width: int, height: int, max_area: int, multiple: int) -> tuple[int, int]:
    """(w, h), multiples of `multiple`, with the keyframes' aspect and w*h near `max_area`
    (0: the keyframes' own size)."""
    s = 1.0 if max_area <= 0 else float(np.sqrt(max_area / float(width * height)))
    w = max(multiple, int(round(width * s / multiple)) * multiple)
    h = max(multiple, int(round(height * s / multiple)) * multiple)
    return w, h


class DiffusersKeyframesVideo(VideoGenerator):
    """See plugins.video.DiffusersKeyframesConfig."""

    Config = DiffusersKeyframesConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        c = self.config
        if c.steps < 1 or c.max_area < 0 or c.fps <= 0:
            raise ConfigError(f"{NAME}: steps >= 1, max_area >= 0 and fps > 0 "
                              f"(got {c.steps}, {c.max_area}, {c.fps})")
        self.source = resolve_model(c.model, NAME, "video.model", c.local_files_only)
        self._pipe = LazyModel(self._load)

    def _load(self):
        diffusers = require("diffusers", NAME)
        c = self.config
        device = resolve_device(c.device, NAME, "video.device")
        dtype = resolve_dtype(c.dtype, device, NAME, "video.dtype")
        pipe = load_pretrained(diffusers.DiffusionPipeline.from_pretrained, self.source, NAME,
                               "video.model", torch_dtype=dtype)
        if "last_image" not in inspect.signature(pipe.__call__).parameters:
            raise ConfigError(f"{NAME}: video.model={self.source.describe()} loads "
                              f"{type(pipe).__name__}, which takes no last frame (last_image); use a "
                              "first-last-frame model such as Wan2.1-FLF2V (WanImageToVideoPipeline)")
        import torch

        for name in c.float32_components:
            part = getattr(pipe, str(name), None)
            if isinstance(part, torch.nn.Module):
                part.to(torch.float32)
        if c.cpu_offload and device.type == "cuda":
            require("accelerate", NAME)
            pipe.enable_model_cpu_offload(gpu_id=device.index or 0)
        else:
            pipe = pipe.to(device)
        pipe.set_progress_bar_config(disable=True)
        return pipe, device

    def _multiples(self, pipe) -> tuple[int, int]:
        spatial = int(getattr(pipe, "vae_scale_factor_spatial", 0) or getattr(pipe, "vae_scale_factor", 8) or 8)
        patch = getattr(getattr(getattr(pipe, "transformer", None), "config", None), "patch_size", None)
        if patch is not None and len(patch) == 3:
            spatial *= int(max(patch[1], patch[2]))
        temporal = int(getattr(pipe, "vae_scale_factor_temporal", 1) or 1)
        return spatial, temporal

    def generate(self, request: VideoRequest) -> FrameSequence:
        c = self.config
        a, b = request.start, request.end
        if a.image.shape != b.image.shape:
            raise InputError(f"{NAME}: keyframes differ in size ({a.image.shape[:2]} vs "
                             f"{b.image.shape[:2]}); both ends must share intrinsics")
        n = max(2, int(request.frames))
        h0, w0 = a.image.shape[:2]
        pipe, device = self._pipe.get()
        multiple, temporal = self._multiples(pipe)
        w, h = working_size(w0, h0, int(c.max_area), multiple)
        m = model_frame_count(n, temporal)
        from PIL import Image

        def pil(img):
            small = cv2.resize(np.clip(img, 0, 1).astype(np.float32), (w, h),
                               interpolation=cv2.INTER_AREA if w < w0 else cv2.INTER_CUBIC)
            return Image.fromarray((np.clip(small, 0, 1) * 255 + 0.5).astype(np.uint8))

        seed = int(np.random.SeedSequence([int(request.seed) & 0xFFFFFFFF,
                                           int(c.seed) & 0xFFFFFFFF]).generate_state(1)[0])
        kwargs = dict(image=pil(a.image), last_image=pil(b.image),
                      prompt=", ".join(p for p in (request.prompt, c.prompt) if p),
                      negative_prompt=c.negative_prompt or None, height=h, width=w, num_frames=m,
                      num_inference_steps=int(c.steps), guidance_scale=float(c.guidance),
                      generator=torch_generator(device, seed), output_type="np")
        if "max_sequence_length" in inspect.signature(pipe.__call__).parameters:
            kwargs["max_sequence_length"] = int(c.max_sequence_length)
        video = np.asarray(pipe(**kwargs).frames[0], np.float32)  # (m, h, w, 3) in [0, 1]
        if video.ndim != 4 or len(video) < 2:
            raise InputError(f"{NAME}: the pipeline returned frames of shape {video.shape}")
        video = video[resample_indices(len(video), n)]
        poses = list(request.trajectory) if len(request.trajectory) == n else \
            interpolate_poses(a.pose, b.pose, np.linspace(0, 1, n))
        frames = []
        for i, (img, pose) in enumerate(zip(video, poses, strict=True)):
            if c.keep_keyframes and i in (0, n - 1):
                out = (a if i == 0 else b).image.astype(np.float32).copy()
            else:
                out = cv2.resize(img, (w0, h0), interpolation=cv2.INTER_AREA if w > w0 else cv2.INTER_CUBIC)
            frames.append(Frame(np.clip(out, 0, 1).astype(np.float32), a.camera,
                                np.asarray(pose, np.float64).copy(), name=f"diffusers{i}",
                                timestamp=i / (n - 1)))
        return FrameSequence(frames, fps=float(c.fps), poses_known=False, name="diffusers_keyframes")


# -- test fixture -------------------------------------------------------------------------------


def write_tiny_model(tmp_dir: str) -> dict:
    """Contract/test fixture: a tiny RANDOMLY INITIALISED Wan first-last-frame pipeline (2-layer
    Wan transformer with a 2-image position embedding, 4-level Wan VAE, 1-layer UMT5, tiny CLIP
    image encoder, word-level tokenizer) saved with save_pretrained under tmp_dir. Its frames mean
    nothing; it exercises the plumbing only. Returns the overrides that load it."""
    import torch
    from diffusers import (AutoencoderKLWan, FlowMatchEulerDiscreteScheduler, WanImageToVideoPipeline,
                           WanTransformer3DModel)
    from tokenizers import Tokenizer, models, pre_tokenizers
    from transformers import (CLIPImageProcessor, CLIPVisionConfig, CLIPVisionModel,
                              PreTrainedTokenizerFast, UMT5Config, UMT5EncoderModel)

    path = os.path.join(tmp_dir, "tiny_wan_flf2v")
    if not os.path.exists(os.path.join(path, "model_index.json")):
        words = ["<pad>", "</s>", "<unk>", "a", "the", "room", "wall", "door", "window", "corridor",
                 "camera", "arc", "around", "side", "left", "right", "plain", "moves", "through"]
        backend = Tokenizer(models.WordLevel({w: i for i, w in enumerate(words)}, unk_token="<unk>"))
        backend.pre_tokenizer = pre_tokenizers.Whitespace()
        tokenizer = PreTrainedTokenizerFast(tokenizer_object=backend, pad_token="<pad>",
                                            eos_token="</s>", unk_token="<unk>", model_max_length=32)
        torch.manual_seed(0)
        text = UMT5EncoderModel(UMT5Config(vocab_size=len(words), d_model=16, d_kv=4, d_ff=32,
                                           num_layers=1, num_heads=2, relative_attention_num_buckets=8,
                                           pad_token_id=0, eos_token_id=1, decoder_start_token_id=0))
        vae = AutoencoderKLWan(base_dim=3, z_dim=16, dim_mult=[1, 1, 1, 1], num_res_blocks=1,
                               temperal_downsample=[False, True, True])
        # CLIP 8x8 with 4x4 patches: 5 tokens per image, 10 for the first + last pair
        transformer = WanTransformer3DModel(
            patch_size=(1, 2, 2), num_attention_heads=2, attention_head_dim=12, in_channels=36,
            out_channels=16, text_dim=16, freq_dim=256, ffn_dim=32, num_layers=2,
            cross_attn_norm=True, qk_norm="rms_norm_across_heads", rope_max_seq_len=32,
            image_dim=4, pos_embed_seq_len=10)
        encoder = CLIPVisionModel(CLIPVisionConfig(hidden_size=4, projection_dim=4, num_hidden_layers=2,
                                                   num_attention_heads=2, image_size=8,
                                                   intermediate_size=16, patch_size=4))
        pipe = WanImageToVideoPipeline(
            tokenizer=tokenizer, text_encoder=text, vae=vae,
            scheduler=FlowMatchEulerDiscreteScheduler(shift=3.0),
            image_processor=CLIPImageProcessor(crop_size=8, size=8), image_encoder=encoder,
            transformer=transformer)
        pipe.save_pretrained(path)
        with open(os.path.join(path, "README.txt"), "w") as f:
            f.write("Random weights for tests: outputs are meaningless.\n")
    return {"model": path, "device": "cpu", "steps": 2, "max_sequence_length": 16}
