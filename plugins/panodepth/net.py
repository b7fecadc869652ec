"""The `net` panoramic depth plugin: the project's gravity-aware U-Net (engine/gravity_net.py, at
the architecture of net_model.py) with weights from `doorway train depth` (train_depth.py; its
wall head's from `doorway train walls`, train_walls.py).

The panorama is resized (area) to the working resolution the weights were trained at, the network
predicts metric range there, and the range is upsampled (bilinear, wrapping in longitude) back to
the panorama's size. With `layout` (default on) the walls are then snapped to the floor
boundary read at the camera's known height (net_layout.py: gravity-aware post-processing that
turns the network's bulging walls into vertical ones), by default at straight walls fitted to
the columns' wall feet (`layout_fit: polygon`, net_polygon.py). A weights file is a torch checkpoint
holding only tensors and plain values ({"format", "arch", "width", "state_dict"}), read with
`weights_only=True`; its JSON card sits next to it (same name, .json). torch is imported when
the plugin is built, never at package import: the core install has no torch.
"""

from __future__ import annotations

import importlib
import importlib.resources

import cv2
import numpy as np

from engine.artifacts import Panorama
from engine.errors import ConfigError, InputError
from engine.models import (file_sha256, import_torch as _import_torch, read_checkpoint,
                           resolve_device, torch_threads, write_checkpoint)
from engine.panorama_input import panorama_image, working_image
from engine.stages import PanoramaDepthEstimator, Trainable, TrainData, TrainReport
from plugins.panodepth import NetConfig

PLUGIN = "pano_depth 'net'"
FORMAT = "doorway.panodepth.net/1"
TRAIN_HINT = "run `doorway train depth out=DIR` and set pano_depth.weights=DIR/net.pt"


def import_torch():
    """torch, or one ConfigError line naming this plugin and how to install torch."""
    return _import_torch(PLUGIN)


WALL_FORMAT = "doorway.panodepth.walls/1"
WALL_HINT = ("run `doorway train walls out=DIR` and set pano_depth.wall_weights=DIR/walls.pt "
             "(or pano_depth.wall_head=false)")


def default_weights(name: str = "net.pt") -> str:
    """Path of weights shipped in the package (the depth network's, or `walls.pt`)."""
    return str(importlib.resources.files("plugins.panodepth") / "weights" / name)


def new_model(arch: dict | None = None):
    """A freshly initialised network (what `doorway train depth` trains)."""
    import_torch()
    from plugins.panodepth.net_model import new_network

    return new_network(arch)


def save_weights(model, path: str, width: int) -> None:
    """Write `model` (its architecture and float32 tensors) for `weights: path`."""
    write_checkpoint(model, path, FORMAT, PLUGIN, width=int(width))


def load_weights(path: str, device: str = "cpu"):
    """(model in eval mode on `device`, trained working width); one InputError line for a missing
    or unreadable file."""
    def build(ckpt):
        model = new_model(ckpt["arch"])
        model.load_state_dict(ckpt["state_dict"])
        return model, int(ckpt["width"])

    model, width = read_checkpoint(path, FORMAT, PLUGIN, TRAIN_HINT, build)
    return model.to(device).eval(), width


def new_wall_head(arch: dict | None = None):
    """A freshly initialised wall head (what `doorway train walls` trains)."""
    import_torch()
    from plugins.panodepth.net_walls_model import DEFAULT_WALL_ARCH, WallHead

    return WallHead(**{**DEFAULT_WALL_ARCH, **(arch or {})})


def save_wall_head(model, path: str, width: int, depth_weights_sha256: str) -> None:
    """Write a wall head for `wall_weights: path`, with the depth weights it was trained on (its
    inputs are that network's features)."""
    write_checkpoint(model, path, WALL_FORMAT, PLUGIN, width=int(width),
                     depth_weights_sha256=str(depth_weights_sha256))


def load_wall_head(path: str, device: str = "cpu"):
    """(head in eval mode, working width, sha256 of the depth weights it was trained on)."""
    def build(ckpt):
        model = new_wall_head(ckpt["arch"])
        model.load_state_dict(ckpt["state_dict"])
        return model, int(ckpt["width"]), str(ckpt["depth_weights_sha256"])

    model, width, sha = read_checkpoint(path, WALL_FORMAT, f"{PLUGIN} wall head", WALL_HINT, build)
    return model.to(device).eval(), width, sha


LAYOUT_FITS = ("polygon", "columns")


def fit_settings(cfg: NetConfig) -> dict:
    """The `polygon` layout fit's settings (plugins/panodepth/net_polygon.py) from the config."""
    votes = None if cfg.vote_band <= 0 else {"band": float(cfg.vote_band),
                                             "min_fraction": float(cfg.vote_min_fraction)}
    return {"tolerance": float(cfg.fit_tolerance), "min_columns": int(cfg.fit_min_columns),
            "votes": votes}


class NetPanoramaDepth(PanoramaDepthEstimator, Trainable):
    Config = NetConfig

    @classmethod
    def train(cls, cfg, data: TrainData) -> TrainReport:
        """`doorway train depth` (train_depth.py) or `doorway train walls` (train_walls.py), by
        the type of `cfg` (train_settings.py)."""
        from plugins.panodepth.train_settings import DepthTrainConfig, WallsTrainConfig

        modules = {DepthTrainConfig: "train_depth", WallsTrainConfig: "train_walls"}
        if type(cfg) not in modules:
            raise ConfigError(f"{PLUGIN} trains with DepthTrainConfig or WallsTrainConfig, "
                              f"not {type(cfg).__name__}")
        # by name: the trainers' code is not part of the inference results' cache key
        return importlib.import_module(f"plugins.panodepth.{modules[type(cfg)]}").train(cfg, data)

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        import_torch()
        cfg = self.config
        self.device = resolve_device(cfg.device, PLUGIN, "pano_depth.device")
        weights = cfg.weights or default_weights()
        self.model, trained_width = load_weights(weights, self.device)
        if cfg.layout_fit not in LAYOUT_FITS:
            raise ConfigError(f"pano_depth.layout_fit={cfg.layout_fit!r}: use one of "
                              f"{', '.join(LAYOUT_FITS)}")
        self.width = int(cfg.width or trained_width)
        if self.width % (2 * self.model.multiple):
            raise ConfigError(f"pano_depth.width={self.width}: must be a multiple of "
                              f"{2 * self.model.multiple} (the network halves it {self.model.levels} times)")
        self.wall_head = None
        if cfg.wall_head and cfg.layout:
            path = cfg.wall_weights or default_weights("walls.pt")
            self.wall_head, head_width, sha = load_wall_head(path, self.device)
            if sha != file_sha256(weights) or head_width != self.width:
                raise ConfigError(f"pano_depth.wall_weights '{path}' was trained on another depth "
                                  f"network or width than '{weights}' at {self.width}; retrain it "
                                  "with `doorway train walls depth_weights=...` or set "
                                  "pano_depth.wall_head=false")

    def estimate(self, panorama: Panorama) -> np.ndarray:
        return self.estimate_for_map(panorama)[0]

    def estimate_for_map(self, panorama: Panorama) -> tuple[np.ndarray, np.ndarray | None]:
        """(range, the pixels `drop_beyond` leaves out of the density map, or None): those keep
        their predicted range here, so the depth metrics still score them."""
        image = panorama_image(panorama)
        if self.wall_head is None:
            range_map = self.predict([image])[0]
            refine = None
        else:
            range_map, inputs = self.predict_with_inputs(image)
            refine = self.wall_refiner(inputs, range_map)
        if not self.config.layout:
            return range_map, None
        snapped = self.snap(range_map, panorama, refine=refine)
        if self.config.drop_beyond <= 0:
            return snapped, None
        # snap_walls zeroes the dropped points and nothing else
        dropped = (snapped == 0) & (range_map > 0)
        return np.where(dropped, range_map, snapped), dropped

    def predict_with_inputs(self, image: np.ndarray):
        """(range HxW float32 at the image's size, the wall head's image inputs 1 x C x h x w at
        the working size) from one pass of the network."""
        return self._infer(image, with_inputs=True)

    def wall_geometry(self, boundary: np.ndarray, fitted: np.ndarray,
                      range_map: np.ndarray) -> np.ndarray:
        """The wall head's geometric inputs, 2 x working width float32 metres: the fitted walls'
        and the floor boundary's distance per column (log-averaged over the columns of one
        working column). A column without a fitted wall takes the predicted range at the
        horizon, one without a boundary the fitted distance."""
        h = range_map.shape[0]
        horizon = range_map[h // 2 - 1: h // 2 + 1].mean(axis=0)
        fitted = np.where(np.isfinite(fitted), fitted, horizon)
        boundary = np.where(np.isfinite(boundary), boundary, fitted)
        logs = np.log(np.clip(np.stack([fitted, boundary]), 0.2, 30.0)).astype(np.float32)
        return np.exp(cv2.resize(logs, (self.width, 2), interpolation=cv2.INTER_AREA))

    def wall_refiner(self, inputs, range_map: np.ndarray):
        """The `refine` callback of net_layout.snap_walls: the wall head's distance per column,
        interpolated (in log distance, wrapping) back to the panorama's columns."""
        torch = import_torch()

        def refine(boundary: np.ndarray, fitted: np.ndarray) -> np.ndarray:
            geo = self.wall_geometry(boundary, fitted, range_map)
            with torch.inference_mode(), torch_threads(torch, int(self.config.threads)):
                log_d = self.wall_head(inputs, torch.from_numpy(geo)[None].to(self.device))
            return upsample_columns(log_d[0].double().cpu().numpy(), len(fitted))

        return refine

    def snap(self, range_map: np.ndarray, panorama: Panorama, refine=None) -> np.ndarray:
        """`range_map` with its walls snapped to the floor boundary (net_layout.py); the camera
        height comes from the pose (z above `floor_z`) or, with floor_z None, the prediction.
        `refine`: net_layout.snap_walls' wall-distance callback (the wall head)."""
        from plugins.panodepth.net_layout import snap_walls

        cfg = self.config
        height = None
        if cfg.floor_z is not None:
            pose = np.asarray(panorama.pose, np.float64) if panorama.pose is not None else None
            if pose is None or pose.shape != (4, 4):
                raise InputError(f"{panorama.name or 'panorama'}: pano_depth.layout needs the "
                                 "panorama's 4x4 pose (or set pano_depth.floor_z=null)")
            if abs(pose[2, 2]) < 0.999:  # not gravity aligned: no floor boundary to read
                return range_map
            height = float(pose[2, 3] - cfg.floor_z)
            if height <= 0:
                raise InputError(f"{panorama.name or 'panorama'}: camera {height:.2f} m above "
                                 f"the floor (pose z - pano_depth.floor_z={cfg.floor_z}); check "
                                 "the pose or set pano_depth.floor_z")
        return snap_walls(range_map, height, tolerance=cfg.floor_tolerance,
                          margin=cfg.wall_margin, image=np.asarray(panorama.image),
                          edge_window=np.radians(cfg.edge_window_deg),
                          median_columns=cfg.median_columns,
                          flatten_floor=cfg.flatten_floor, fit=cfg.layout_fit,
                          fit_settings=fit_settings(cfg), drop_beyond=cfg.drop_beyond,
                          refine=refine)[0]

    def predict(self, images: list[np.ndarray]) -> list[np.ndarray]:
        """Range (HxW float32 metres) of each HxWx3 float32 RGB equirect image (any sizes)."""
        return [self._infer(image, with_inputs=False)[0] for image in images]

    def _infer(self, image: np.ndarray, with_inputs: bool):
        """The network on one image at its working size, the range upsampled back (and the wall
        head's inputs, or None)."""
        from engine.gravity_net import upsample_range
        from plugins.panodepth.net_walls_model import head_inputs

        torch = import_torch()
        h, w = image.shape[:2]
        with torch.inference_mode(), torch_threads(torch, int(self.config.threads)):
            x = working_image(image, self.width)
            t = torch.from_numpy(x).permute(2, 0, 1)[None].to(self.device)
            lowres, inputs = head_inputs(self.model, t) if with_inputs else (self.model(t), None)
            r = upsample_range(lowres, h, w)[0].float().cpu().numpy().astype(np.float32)
        return r, inputs

def upsample_columns(log_values: np.ndarray, width: int) -> np.ndarray:
    """exp of per-column log values (n) linearly interpolated to `width` columns, wrapping in
    longitude (column centres at (i + 0.5) / n of the turn)."""
    n = len(log_values)
    x = (np.arange(width) + 0.5) / width * n - 0.5
    return np.exp(np.interp(x, np.arange(n), log_values, period=n))
