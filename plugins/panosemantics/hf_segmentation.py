"""transformers semantic-segmentation models as a panorama labeller: the model runs on the six
90-degree cube faces of the panorama (it was trained on perspective photos) and each equirect
pixel takes the label of the face pixel its ray hits (engine/cubemap.py's resampling, as the
`cubemap` depth plugin's). The model's own classes (ADE20K: door, windowpane, floor, ...) map to
engine SEM codes by name (`classes`).

Loading (device, dtype, local path or hub id, the optional package) is engine.models; the model
is loaded on the first panorama (a cache hit never pays for it)."""

from __future__ import annotations

import os

import numpy as np

from engine import geometry
from engine.artifacts import SEM, Panorama
from engine.cubemap import face_image, face_maps, face_rotations, stitch_nearest
from engine.errors import ConfigError
from engine.models import LazyModel, load_pretrained, require, resolve_device, resolve_dtype, resolve_model
from engine.stages import PanoramaSemantics
from plugins.panosemantics import HFSegmentationConfig

NAME = "pano_semantics/hf_segmentation"


def label_codes(id2label: dict, classes: dict[str, list[str]]) -> np.ndarray:
    """SEM code of each model label index: the first SEM class one of whose words appears in one
    of the label's `;`-separated names (case-insensitive), else `none`."""
    size = max(int(i) for i in id2label) + 1
    codes = np.full(size, SEM["none"], np.uint8)
    for i, label in id2label.items():
        names = [n.strip().lower() for n in str(label).split(";")]
        for sem, words in classes.items():
            if any(word.lower() in n for word in words for n in names):
                codes[int(i)] = SEM[sem]
                break
    return codes


class HFSegmentationSemantics(PanoramaSemantics):
    """See plugins.panosemantics.HFSegmentationConfig."""

    Config = HFSegmentationConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        unknown = sorted(set(self.config.classes) - set(SEM))
        if unknown:
            raise ConfigError(f"{NAME}: classes has {unknown}, which are not SEM classes; use "
                              f"some of {', '.join(SEM)}")
        # a missing local path fails here, at start, in one line; the weights load lazily
        self.source = resolve_model(self.config.model, NAME, "pano_semantics.model",
                                    self.config.local_files_only)
        self.rotations = face_rotations()
        self._model = LazyModel(self._load)

    def _load(self):
        require("transformers", NAME)
        from transformers import AutoImageProcessor, AutoModelForSemanticSegmentation

        device = resolve_device(self.config.device, NAME, "pano_semantics.device")
        dtype = resolve_dtype(self.config.dtype, device, NAME, "pano_semantics.dtype")
        model = load_pretrained(AutoModelForSemanticSegmentation.from_pretrained, self.source, NAME,
                                "pano_semantics.model")
        processor = load_pretrained(AutoImageProcessor.from_pretrained, self.source, NAME,
                                    "pano_semantics.model")
        model = model.to(device=device, dtype=dtype).eval()
        codes = label_codes(model.config.id2label, self.config.classes)
        return model, processor, device, dtype, codes

    def labels(self, panorama: Panorama) -> np.ndarray:
        import torch

        model, processor, device, dtype, codes = self._model.get()
        h, w = panorama.image.shape[:2]
        geometry.check_equirect_shape(h, w, panorama.name or "panorama")
        n = int(self.config.face_size) or max(8, h // 2)
        faces = {}
        for name, R in self.rotations.items():
            K, _, mx, my = face_maps(R, n, h, w)
            rgb = (face_image(panorama.image, mx, my) * 255.0 + 0.5).astype(np.uint8)
            pixels = processor(images=rgb, return_tensors="pt")["pixel_values"].to(device=device, dtype=dtype)
            with torch.inference_mode():
                logits = model(pixel_values=pixels).logits  # (1, C, h', w')
                logits = torch.nn.functional.interpolate(logits.float(), size=(n, n), mode="bilinear",
                                                         align_corners=False)
            faces[name] = codes[logits[0].argmax(0).cpu().numpy()]
        return stitch_nearest(faces, self.rotations, K, n, h, w)[0].astype(np.uint8)


def write_tiny_model(tmp_dir: str) -> dict:
    """Contract/test fixture: a tiny RANDOMLY INITIALISED SegFormer with ADE20K-style label names
    and its image processor, saved with save_pretrained under tmp_dir. Its outputs mean nothing;
    it exercises loading, the cube faces and the label mapping only. Returns the overrides."""
    import torch
    from transformers import SegformerConfig, SegformerForSemanticSegmentation, SegformerImageProcessor

    path = os.path.join(tmp_dir, "tiny_segformer")
    if not os.path.exists(os.path.join(path, "config.json")):
        torch.manual_seed(0)
        labels = {0: "wall", 1: "door;double;door", 2: "windowpane;window", 3: "floor;flooring"}
        cfg = SegformerConfig(num_channels=3, num_encoder_blocks=2, depths=[1, 1], sr_ratios=[2, 1],
                              hidden_sizes=[8, 16], patch_sizes=[7, 3], strides=[4, 2],
                              num_attention_heads=[1, 1], mlp_ratios=[2, 2], decoder_hidden_size=16,
                              num_labels=4, id2label=labels, label2id={v: k for k, v in labels.items()})
        SegformerForSemanticSegmentation(cfg).save_pretrained(path)
        SegformerImageProcessor(size={"height": 32, "width": 32}).save_pretrained(path)
        with open(os.path.join(path, "README.txt"), "w") as f:
            f.write("Random weights for tests: outputs are meaningless.\n")
    return {"model": path, "device": "cpu"}
