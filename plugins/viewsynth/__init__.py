"""View synthesis plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass
from typing import Optional

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class ForwardWarpConfig:
    """Equirect forward warping with a z-buffer (PanoFloor Sec. 5.2's view-dependent renderer):
    every source pixel with range is back-projected, moved into the target panorama frame and
    reprojected; the nearest point wins each target pixel. A separate written-flag buffer marks
    disocclusions (a black pixel is not a hole); the holes are then filled by inpainting."""

    width: Optional[int] = ranged(None, "[2, inf)")
    """Output panorama width (height = width / 2). Unset: the source's width."""
    supersample: int = ranged(1, "[1, inf)")
    """Warp into a panorama this many times wider and area-average the written pixels down
    (anti-aliasing: +0.5 dB PSNR at 0.25 m for 2, at ~3x the warp time; the panofloor preset uses 2)."""
    max_footprint: int = ranged(12, "[1, inf)")
    """Widest footprint (target columns and rows) a magnified source pixel writes: near the
    poles and on surfaces the camera moves towards one source pixel covers several target pixels.
    1: nearest pixel only (cracks everywhere the view magnifies)."""
    crack_passes: int = ranged(2, "[0, inf)")
    """Passes of crack filling before inpainting: an unwritten pixel with >= 5 written
    8-neighbours takes their mean colour and nearest range. Cracks are resampling gaps of a
    magnified surface, not disocclusions, so they leave the mask (0: off)."""
    fill: str = "telea"
    """Hole filling: telea | ns (cv2.inpaint methods) | none (holes stay black)."""
    inpainter: Optional[str] = None
    """Name of an inpainter plugin to fill the holes instead of `fill` (e.g. a learned one); the
    panorama is passed as a Frame whose mask is the hole mask."""
    radius: float = ranged(3.0, "(0, inf)")
    """cv2.inpaint radius in pixels (of the downscaled copy)."""
    inpaint_downscale: int = ranged(4, "[1, inf)")
    """Inpaint a copy this many times smaller and upsample the fill (1: full resolution, ~15x
    slower at 512x256 for a smooth fill that looks the same)."""
    seed: int = ranged(0, "[0, inf)")
    """Seed handed to an inpainter plugin."""


SPECS: list = [
    PluginSpec(
        name="forward_warp",
        stage="view_synth",
        config=ForwardWarpConfig,
        target="plugins.viewsynth.forward_warp.ForwardWarp",
        description="Equirect forward warping (z-buffer, written flags) + OpenCV hole inpainting",
        test_overrides={},
    ),
]
