"""PSNR and SSIM restricted to a mask (scikit-image does the arithmetic)."""

from __future__ import annotations

import numpy as np
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from engine.artifacts import Metrics
from engine.stages import Metric
from plugins.metrics import PsnrConfig, SsimConfig
from plugins.metrics.inputs import image_of, mask_of, same_shape


def psnr(prediction, reference, mask=None, data_range: float = 1.0) -> float:
    """10 log10(data_range^2 / MSE), the MSE over all channels of the masked pixels."""
    pred, ref = image_of(prediction, "psnr prediction"), image_of(reference, "psnr reference")
    same_shape(pred, ref, "psnr")
    m = mask_of(mask, ref.shape[:2], "psnr")
    if not m.any():
        return float("nan")
    if np.array_equal(ref[m], pred[m]):  # skimage would divide by a zero MSE
        return float("inf")
    return float(peak_signal_noise_ratio(ref[m], pred[m], data_range=data_range))


def ssim(prediction, reference, mask=None, data_range: float = 1.0,
         gaussian_weights: bool = True) -> float:
    """Mean of the full-image SSIM map (averaged over channels) over the masked pixels."""
    pred, ref = image_of(prediction, "ssim prediction"), image_of(reference, "ssim reference")
    same_shape(pred, ref, "ssim")
    m = mask_of(mask, ref.shape[:2], "ssim")
    if not m.any():
        return float("nan")
    kwargs = dict(data_range=data_range, channel_axis=-1, full=True)
    if gaussian_weights:  # Wang et al. 2004: 11x11 Gaussian, sigma 1.5, population covariance
        kwargs.update(gaussian_weights=True, sigma=1.5, use_sample_covariance=False)
    _, smap = structural_similarity(ref, pred, **kwargs)
    return float(smap.mean(axis=-1)[m].mean())


class Psnr(Metric):
    """prediction/reference: HxWx3 float images in [0, 1] (or Frame/Panorama); mask: HxW bool,
    True = evaluated. Value `psnr` in dB (inf for identical images, nan for an empty mask)."""

    Config = PsnrConfig

    def compute(self, prediction, reference, mask=None) -> Metrics:
        value = psnr(prediction, reference, mask, self.config.data_range)
        if np.isnan(value):
            return Metrics(unavailable={"psnr": "the mask selects no pixel"})
        return Metrics(values={"psnr": value})

    psnr = staticmethod(psnr)

    def example_inputs(self) -> tuple:
        return _example_images()


class Ssim(Metric):
    """As Psnr; value `ssim` in [-1, 1]."""

    Config = SsimConfig

    def compute(self, prediction, reference, mask=None) -> Metrics:
        value = ssim(prediction, reference, mask, self.config.data_range,
                     self.config.gaussian_weights)
        if np.isnan(value):
            return Metrics(unavailable={"ssim": "the mask selects no pixel"})
        return Metrics(values={"ssim": value})

    ssim = staticmethod(ssim)

    def example_inputs(self) -> tuple:
        return _example_images()


def _example_images(h: int = 48, w: int = 64) -> tuple:
    """A textured reference, a noisier prediction and a mask of the left two thirds."""
    rng = np.random.default_rng(0)
    ref = rng.random((h, w, 3)).astype(np.float32)
    pred = np.clip(ref + 0.05 * rng.standard_normal(ref.shape), 0, 1).astype(np.float32)
    mask = np.zeros((h, w), bool)
    mask[:, : 2 * w // 3] = True
    return pred, ref, mask
