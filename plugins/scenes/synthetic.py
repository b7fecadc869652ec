"""The `synthetic` scene source: a procedural room or home, its ground truth and its captures.

Pipeline (each step seeded from `config.seed`, in this order, so a seed always gives the same
scene): layout (rooms, doors, windows) -> architecture mesh + floorplan -> furniture, posters,
rugs, lamps -> lighting -> captures rendered with the configured renderer plugin (hand-held
RGB-D sequences and panoramas, with depth, semantic and space labels).
"""

from __future__ import annotations

import numpy as np

from engine.artifacts import FrameSequence, PinholeCamera, Scene, SceneData
from engine.errors import ConfigError
from engine.geometry import intrinsics_from_fov
from engine.registry import registry
from engine.scene_ops import merge_meshes
from engine.stages import SceneSource
from plugins.scenes import SyntheticConfig
from plugins.scenes.build import build_architecture
from plugins.scenes.capture import panorama_positions, trajectory
from plugins.scenes.furnish import furnish
from plugins.scenes.layout import generate_layout
from plugins.scenes.styles import STYLES, MaterialBank, lighting_for


def _range(cfg_name: str, value, positive: bool = True) -> None:
    if len(value) != 2 or value[0] > value[1] or (positive and value[0] <= 0):
        raise ConfigError(f"synthetic: {cfg_name}={list(value)} must be [min, max] with "
                          f"0 < min <= max (metres)")


def validate(cfg) -> None:
    """One clear line for every impossible setting."""
    if cfg.kind not in ("room", "home"):
        raise ConfigError(f"synthetic: kind='{cfg.kind}' is unknown; use 'room' or 'home'")
    if cfg.style not in STYLES:
        raise ConfigError(f"synthetic: style='{cfg.style}' is unknown; styles: {', '.join(STYLES)}")
    _range("room_size", cfg.room_size)
    _range("height", cfg.height)
    _range("door_width", cfg.door_width)
    if cfg.room_size[0] < 1.5:
        raise ConfigError(f"synthetic: room_size min {cfg.room_size[0]} m is too small for a "
                          "room a camera can stand in; use >= 1.5")
    if cfg.height[0] < 2.2:
        raise ConfigError(f"synthetic: height min {cfg.height[0]} m is below a door's height; use >= 2.2")
    if not 0.02 <= cfg.wall_thickness <= 0.5:
        raise ConfigError(f"synthetic: wall_thickness={cfg.wall_thickness} must be in [0.02, 0.5] m")
    if cfg.kind == "home" and not 1 <= cfg.rooms <= 12:
        raise ConfigError(f"synthetic: rooms={cfg.rooms} must be between 1 and 12 for a home")
    if cfg.kind == "home" and cfg.door_width[1] > cfg.room_size[0] - 2 * (0.25 + cfg.wall_thickness):
        raise ConfigError(f"synthetic: door_width max {cfg.door_width[1]} m does not fit walls of "
                          f"{cfg.room_size[0]} m; lower door_width or raise room_size")
    for key in ("slanted_walls", "extra_doors"):
        if not 0.0 <= getattr(cfg, key) <= 1.0:
            raise ConfigError(f"synthetic: {key}={getattr(cfg, key)} is a probability in [0, 1]")
    for key in ("clutter", "windows", "posters"):
        if getattr(cfg, key) < 0:
            raise ConfigError(f"synthetic: {key}={getattr(cfg, key)} must be >= 0")
    seq, pano = cfg.sequences, cfg.panoramas
    if seq.count < 0 or seq.frames < 1 or seq.width < 8 or seq.height < 8:
        raise ConfigError(f"synthetic: sequences (count={seq.count}, frames={seq.frames}, "
                          f"{seq.width}x{seq.height}) need count >= 0, frames >= 1, size >= 8 px")
    if not 10.0 <= seq.hfov <= 170.0:
        raise ConfigError(f"synthetic: sequences.hfov={seq.hfov} is in degrees and must be in [10, 170]")
    _range("sequences.path_length", seq.path_length, positive=False)
    if pano.per_room < 0 or pano.width < 8 or pano.width % 2:
        raise ConfigError(f"synthetic: panoramas.per_room={pano.per_room} must be >= 0 and "
                          f"panoramas.width={pano.width} an even number >= 8")
    _range("panoramas.camera_height", pano.camera_height)


class SyntheticScene(SceneSource):
    """See plugins.scenes.SyntheticConfig for the settings."""

    Config = SyntheticConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        self.config.__post_init__()
        validate(self.config)

    def build_scene(self) -> tuple[Scene, list]:
        """The scene alone (no captures) and its clutter footprints."""
        cfg = self.config
        rng = np.random.default_rng(cfg.seed)
        layout = generate_layout(rng, cfg)
        bank = MaterialBank(rng)
        arch, floorplan, _mats = build_architecture(layout, cfg.style, bank)
        extra, footprints, lamps = furnish(layout, cfg.style, bank, cfg.clutter, cfg.posters)
        floorplan.clutter = [np.asarray(f, np.float64) for f in footprints]
        lighting = lighting_for(rng, cfg.style, lamps)
        name = cfg.name or f"synthetic-{cfg.kind}-{cfg.style}-{cfg.seed}"
        scene = Scene(name=name, mesh=merge_meshes([arch] + extra), materials=bank.materials,
                      lighting=lighting, floorplan=floorplan, style=cfg.style, seed=cfg.seed)
        return scene, footprints

    def load(self) -> SceneData:
        cfg = self.config
        scene, footprints = self.build_scene()
        rng = np.random.default_rng([cfg.seed, 1])  # captures: their own stream
        from shapely.geometry import Polygon

        rooms = [Polygon(r.polygon) for r in scene.floorplan.rooms]
        sequences, panoramas = [], []
        renderer = None
        if cfg.sequences.count or cfg.panoramas.per_room or cfg.panoramas.positions:
            renderer = registry().build("renderer", cfg.renderer)
        seq = cfg.sequences
        if seq.count:
            K = intrinsics_from_fov(seq.width, seq.height, np.radians(seq.hfov))
            camera = PinholeCamera(K, seq.width, seq.height)
            for i in range(seq.count):
                k = i % len(rooms)
                poses = trajectory(rng, rooms[k], footprints, seq.frames, seq.path_length)
                frames = []
                for j, pose in enumerate(poses):
                    f = renderer.render(scene, camera, pose)
                    f.name, f.timestamp = f"seq{i}_{j:04d}", j / seq.fps
                    frames.append(f)
                sequences.append(FrameSequence(frames, fps=seq.fps, poses_known=True,
                                               name=f"{scene.name}/seq{i}"))
        pano = cfg.panoramas
        positions = []
        if pano.positions:
            from engine.geometry import yaw_pose
            for p in pano.positions:
                z = p[2] if len(p) > 2 else float(np.mean(pano.camera_height))
                xy = np.array(p[:2], np.float64)
                room = next((k for k, r in enumerate(rooms) if r.contains(_pt(xy))), -1)
                positions.append((room, yaw_pose(np.array([xy[0], xy[1], z]), 0.0)))
        elif pano.per_room:
            for k, room in enumerate(rooms):
                for pose in panorama_positions(rng, room, footprints, pano.per_room,
                                               tuple(pano.camera_height), random_yaw=pano.random_yaw):
                    positions.append((k, pose))
        for n, (k, pose) in enumerate(positions):
            p = renderer.render_panorama(scene, pano.width, pose)
            p.name, p.room_id = f"pano{n:03d}_room{k}", k
            panoramas.append(p)
        meta = {"seed": cfg.seed, "kind": cfg.kind, "style": cfg.style,
                "rooms": len(rooms), "room_labels": [r.label for r in scene.floorplan.rooms],
                "triangles": int(len(scene.mesh.faces)), "materials": len(scene.materials),
                "depth": "pinhole z-depth, panorama range (metres, 0 invalid)"}
        return SceneData(name=scene.name, scene=scene, sequences=sequences, panoramas=panoramas,
                         floorplan=scene.floorplan, meta=meta)


def _pt(xy):
    from shapely.geometry import Point

    return Point(float(xy[0]), float(xy[1]))
