"""Stable-Diffusion-family inpainting (diffusers AutoPipelineForInpainting) as an `inpainter`.

The view is resized to a working resolution (a multiple of the VAE's downsampling factor), the
mask dilated a little so the model does not see the hole's hard edge, every candidate drawn with
its own seeded generator (with `per_call=1` candidate k does not depend on how many were asked
for), and the result resized back; only the masked pixels are replaced: the rest keeps the request's RGB
exactly. Candidates carry no depth (a monocular `depth` plugin such as `depth_anything` gives it).
"""

from __future__ import annotations

import json
import os

import cv2
import numpy as np

from engine.artifacts import Frame, InpaintRequest
from engine.errors import ConfigError, InputError
from engine.models import (LazyModel, load_pretrained, require, resolve_device, resolve_dtype,
                           resolve_model, torch_generator)
from engine.stages import Inpainter
from plugins.inpaint import DiffusersInpaintConfig

NAME = "inpainter/diffusers_inpaint"


def candidate_seed(request_seed: int, config_seed: int, k: int) -> int:
    """Seed of candidate k (the same whatever the candidate count)."""
    return int(np.random.SeedSequence([int(request_seed) & 0xFFFFFFFF, int(config_seed) & 0xFFFFFFFF,
                                       int(k)]).generate_state(1)[0])


def working_size(width: int, height: int, resolution: int, multiple: int) -> tuple[int, int]:
    """(w, h) with the long side near `resolution` (0: keep the size), both multiples of
    `multiple`, aspect kept as closely as the rounding allows."""
    s = 1.0 if resolution <= 0 else resolution / max(width, height)
    w = max(multiple, int(round(width * s / multiple)) * multiple)
    h = max(multiple, int(round(height * s / multiple)) * multiple)
    return w, h


class DiffusersInpainter(Inpainter):
    """See plugins.inpaint.DiffusersInpaintConfig."""

    Config = DiffusersInpaintConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        c = self.config
        if c.steps < 1 or c.per_call < 0 or c.mask_dilation_px < 0 or not 0 < c.strength <= 1:
            raise ConfigError(f"{NAME}: steps >= 1, per_call >= 0, mask_dilation_px >= 0 and "
                              f"0 < strength <= 1 (got {c.steps}, {c.per_call}, "
                              f"{c.mask_dilation_px}, {c.strength})")
        self.source = resolve_model(c.model, NAME, "inpainter.model", c.local_files_only)
        self._pipe = LazyModel(self._load)

    def _load(self):
        diffusers = require("diffusers", NAME)
        c = self.config
        device = resolve_device(c.device, NAME, "inpainter.device")
        dtype = resolve_dtype(c.dtype, device, NAME, "inpainter.dtype")
        if self.source.is_local and os.path.isfile(self.source.location):
            pipe = load_pretrained(diffusers.StableDiffusionInpaintPipeline.from_single_file,
                                   self.source, NAME, "inpainter.model", torch_dtype=dtype)
        else:
            pipe = load_pretrained(diffusers.AutoPipelineForInpainting.from_pretrained, self.source,
                                   NAME, "inpainter.model", torch_dtype=dtype)
        if c.scheduler:
            cls = getattr(diffusers, c.scheduler, None)
            if cls is None or not hasattr(cls, "from_config"):
                raise ConfigError(f"{NAME}: inpainter.scheduler={c.scheduler!r} is not a diffusers "
                                  "scheduler class (e.g. DPMSolverMultistepScheduler)")
            pipe.scheduler = cls.from_config(pipe.scheduler.config)
        pipe = pipe.to(device)
        pipe.set_progress_bar_config(disable=True)
        return pipe, device

    def inpaint(self, request: InpaintRequest) -> list[Frame]:
        c = self.config
        view = request.view
        if view.mask is None:
            raise InputError(f"{NAME}: the view has no mask (True = pixels to generate)")
        n = max(1, int(request.candidates))
        h0, w0 = view.image.shape[:2]
        mask = np.asarray(view.mask, bool)
        if not mask.any():  # nothing to generate: no model call
            return [self._frame(view, view.image.copy(), k, request) for k in range(n)]
        pipe, device = self._pipe.get()
        w, h = working_size(w0, h0, int(c.resolution), int(getattr(pipe, "vae_scale_factor", 8) or 8))
        image = cv2.resize(np.clip(view.image, 0, 1).astype(np.float32), (w, h),
                           interpolation=cv2.INTER_AREA if w < w0 else cv2.INTER_CUBIC)
        m = cv2.resize(mask.astype(np.uint8), (w, h), interpolation=cv2.INTER_NEAREST)
        if c.mask_dilation_px > 0:
            r = int(c.mask_dilation_px)
            m = cv2.dilate(m, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
        from PIL import Image

        pil_image = Image.fromarray((np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8))
        pil_mask = Image.fromarray(m * 255)
        prompt = ", ".join(p for p in (request.prompt, c.prompt) if p)
        negative = request.negative_prompt or c.negative_prompt or None
        batch = n if c.per_call == 0 else int(c.per_call)
        images = []
        for first in range(0, n, batch):
            ks = range(first, min(n, first + batch))
            gens = [torch_generator(device, candidate_seed(request.seed, c.seed, k)) for k in ks]
            out = pipe(prompt=prompt, negative_prompt=negative, image=pil_image, mask_image=pil_mask,
                       height=h, width=w, num_inference_steps=int(c.steps),
                       guidance_scale=float(c.guidance), strength=float(c.strength),
                       num_images_per_prompt=len(gens), generator=gens, output_type="np")
            images.extend(np.asarray(out.images, np.float32))
        frames = []
        for k, gen in enumerate(images):
            back = cv2.resize(gen, (w0, h0), interpolation=cv2.INTER_AREA if w > w0 else cv2.INTER_CUBIC)
            filled = np.where(mask[..., None], np.clip(back, 0, 1), view.image).astype(np.float32)
            frames.append(self._frame(view, filled, k, request))
        return frames

    def _frame(self, view: Frame, image: np.ndarray, k: int, request: InpaintRequest) -> Frame:
        return Frame(image.astype(np.float32), view.camera, np.asarray(view.pose).copy(),
                     mask=None if view.mask is None else view.mask.copy(),
                     space=None if view.space is None else view.space.copy(),
                     name=f"{request.region or view.name}/diffusers{k}")


# -- test fixture -------------------------------------------------------------------------------


def write_tiny_tokenizer(path: str, max_length: int = 77):
    """A CLIP tokenizer over a-z built from a written vocab.json/merges.txt (offline)."""
    from transformers import CLIPTokenizer

    os.makedirs(path, exist_ok=True)
    vocab = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    for ch in "abcdefghijklmnopqrstuvwxyz":
        vocab[ch] = len(vocab)
        vocab[ch + "</w>"] = len(vocab)
    with open(os.path.join(path, "vocab.json"), "w") as f:
        json.dump(vocab, f)
    with open(os.path.join(path, "merges.txt"), "w") as f:
        f.write("#version: 0.2\n")
    return CLIPTokenizer(vocab_file=os.path.join(path, "vocab.json"),
                         merges_file=os.path.join(path, "merges.txt"), model_max_length=max_length)


def write_tiny_model(tmp_dir: str) -> dict:
    """Contract/test fixture: a tiny RANDOMLY INITIALISED Stable Diffusion inpainting pipeline
    (9-channel UNet, 3-level VAE, 2-layer CLIP text encoder) saved with save_pretrained under
    tmp_dir. Its images mean nothing; it exercises the plumbing only. Returns the overrides."""
    import torch
    from diffusers import AutoencoderKL, DDIMScheduler, StableDiffusionInpaintPipeline, UNet2DConditionModel
    from transformers import CLIPTextConfig, CLIPTextModel

    path = os.path.join(tmp_dir, "tiny_sd_inpaint")
    if not os.path.exists(os.path.join(path, "model_index.json")):
        tokenizer = write_tiny_tokenizer(os.path.join(tmp_dir, "tiny_sd_tokenizer"))
        torch.manual_seed(0)
        unet = UNet2DConditionModel(
            block_out_channels=(8, 16), layers_per_block=1, sample_size=16, in_channels=9,
            out_channels=4, down_block_types=("DownBlock2D", "CrossAttnDownBlock2D"),
            up_block_types=("CrossAttnUpBlock2D", "UpBlock2D"), cross_attention_dim=16,
            norm_num_groups=4, attention_head_dim=2)
        vae = AutoencoderKL(block_out_channels=[8, 8, 16], in_channels=3, out_channels=3,
                            down_block_types=["DownEncoderBlock2D"] * 3,
                            up_block_types=["UpDecoderBlock2D"] * 3, latent_channels=4,
                            norm_num_groups=4, sample_size=32)
        text = CLIPTextModel(CLIPTextConfig(
            bos_token_id=0, eos_token_id=1, pad_token_id=1, hidden_size=16, intermediate_size=32,
            num_attention_heads=2, num_hidden_layers=2, vocab_size=len(tokenizer) + 2,
            max_position_embeddings=77, projection_dim=16))
        pipe = StableDiffusionInpaintPipeline(
            vae=vae, text_encoder=text, tokenizer=tokenizer, unet=unet,
            scheduler=DDIMScheduler(steps_offset=1), safety_checker=None, feature_extractor=None,
            requires_safety_checker=False)
        pipe.save_pretrained(path)
    return {"model": path, "device": "cpu", "steps": 2, "resolution": 0}
