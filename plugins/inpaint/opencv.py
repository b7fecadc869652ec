"""OpenCV inpainting (Telea / Navier-Stokes) as the classical baseline inpainter."""

from __future__ import annotations

import cv2
import numpy as np

from engine.artifacts import Frame, InpaintRequest
from engine.errors import ConfigError, InputError
from engine.stages import Inpainter
from plugins.inpaint import OpenCVInpaintConfig

METHODS = {"telea": cv2.INPAINT_TELEA, "ns": cv2.INPAINT_NS}


class OpenCVInpainter(Inpainter):
    """See plugins.inpaint.OpenCVInpaintConfig."""

    Config = OpenCVInpaintConfig

    def inpaint(self, request: InpaintRequest) -> list[Frame]:
        c = self.config
        view = request.view
        if view.mask is None:
            raise InputError("inpainter/opencv: the view has no mask (True = pixels to generate)")
        if c.method not in ("telea", "ns", "both"):
            raise ConfigError(f"inpainter.method={c.method!r}; use telea, ns or both")
        mask = view.mask.astype(np.uint8) * 255
        img = (np.clip(view.image, 0, 1) * 255 + 0.5).astype(np.uint8)
        out = []
        for k in range(max(1, int(request.candidates))):
            name = c.method if c.method != "both" else ("telea", "ns")[k % 2]
            radius = float(c.radius + c.radius_step * (k // (2 if c.method == "both" else 1)))
            filled = cv2.inpaint(img, mask, radius, METHODS[name]).astype(np.float32) / 255.0
            depth = None
            if view.depth is not None:
                d = np.where(view.mask, 0, view.depth).astype(np.float32)
                d_mask = ((d <= 0) | view.mask).astype(np.uint8) * 255
                depth = cv2.inpaint(d, d_mask, radius, METHODS[name]).astype(np.float32)
                depth = np.where(view.mask, depth, view.depth).astype(np.float32)
            out.append(Frame(np.where(view.mask[..., None], filled, view.image).astype(np.float32),
                             view.camera, view.pose.copy(), depth=depth, mask=view.mask.copy(),
                             name=f"{request.region or view.name}/opencv{k}-{name}-r{radius:g}"))
        return out
