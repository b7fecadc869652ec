"""Upsampler plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass

from engine.registry import PluginSpec


@dataclass
class BicubicConfig:
    """Bicubic interpolation (cv2.resize INTER_CUBIC), the default upsampler; learned
    super-resolution (Real-ESRGAN and the like) plugs in through the same contract."""

    wrap: bool = True
    """Treat the image as an equirect panorama: pad a few columns across the seam before resizing
    so the left and right edges stay continuous."""


SPECS: list = [
    PluginSpec("bicubic", "upsampler", BicubicConfig, "plugins.upsample.bicubic.Bicubic",
               "Bicubic upsampling (cv2.resize), seam-aware for equirect images"),
]
