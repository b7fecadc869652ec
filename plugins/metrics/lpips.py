"""LPIPS (Zhang et al. 2018, AlexNet variant) from local weight files only.

The `lpips` PyPI package needs torchvision, whose PyPI build does not import beside this machine's
torch, and downloads its backbone on first use; so the network is written here in torch (the five
AlexNet conv layers, the LPIPS input scaling, unit-normalised features, squared differences,
linear 1x1 heads, spatial mean, sum over layers). Weights come only from files the user names:
without them the metric is reported unavailable, never computed with random weights.
"""

from __future__ import annotations

import os
import re

import numpy as np

from engine.artifacts import Metrics
from engine.errors import ConfigError, InputError
from engine.stages import Metric
from plugins.metrics import LpipsConfig
from plugins.metrics.inputs import image_of, mask_of, same_shape

# (torchvision index of the conv layer, in channels, out channels, kernel, stride, padding)
ALEX_CONVS = ((0, 3, 64, 11, 4, 2), (3, 64, 192, 5, 1, 2), (6, 192, 384, 3, 1, 1),
              (8, 384, 256, 3, 1, 1), (10, 256, 256, 3, 1, 1))
SHIFT = (-0.030, -0.088, -0.188)
SCALE = (0.458, 0.448, 0.450)
_CONV_KEY = re.compile(r"(?:^|\.)(?:features|slice\d)\.(\d+)\.(weight|bias)$")
_HEAD_KEY = re.compile(r"(?:^|\.)lin(\d)\.model\.1\.weight$")


def _load_state(path: str, key: str) -> dict:
    if not os.path.isfile(path):
        raise ConfigError(f"lpips: {key}='{path}' does not exist; give the local weight file "
                          f"(or unset {key} to report LPIPS as unavailable)")
    import torch

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - torch's own message goes into ours
        raise InputError(f"lpips: cannot read {key}='{path}' as a torch state dict: "
                         f"{type(err).__name__}: {err}") from err
    if isinstance(state, dict) and "state_dict" in state and isinstance(state["state_dict"], dict):
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise InputError(f"lpips: {key}='{path}' holds a {type(state).__name__}, not a state dict")
    return state


class LpipsNet:
    """AlexNet features + LPIPS heads, built from state dicts (torchvision or LPIPS key names)."""

    def __init__(self, backbone: dict, heads: dict, source: str):
        import torch

        convs = {}
        for k, v in backbone.items():
            m = _CONV_KEY.search(k)
            if m:
                convs[(int(m.group(1)), m.group(2))] = v.float()
        self.layers = []
        for idx, cin, cout, ksize, stride, pad in ALEX_CONVS:
            w, b = convs.get((idx, "weight")), convs.get((idx, "bias"))
            if w is None or b is None or tuple(w.shape) != (cout, cin, ksize, ksize):
                raise InputError(f"lpips: {source} lacks AlexNet conv layer features.{idx} "
                                 f"({cout}x{cin}x{ksize}x{ksize}); is it an AlexNet file?")
            self.layers.append((w, b, stride, pad))
        self.heads = {}
        for k, v in heads.items():
            m = _HEAD_KEY.search(k)
            if m:
                self.heads[int(m.group(1))] = v.float()
        for i, (_, _, cout, _, _, _) in enumerate(ALEX_CONVS):
            h = self.heads.get(i)
            if h is None or tuple(h.shape) != (1, cout, 1, 1):
                raise ConfigError(f"lpips: no linear head lin{i} (1x{cout}x1x1) in the weight "
                                  "files; set heads_path to the lpips wheel's weights/v0.1/alex.pth")
        self.shift = torch.tensor(SHIFT).view(1, 3, 1, 1)
        self.scale = torch.tensor(SCALE).view(1, 3, 1, 1)

    def layer_maps(self, a: np.ndarray, b: np.ndarray):
        """Per-layer distance maps (1 x 1 x h_k x w_k) for two HxWx3 images in [0, 1]."""
        import torch
        import torch.nn.functional as F

        def prep(x):
            t = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32)).permute(2, 0, 1)[None]
            return (t * 2.0 - 1.0 - self.shift) / self.scale

        maps = []
        with torch.no_grad():
            fa, fb = prep(a), prep(b)
            for i, (w, bias, stride, pad) in enumerate(self.layers):
                if i in (1, 2):  # AlexNet max-pools before conv2 and conv3
                    fa, fb = F.max_pool2d(fa, 3, 2), F.max_pool2d(fb, 3, 2)
                fa = F.relu(F.conv2d(fa, w, bias, stride, pad))
                fb = F.relu(F.conv2d(fb, w, bias, stride, pad))
                na = fa / (fa.pow(2).sum(1, keepdim=True).sqrt() + 1e-10)
                nb = fb / (fb.pow(2).sum(1, keepdim=True).sqrt() + 1e-10)
                maps.append(F.conv2d((na - nb) ** 2, self.heads[i]))
        return maps

    def distance(self, a: np.ndarray, b: np.ndarray, mask: np.ndarray | None = None) -> float:
        """LPIPS: sum over layers of the spatial mean; with a mask, each layer's map is upsampled
        (bilinear) to the image size and averaged over the masked pixels."""
        import torch.nn.functional as F

        total = 0.0
        for m in self.layer_maps(a, b):
            if mask is None:
                total += float(m.mean())
            else:
                up = F.interpolate(m, size=a.shape[:2], mode="bilinear", align_corners=False)
                total += float(up[0, 0].numpy()[mask].mean())
        return total


class Lpips(Metric):
    """prediction/reference: HxWx3 float images in [0, 1] (or Frame/Panorama); mask: HxW bool.
    Value `lpips` (lower is more similar); unavailable unless `backbone_path` is set."""

    Config = LpipsConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        self._net = None
        if self.config.backbone_path:  # fail at start-up, not at the first frame, on a bad path
            self._net = self.network()

    def network(self) -> LpipsNet:
        if self._net is None:
            c = self.config
            backbone = _load_state(c.backbone_path, "backbone_path")
            heads = _load_state(c.heads_path, "heads_path") if c.heads_path else backbone
            self._net = LpipsNet(backbone, heads, f"backbone_path='{c.backbone_path}'")
        return self._net

    def compute(self, prediction, reference, mask=None) -> Metrics:
        if not self.config.backbone_path:
            return Metrics(unavailable={
                "lpips": "no backbone weights: set lpips.backbone_path (and heads_path) to local "
                         "files; LPIPS is never computed with random weights"})
        pred = image_of(prediction, "lpips prediction")
        ref = image_of(reference, "lpips reference")
        same_shape(pred, ref, "lpips")
        if pred.shape[2] != 3:
            raise InputError(f"lpips: expected RGB images, got {pred.shape[2]} channels")
        m = None if mask is None else mask_of(mask, ref.shape[:2], "lpips")
        if m is not None and not m.any():
            return Metrics(unavailable={"lpips": "the mask selects no pixel"})
        return Metrics(values={"lpips": self.network().distance(pred, ref, m)})

    def example_inputs(self) -> tuple:
        from plugins.metrics.image import _example_images

        return _example_images(64, 64)
