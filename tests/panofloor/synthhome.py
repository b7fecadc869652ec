"""A tiny closed-form ray caster for test homes: thin vertical walls (2D segments with door and
window holes), a floor and a ceiling inside the rooms, and axis-aligned clutter boxes. It lets the
panofloor tests build panoramas whose range is known exactly, without any scene plugin."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from matplotlib.path import Path

from engine import geometry
from engine.artifacts import Floorplan, Opening, Panorama, Room, SceneData


@dataclass
class Wall:
    p0: np.ndarray
    p1: np.ndarray
    holes: list[tuple[float, float, float, float]] = field(default_factory=list)  # s0, s1 (m), z0, z1


@dataclass
class Home:
    rooms: list[np.ndarray]
    walls: list[Wall]
    openings: list[Opening]
    boxes: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    height: float = 2.8

    def floorplan(self) -> Floorplan:
        clutter = [np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
                   for lo, hi in self.boxes]
        return Floorplan([Room(np.asarray(r, float), i) for i, r in enumerate(self.rooms)],
                         list(self.openings), clutter, wall_thickness=0.0)


def cast(home: Home, position, width: int, yaw: float = 0.0) -> np.ndarray:
    """Range panorama (H x 2H float32) at `position` (x, y, z), rotated by `yaw` about z."""
    h = width // 2
    pose = geometry.yaw_pose(np.asarray(position, float), yaw)
    d = geometry.equirect_rays(width, h).reshape(-1, 3) @ pose[:3, :3].T
    c = np.asarray(position, float)
    best = np.full(len(d), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        # floor and ceiling, only inside a room
        inside = [Path(np.asarray(r, float)) for r in home.rooms]
        for plane_z, sel in ((0.0, d[:, 2] < -1e-9), (home.height, d[:, 2] > 1e-9)):
            t = (plane_z - c[2]) / d[:, 2]
            hit = c[None, :2] + t[:, None] * d[:, :2]
            ok = sel & np.isfinite(t) & (t > 0)
            within = np.zeros(len(d), bool)
            for path in inside:
                within[ok] |= path.contains_points(hit[ok], radius=1e-6)
            best = np.where(ok & within & (t < best), t, best)
        for wall in home.walls:
            e = wall.p1 - wall.p0
            length = np.linalg.norm(e)
            denom = d[:, 0] * e[1] - d[:, 1] * e[0]
            w = wall.p0 - c[:2]
            t = (w[0] * e[1] - w[1] * e[0]) / denom
            s = (w[0] * d[:, 1] - w[1] * d[:, 0]) / denom
            z = c[2] + t * d[:, 2]
            ok = (np.abs(denom) > 1e-12) & (t > 1e-6) & (s >= 0) & (s <= 1) & (z >= 0) & (z <= home.height)
            for s0, s1, z0, z1 in wall.holes:
                ok &= ~((s * length >= s0) & (s * length <= s1) & (z > z0) & (z < z1))
            best = np.where(ok & (t < best), t, best)
        for lo, hi in home.boxes:
            t0 = (np.asarray(lo)[None] - c[None]) / d
            t1 = (np.asarray(hi)[None] - c[None]) / d
            tmin = np.nanmax(np.minimum(t0, t1), axis=1)
            tmax = np.nanmin(np.maximum(t0, t1), axis=1)
            ok = (tmax >= tmin) & (tmin > 0)
            best = np.where(ok & (tmin < best), tmin, best)
    best[~np.isfinite(best)] = 0.0
    return best.reshape(h, width).astype(np.float32)


def grid_home(cols: int = 2, rows: int = 2, cell=(4.0, 3.0), door: float = 0.9,
              window: float = 1.2, clutter: bool = True) -> Home:
    """Rectangular rooms on a grid; a door in every interior wall, a window in every outer wall."""
    cw, ch = cell
    rooms = [np.array([[i * cw, j * ch], [(i + 1) * cw, j * ch], [(i + 1) * cw, (j + 1) * ch],
                       [i * cw, (j + 1) * ch]]) for j in range(rows) for i in range(cols)]
    walls, openings = [], []

    def add(p0, p1, kind, room_ids):
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        length = np.linalg.norm(p1 - p0)
        size = door if kind == "door" else window
        s0, s1 = (length - size) / 2, (length + size) / 2
        z0, z1 = (0.0, 2.1) if kind == "door" else (0.9, 2.1)
        walls.append(Wall(p0, p1, [(s0, s1, z0, z1)]))
        u = (p1 - p0) / length
        openings.append(Opening(np.stack([p0 + s0 * u, p0 + s1 * u]), kind, room_ids, [z0, z1]))

    rid = lambda i, j: j * cols + i  # noqa: E731
    for j in range(rows + 1):  # horizontal walls
        for i in range(cols):
            inner = 0 < j < rows
            add((i * cw, j * ch), ((i + 1) * cw, j * ch), "door" if inner else "window",
                [rid(i, j - 1), rid(i, j)] if inner else [rid(i, min(j, rows - 1))])
    for i in range(cols + 1):  # vertical walls
        for j in range(rows):
            inner = 0 < i < cols
            add((i * cw, j * ch), (i * cw, (j + 1) * ch), "door" if inner else "window",
                [rid(i - 1, j), rid(i, j)] if inner else [rid(min(i, cols - 1), j)])
    boxes = []
    if clutter:
        boxes = [(np.array([0.3, 0.3, 0.0]), np.array([1.3, 1.0, 0.8]))]
    return Home(rooms, walls, openings, boxes)


def scene_data(home: Home, width: int = 256, name: str = "testhome", yaw: float = 0.4) -> SceneData:
    """One panorama per room at its centroid (1.5 m high), with GT range and the floorplan."""
    panos = []
    for i, room in enumerate(home.rooms):
        c = np.asarray(room, float).mean(0) + np.array([0.35, -0.25])
        pos = np.array([c[0], c[1], 1.5])
        rng = cast(home, pos, width, yaw * i)
        image = np.repeat((rng / max(rng.max(), 1e-6))[..., None], 3, axis=2).astype(np.float32)
        panos.append(Panorama(image, geometry.yaw_pose(pos, yaw * i), depth=rng,
                              name=f"{name}/pano{i}", room_id=i))
    return SceneData(name, panoramas=panos, floorplan=home.floorplan())


# -- a scene source for flow tests ----------------------------------------------------------------

from dataclasses import dataclass as _dataclass  # noqa: E402

from engine.stages import SceneSource  # noqa: E402


@_dataclass
class GridHomeConfig:
    """A grid home from the closed-form caster (tests only)."""

    seed: int = 0
    """Selects the grid: 2x1 rooms for even seeds, 2x2 for odd ones."""
    width: int = 128
    """Panorama width."""
    broken: str = ""
    """'' | 'no_pose' | 'outside' | 'narrow': make the capture unusable in that way."""


class GridHomeSource(SceneSource):
    Config = GridHomeConfig

    def load(self) -> SceneData:
        cfg = self.config
        home = grid_home(cols=2, rows=1 + cfg.seed % 2)
        data = scene_data(home, cfg.width, name=f"grid{cfg.seed}")
        if cfg.broken == "no_pose":
            data.panoramas[1].pose = None
        elif cfg.broken == "outside":
            data.panoramas[0].pose = geometry.yaw_pose(np.array([-5.0, -5.0, 1.5]))
        elif cfg.broken == "narrow":
            data.panoramas[0].image = data.panoramas[0].image[:, : cfg.width // 3]
        return data


# -- exact range as a deterministic depth plugin, and the caster as a renderer ---------------------

from engine.stages import PanoramaDepthEstimator  # noqa: E402


@_dataclass
class ExactRangeConfig:
    """The panorama's own GT range (tests only)."""


class ExactRange(PanoramaDepthEstimator):
    Config = ExactRangeConfig

    def estimate(self, panorama: Panorama) -> np.ndarray:
        return np.asarray(panorama.depth, np.float32).copy()


class CastRenderer:
    """`render_panorama(scene, width, pose)` of a Home by the closed-form caster (scene ignored)."""

    def __init__(self, home: Home):
        self.home = home

    def render_panorama(self, scene, width: int, pose: np.ndarray) -> Panorama:
        pose = np.asarray(pose, float)
        yaw = float(np.arctan2(pose[1, 0], pose[0, 0]))
        rng = cast(self.home, pose[:3, 3], width, yaw)
        image = np.repeat((rng / max(rng.max(), 1e-6))[..., None], 3, axis=2).astype(np.float32)
        return Panorama(image, geometry.yaw_pose(pose[:3, 3], yaw), depth=rng)


@_dataclass
class LeaveOutRowsConfig:
    """The exact range, with the top `rows` image rows left out of the density map (tests only)."""
    rows: int = 0


class LeaveOutRows(ExactRange):
    Config = LeaveOutRowsConfig

    def estimate_for_map(self, panorama: Panorama):
        out = np.zeros(np.shape(panorama.depth), bool)
        out[:self.config.rows] = True
        return self.estimate(panorama), (out if self.config.rows else None)
