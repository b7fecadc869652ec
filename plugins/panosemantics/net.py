"""The `net` panorama labeller: plugins/panosemantics/net_model.py with weights from `doorway
train semantics` (train.py). The panorama is resized (area) to the working resolution the weights were
trained at; the class scores are upsampled (bilinear, wrapping in longitude) to the panorama's
size and the best class is the label. A weights file is a torch checkpoint holding only tensors
and plain values ({"format", "arch", "width", "classes", "state_dict"}), read with
`weights_only=True`; its JSON card sits next to it. torch is imported when the plugin is built.
"""

from __future__ import annotations

import importlib
import importlib.resources

import numpy as np

from engine.artifacts import SEM, Panorama
from engine.errors import ConfigError
from engine.models import import_torch as _import_torch
from engine.models import read_checkpoint, resolve_device, torch_threads, write_checkpoint
from engine.panorama_input import panorama_image, working_image
from engine.stages import PanoramaSemantics, Trainable, TrainData, TrainReport
from plugins.panosemantics import NetSemanticsConfig

PLUGIN = "pano_semantics 'net'"
FORMAT = "doorway.panosemantics.net/1"
TRAIN_HINT = "run `doorway train semantics out=DIR` and set pano_semantics.weights=DIR/semantics.pt"


def import_torch():
    """torch, or one ConfigError line naming this plugin and how to install torch."""
    return _import_torch(PLUGIN)


def default_weights() -> str:
    return str(importlib.resources.files("plugins.panosemantics") / "weights" / "net.pt")


def new_model(arch: dict | None = None):
    """A freshly initialised network (what `doorway train semantics` trains)."""
    import_torch()
    from plugins.panosemantics.net_model import DEFAULT_ARCH, GravitySegNet

    return GravitySegNet(**{**DEFAULT_ARCH, **(arch or {})})


def class_names() -> tuple[str, ...]:
    """The network's classes, in output order (SEM names, plus `other`)."""
    from plugins.panosemantics.net_model import CLASSES

    return tuple(CLASSES)


def save_weights(model, path: str, width: int) -> None:
    from plugins.panosemantics.net_model import CLASSES

    write_checkpoint(model, path, FORMAT, PLUGIN, width=int(width), classes=list(CLASSES))


def load_weights(path: str, device: str = "cpu"):
    """(model in eval mode, trained working width, class names); one InputError line for a
    missing or unreadable file."""
    def build(ckpt):
        classes = [str(c) for c in ckpt["classes"]]
        unknown = [c for c in classes if c != "other" and c not in SEM]
        if unknown:
            raise ValueError(f"unknown classes {unknown}")
        model = new_model(ckpt["arch"])
        model.load_state_dict(ckpt["state_dict"])
        return model, int(ckpt["width"]), classes

    model, width, classes = read_checkpoint(path, FORMAT, PLUGIN, TRAIN_HINT, build)
    return model.to(device).eval(), width, classes


class NetSemantics(PanoramaSemantics, Trainable):
    Config = NetSemanticsConfig

    @classmethod
    def train(cls, cfg, data: TrainData) -> TrainReport:
        """`doorway train semantics` (train.py, settings train_settings.py)."""
        # by name: the trainer's code is not part of the labels' cache key
        return importlib.import_module("plugins.panosemantics.train").train(cfg, data)

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        import_torch()
        self.device = resolve_device(self.config.device, PLUGIN, "pano_semantics.device")
        self.model, trained_width, classes = load_weights(self.config.weights or default_weights(),
                                                          self.device)
        self.codes = np.array([SEM.get(c, SEM["none"]) for c in classes], np.uint8)
        self.width = int(self.config.width or trained_width)
        if self.width % (2 * self.model.multiple):
            raise ConfigError(f"pano_semantics.width={self.width}: must be a multiple of "
                              f"{2 * self.model.multiple}")

    def labels(self, panorama: Panorama) -> np.ndarray:
        return self.codes[self.scores(panorama_image(panorama)).argmax(0)]

    def scores(self, image: np.ndarray) -> np.ndarray:
        """Class scores (C x H x W float32 logits) of an HxWx3 RGB image at its own size."""
        from engine.gravity_net import upsample_range

        torch = import_torch()
        h, w = image.shape[:2]
        with torch.inference_mode(), torch_threads(torch, int(self.config.threads)):
            x = torch.from_numpy(working_image(image, self.width)).permute(2, 0, 1)[None].to(self.device)
            # each class's scores upsampled like a range map (bilinear, wrapping in longitude)
            return upsample_range(self.model(x)[0], h, w).float().cpu().numpy()
