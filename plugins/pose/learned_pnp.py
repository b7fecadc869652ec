"""Learned-matcher frame localizer: kornia LoFTR (detector-free) or DISK + LightGlue produce the
2D-2D correspondences between query and anchor; the space-balanced, gated PnP is the same as
`sift_pnp`'s (plugins.pose.gated_pnp). Images are matched at a working resolution and the
matches scaled back to the frames' pixels (OpenCV convention: pixel centres at integers)."""

from __future__ import annotations

import copy
import os

import numpy as np

from engine.artifacts import Frame, Localization
from engine.errors import ConfigError, InputError
from engine.models import LazyModel, hub_offline, require, resolve_device, resolve_dtype
from engine.stages import FrameLocalizer
from plugins.pose import LearnedPnPConfig
from plugins.pose.gated_pnp import check_pair, gated_pnp

NAME = "localizer/learned_pnp"
MATCHERS = ("loftr", "disk_lightglue")
NAMED_WEIGHTS = {"loftr": ("indoor", "indoor_new", "outdoor"), "disk_lightglue": ("disk",)}
NAMED_FEATURE_WEIGHTS = ("depth", "epipolar")


def scale_to_frame(uv_work: np.ndarray, scale_xy: tuple[float, float], half_pixel_ref: bool) -> np.ndarray:
    """Working-resolution matches -> frame pixels (integer pixel centres). `half_pixel_ref`:
    the matcher reports positions where pixel (x, y) is centred at (x + 0.5, y + 0.5) (LoFTR)."""
    uv = np.asarray(uv_work, np.float64).reshape(-1, 2)
    cont = uv if half_pixel_ref else uv + 0.5  # continuous coordinates: pixel k spans [k, k + 1]
    return cont * np.asarray(scale_xy, np.float64) - 0.5


def working_size(width: int, height: int, resolution: int, multiple: int = 8) -> tuple[int, int]:
    s = 1.0 if resolution <= 0 else resolution / max(width, height)
    w = max(multiple, int(round(width * s / multiple)) * multiple)
    h = max(multiple, int(round(height * s / multiple)) * multiple)
    return w, h


def _state_dict(path: str, plugin: str, key: str) -> dict:
    import torch

    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001
        raise InputError(f"{plugin}: cannot read {key}={path}: {type(err).__name__}: "
                         f"{str(err).splitlines()[0][:200] if str(err) else ''}") from err
    for wrapper in ("state_dict", "extractor", "model"):
        if isinstance(ckpt, dict) and wrapper in ckpt and isinstance(ckpt[wrapper], dict):
            ckpt = ckpt[wrapper]
    return {k[len("matcher."):] if k.startswith("matcher.") else k: v for k, v in ckpt.items()}


class LearnedPnPLocalizer(FrameLocalizer):
    """See plugins.pose.LearnedPnPConfig."""

    Config = LearnedPnPConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        c = self.config
        if c.matcher not in MATCHERS:
            raise ConfigError(f"{NAME}: matcher={c.matcher!r}; use {' or '.join(MATCHERS)}")
        self._weights = self._check_weights(c.weights, NAMED_WEIGHTS[c.matcher], "localizer.weights")
        self._feature_weights = self._check_weights(c.feature_weights, NAMED_FEATURE_WEIGHTS,
                                                    "localizer.feature_weights") \
            if c.matcher == "disk_lightglue" else ""
        self._model = LazyModel(self._load)

    def _check_weights(self, value: str, names: tuple, key: str) -> str:
        """A local checkpoint path, or one of kornia's named checkpoints (downloaded by kornia only
        when downloads are allowed)."""
        if value in names:
            if hub_offline(self.config.local_files_only):
                raise InputError(f"{NAME}: {key}={value!r} is a kornia checkpoint that is downloaded "
                                 "on first use, but downloads are off (localizer.local_files_only=true "
                                 "or HF_HUB_OFFLINE=1); set localizer.local_files_only=false on a "
                                 f"machine with network, or {key}=/path/to/checkpoint")
            return value
        path = os.path.expanduser(str(value or ""))
        if not path or not os.path.isfile(path):
            raise InputError(f"{NAME}: {key}={value!r}: no such checkpoint file; give a local "
                             f"checkpoint or one of {', '.join(names)}")
        return os.path.abspath(path)

    def _load(self):
        kornia = require("kornia", NAME)
        import torch

        KF = kornia.feature
        c = self.config
        device = resolve_device(c.device, NAME, "localizer.device")
        dtype = resolve_dtype(c.dtype, device, NAME, "localizer.dtype")
        try:
            if c.matcher == "loftr":
                from kornia.feature.loftr.loftr import default_cfg

                cfg = _merge(copy.deepcopy(default_cfg), dict(c.model_config))
                if self._weights in NAMED_WEIGHTS["loftr"]:
                    net = KF.LoFTR(pretrained=self._weights, config=cfg)
                else:
                    net = KF.LoFTR(pretrained=None, config=cfg)
                    net.load_state_dict(_state_dict(self._weights, NAME, "localizer.weights"))
                nets = {"loftr": net}
            else:
                if self._feature_weights in NAMED_FEATURE_WEIGHTS:
                    disk = KF.DISK.from_pretrained(self._feature_weights)
                else:
                    disk = KF.DISK(desc_dim=int(c.model_config.get("desc_dim", 128)))
                    disk.load_state_dict(_state_dict(self._feature_weights, NAME, "localizer.feature_weights"))
                if self._weights == "disk":
                    glue = KF.LightGlue("disk")
                else:
                    conf = {k: v for k, v in dict(c.model_config).items() if k != "desc_dim"}
                    glue = KF.LightGlue(None, **{"input_dim": 128, **conf})
                    glue.load_state_dict(_state_dict(self._weights, NAME, "localizer.weights"))
                nets = {"disk": disk, "lightglue": glue}
        except (InputError, ConfigError):
            raise
        except Exception as err:  # noqa: BLE001 - download, architecture or key mismatch
            raise InputError(f"{NAME}: cannot build the {c.matcher} matcher with weights "
                             f"{c.weights!r}: {type(err).__name__}: "
                             f"{str(err).splitlines()[0][:200] if str(err) else ''}") from err
        for net in nets.values():
            net.to(device=device, dtype=dtype).eval()
        return nets, device, dtype, torch

    # matching -------------------------------------------------------------------------------
    def match(self, query: np.ndarray, anchor: np.ndarray):
        """(uv_query, uv_anchor, score) in frame pixels; score is lower-is-better (1 - confidence)."""
        nets, device, dtype, torch = self._model.get()
        c = self.config
        h0, w0 = query.shape[:2]
        w, h = working_size(w0, h0, int(c.resolution), 8 if c.matcher == "loftr" else 16)
        scale = (w0 / w, h0 / h)
        import cv2

        def tensor(img, gray):
            small = cv2.resize(np.clip(img, 0, 1).astype(np.float32), (w, h),
                               interpolation=cv2.INTER_AREA if w < w0 else cv2.INTER_LINEAR)
            arr = small.mean(axis=2, keepdims=True) if gray else small
            return torch.from_numpy(np.ascontiguousarray(arr.transpose(2, 0, 1)))[None].to(device, dtype)

        with torch.inference_mode():
            if c.matcher == "loftr":
                out = nets["loftr"]({"image0": tensor(query, True), "image1": tensor(anchor, True)})
                kq, ka, conf = out["keypoints0"], out["keypoints1"], out["confidence"]
                half = True
            else:
                fq, fa = (nets["disk"](tensor(img, False), n=int(c.max_keypoints),
                                       pad_if_not_divisible=True)[0] for img in (query, anchor))
                size = torch.tensor([[w, h]], device=device)
                out = nets["lightglue"]({
                    "image0": {"keypoints": fq.keypoints[None], "descriptors": fq.descriptors[None],
                               "image_size": size},
                    "image1": {"keypoints": fa.keypoints[None], "descriptors": fa.descriptors[None],
                               "image_size": size}})
                pairs, conf = out["matches"][0], out["scores"][0]
                kq, ka = fq.keypoints[pairs[:, 0]], fa.keypoints[pairs[:, 1]]
                half = False
            keep = conf >= float(c.min_confidence)
            kq, ka, conf = (t[keep].float().cpu().numpy() for t in (kq, ka, conf))
        return (scale_to_frame(kq, scale, half), scale_to_frame(ka, scale, half),
                1.0 - conf.astype(np.float64))

    def localize(self, query: Frame, anchor: Frame) -> Localization:
        check_pair("learned_pnp", query, anchor)
        uv_q, uv_a, score = self.match(query.image, anchor.image)
        if len(uv_q) < 6:
            return Localization(None, False, f"too few {self.config.matcher} matches ({len(uv_q)})",
                                matches=int(len(uv_q)))
        return gated_pnp(query, anchor, uv_q, uv_a, score, self.config)


def _merge(base: dict, extra: dict) -> dict:
    for k, v in extra.items():
        base[k] = _merge(dict(base.get(k, {})), v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return base


# -- test fixture -------------------------------------------------------------------------------

TINY_LOFTR = {"resnetfpn": {"initial_dim": 16, "block_dims": [16, 24, 32]},
              "coarse": {"d_model": 32, "d_ffn": 32, "nhead": 2, "layer_names": ["self", "cross"]},
              "fine": {"d_model": 16, "d_ffn": 16, "nhead": 2}}


def write_tiny_model(tmp_dir: str) -> dict:
    """Contract/test fixture: a tiny RANDOMLY INITIALISED LoFTR (narrow backbone, one self/cross
    pair) saved as a checkpoint under tmp_dir, with the architecture overrides that rebuild it.
    Its matches mean nothing; it exercises the plumbing only."""
    import torch
    from kornia.feature import LoFTR
    from kornia.feature.loftr.loftr import default_cfg

    path = os.path.join(tmp_dir, "tiny_loftr.ckpt")
    if not os.path.exists(path):
        torch.manual_seed(0)
        net = LoFTR(pretrained=None, config=_merge(copy.deepcopy(default_cfg), copy.deepcopy(TINY_LOFTR)))
        torch.save({"state_dict": net.state_dict()}, path)
    return {"matcher": "loftr", "weights": path, "model_config": copy.deepcopy(TINY_LOFTR),
            "device": "cpu", "resolution": 0}
