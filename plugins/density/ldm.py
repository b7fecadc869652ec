"""The `ldm` denoiser (seed 002, Sec. 4.2): a gated autoencoder plus latent diffusion on delta.

The noisy map d_in is encoded, z_in = E(d_in); the diffusion UNet, conditioned on z_in, samples
the latent of the noise z_hat_d (the seed models z_in = z_gt + E(delta), delta = d_in - d_gt) in
`steps` deterministic DDIM steps from seeded Gaussian noise; the denoised map is D(z_in - z_hat_d).
The decoder's sigmoid never reaches 0 and the segmenter takes every non-zero pixel as seen, so
values below `zero_below` (of the maximum) become empty again, and so do pixels empty in the input
whose value stays below `fill_above`. Only values change: the grid (origin, metres per pixel) is
the input's.

Weights: one torch file (state dicts + shapes, loaded with weights_only=True: no code runs) written
by `doorway train density`; the default is the file committed in plugins/density/weights/.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.resources
import json
import os
import threading

import numpy as np

from engine.artifacts import DensityMap
from engine.errors import InputError
from engine.models import import_torch as _import_torch
from engine.models import resolve_device
from engine.stages import DensityDenoiser, Trainable, TrainData, TrainReport
from plugins.density import LdmConfig

PLUGIN = "denoiser 'ldm'"
WEIGHTS_FILE = "ldm_v3.pt"  # ldm.pt: the first weights, kept for the seed-decoding ablation
TRAIN_HINT = ("the shipped weights are plugins/density/weights/ldm_v3.pt; train your own with "
              "`doorway train density out=DIR` and set denoiser.weights=DIR/ldm.pt")
MULTIPLE = 32  # the AE halves twice, the UNet three times: maps are padded to a multiple of 32


def default_weights() -> str:
    return str(importlib.resources.files("plugins.density") / "weights" / WEIGHTS_FILE)


def import_torch():
    """torch, or one ConfigError line naming this plugin and how to install torch."""
    return _import_torch(PLUGIN)


def load_models(path: str, device: str = "cpu"):
    """(autoencoder, unet, schedule, metadata) from a weights file; one InputError line if the
    file is missing or not an ldm weights file."""
    torch = import_torch()
    from plugins.density import ldm_nets

    if not os.path.isfile(path):
        raise InputError(f"ldm weights '{path}' not found; {TRAIN_HINT}")
    try:
        blob = torch.load(path, map_location=device, weights_only=True)
        if not isinstance(blob, dict) or blob.get("format") != "doorway-ldm-1":
            raise ValueError("not a doorway-ldm-1 weights file")
        ae = ldm_nets.GatedAutoencoder(width=int(blob["ae_width"]),
                                       dilations=tuple(int(d) for d in blob["dilations"]),
                                       detail=bool(blob.get("ae_detail", False)))
        ae.load_state_dict(blob["ae"])
        unet = ldm_nets.LatentUNet(width=int(blob["unet_width"]), patch=int(blob.get("unet_patch", 2)))
        unet.load_state_dict(blob["unet"])
    except Exception as err:  # noqa: BLE001 - any unreadable file is the same user problem
        raise InputError(f"ldm weights '{path}' cannot be loaded ({type(err).__name__}: "
                         f"{str(err).splitlines()[0] if str(err) else ''}); {TRAIN_HINT}") from err
    schedule = ldm_nets.NoiseSchedule(int(blob["timesteps"]))
    meta = {"scales": (float(blob["cond_scale"]), float(blob["diff_scale"])),
            "card": blob.get("card", {})}
    return ae.to(device).eval(), unet.to(device).eval(), schedule, meta


_CACHE: dict[tuple[str, str, float], tuple] = {}
_LOCK = threading.Lock()


def cached_models(path: str, device: str):
    """Models per (file, device, mtime): a batch of homes loads the weights once."""
    key = (os.path.abspath(path), device, os.path.getmtime(path) if os.path.isfile(path) else 0.0)
    with _LOCK:
        if key not in _CACHE:
            _CACHE[key] = load_models(path, device)
        return _CACHE[key]


def save_weights(path: str, ae, unet, schedule, scales: tuple[float, float], card: dict) -> None:
    """The weights file `load_models` reads (state dicts, shapes, latent scales, the card)."""
    torch = import_torch()
    blob = {"format": "doorway-ldm-1", "ae_width": int(ae.dec1.features.out_channels),
            "dilations": [int(m.features.dilation[0]) for m in ae.dilated],
            "ae_detail": bool(getattr(ae, "detail", False)),
            "unet_width": int(unet.inp.out_channels), "unet_patch": int(unet.patch),
            "timesteps": int(schedule.timesteps),
            "cond_scale": float(scales[0]), "diff_scale": float(scales[1]),
            "ae": {k: v.detach().cpu() for k, v in ae.state_dict().items()},
            "unet": {k: v.detach().cpu() for k, v in unet.state_dict().items()},
            "card": json.loads(json.dumps(card, default=float))}
    tmp = path + ".tmp"
    torch.save(blob, tmp)
    os.replace(tmp, path)


def finish_map(out: np.ndarray, d_in: np.ndarray, zero_below: float, fill_above: float) -> np.ndarray:
    """A decoded map as the segmenter needs it: non-negative, max 1, the decoder's faint floor
    (never exactly 0 after the sigmoid) and its fill of pixels empty in the input set to 0."""
    out = np.asarray(out, np.float32).clip(0.0, None)
    top = float(out.max())
    out = out / top if top > 0 else out
    out[out < zero_below] = 0.0
    out[(np.asarray(d_in) <= 0) & (out < fill_above)] = 0.0
    return out.astype(np.float32)


class LdmDenoiser(DensityDenoiser, Trainable):
    Config = LdmConfig

    @classmethod
    def train(cls, cfg, data: TrainData) -> TrainReport:
        """`doorway train density` (ldm_train.py, settings train_settings.py)."""
        import_torch()
        # by name: the trainer's code is not part of the denoised maps' cache key
        return importlib.import_module("plugins.density.ldm_train").train(cfg, data)

    DIAGNOSIS_ROWS = {
        "plain": "the input map d_in (denoiser=none)",
        "gt": "the GT density d_gt on d_in's grid (what a perfect denoiser returns)",
        "ae": "autoencoder only, D(E(d_in)) (z_hat_d = 0): what the GAE loses",
        "ideal": "ideal latent, D(z_in - z_d) = D(E(d_gt)): a perfect UNet, decoded output",
        "ideal_residual": "ideal latent, residual output d_in + D(E(d_gt)) - D(E(d_in))",
        "sampled": "the sampler's z_hat_d, decoded output D(z_in - z_hat_d) (the seed's)",
        "sampled_residual": "the sampler's z_hat_d, residual output d_in + D(z_in - z_hat_d) - D(z_in)",
    }
    """The maps `diagnosis_maps` returns, and what each one shows."""

    def _device(self) -> str:
        return str(resolve_device(self.config.device, PLUGIN, "denoiser.device"))

    def models(self):
        """(autoencoder, unet, schedule, metadata) of the configured weights (loaded once)."""
        import_torch()
        return cached_models(self.config.weights or default_weights(), self._device())

    def diagnosis_maps(self, d_in: np.ndarray, d_gt: np.ndarray, steps: int,
                       seed: int) -> dict[str, np.ndarray]:
        """The maps of DIAGNOSIS_ROWS for one map d_in and its GT d_gt (pixel-aligned), finished
        as `denoise` finishes its output (zero_below, fill_above): which part of the denoiser
        loses (autoencoder, UNet or sampler)."""
        torch = import_torch()
        from plugins.density import ldm_nets

        ae, unet, schedule, meta = self.models()
        cond_scale, diff_scale = meta["scales"]
        device = self._device()
        finish = lambda out, d: finish_map(out, d, self.config.zero_below,  # noqa: E731
                                           self.config.fill_above)
        with torch.no_grad():
            x = torch.from_numpy(d_in / max(float(d_in.max()), 1e-9))[None, None].to(device)
            z_in, z_gt = ae.encode(x), ae.encode(torch.from_numpy(d_gt)[None, None].to(device))
            dec = lambda z: ae.decode(z)[0, 0].cpu().numpy()  # noqa: E731
            rec_in, rec_gt = dec(z_in), dec(z_gt)
            gen = torch.Generator().manual_seed(int(seed))
            z_hat = ldm_nets.sample_difference(unet, schedule, z_in * cond_scale, steps, gen) / diff_scale
            sampled = dec(z_in - z_hat)
        x = x[0, 0].cpu().numpy()
        return {"plain": d_in, "gt": d_gt, "ae": finish(rec_in, d_in), "ideal": finish(rec_gt, d_in),
                "ideal_residual": finish(x + rec_gt - rec_in, d_in),
                "sampled": finish(sampled, d_in), "sampled_residual": finish(x + sampled - rec_in, d_in)}

    def denoise(self, density: DensityMap) -> DensityMap:
        cfg = self.config
        d = np.asarray(density.density, np.float32)
        if d.ndim != 2 or not np.isfinite(d).all() or d.size == 0:
            raise InputError(f"density map '{density.name}': expected a finite HxW array")
        torch = import_torch()
        from plugins.density import ldm_nets

        if cfg.threads > 0:
            torch.set_num_threads(int(cfg.threads))
        device = self._device()
        ae, unet, schedule, meta = cached_models(cfg.weights or default_weights(), device)
        peak = float(d.max())
        if peak <= 0:
            raise InputError(f"density map '{density.name}' is empty; nothing to denoise")
        h, w = d.shape
        ph, pw = -h % MULTIPLE, -w % MULTIPLE
        x = np.pad(d / peak, ((0, ph), (0, pw)))
        with torch.no_grad():
            t = torch.from_numpy(np.ascontiguousarray(x))[None, None].to(device)
            z_in = ae.encode(t)
            cond_scale, diff_scale = meta["scales"]
            gen = torch.Generator().manual_seed(int(cfg.seed))
            z_d = ldm_nets.sample_difference(unet, schedule, z_in * cond_scale, cfg.steps,
                                             gen) / diff_scale
            out = ae.decode(z_in - z_d)
            if cfg.strength == 1.0 and cfg.correction == "both":  # as before, to the last bit
                if cfg.output == "residual":
                    out = t + out - ae.decode(z_in)
            else:
                c = out - (ae.decode(z_in) if cfg.output == "residual" else t)
                if cfg.correction != "both":
                    c = c.clamp(max=0.0) if cfg.correction == "remove" else c.clamp(min=0.0)
                out = t + cfg.strength * c
            out = out[0, 0, :h, :w].float().cpu().numpy()
        out = finish_map(out, d, cfg.zero_below, cfg.fill_above)
        return dataclasses.replace(density, density=out, origin=list(density.origin),
                                   scale=list(density.scale))
