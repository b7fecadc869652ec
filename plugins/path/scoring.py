"""What every planner shares: the 2D obstacles of a floorplan, the disocclusion of a viewpoint,
door visibility and the path-quality numbers both planners report (so they compare alike).

Walls are the room outlines minus the door gaps (a rectangle across each door, as deep as the
wall is thick); clutter is the floorplan's clutter polygons grown by a margin. The disocclusion of
a viewpoint is the fraction of its panorama (between latitudes -60 and +60 degrees: the pole rows
of an equirect are magnified and always come out as cracks) that no point of the end panorama's
forward-warped depth lands on, on a coarse grid.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import LinearRing, LineString, MultiLineString, Polygon
from shapely.ops import unary_union

from engine import geometry
from engine.artifacts import CameraPath, Floorplan, GraphNode, Opening

BAND_DEG = 60.0


def walls_of(floorplan: Floorplan) -> shapely.Geometry:
    rings = [LinearRing(np.asarray(r.polygon, float)) for r in floorplan.rooms if len(r.polygon) >= 3]
    lines = unary_union(rings) if rings else MultiLineString()
    depth = max(float(floorplan.wall_thickness), 0.1) + 0.1
    gaps = [LineString(np.asarray(o.segment, float)).buffer(depth, cap_style="flat")
            for o in floorplan.openings if o.kind == "door"]
    return lines.difference(unary_union(gaps)) if gaps else lines


def clutter_of(floorplan: Floorplan, margin: float) -> shapely.Geometry | None:
    polys = [Polygon(np.asarray(c, float)) for c in floorplan.clutter if len(c) >= 3]
    polys = [p.buffer(0) if not p.is_valid else p for p in polys]
    if not polys:
        return None
    geom = unary_union(polys).buffer(margin)
    shapely.prepare(geom)
    return geom


def door_centre(door: Opening) -> np.ndarray:
    return np.asarray(door.segment, float).mean(0)


def door_normal(door: Opening, source_xy: np.ndarray) -> np.ndarray:
    """Unit normal of the door segment pointing away from the source's side."""
    seg = np.asarray(door.segment, float)
    d = seg[1] - seg[0]
    n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-9)
    return n if np.dot(door_centre(door) - source_xy[:2], n) >= 0 else -n


class CoarseView:
    """An end panorama's depth as world points, forward-warped to viewpoints on a coarse grid."""

    def __init__(self, range_map: np.ndarray, pose: np.ndarray, width: int):
        h, w = range_map.shape
        step = max(1, w // (2 * width))
        sub = np.ascontiguousarray(range_map[::step, ::step][: (w // step) // 2])
        points, _ = geometry.backproject_equirect(sub, pose)
        self.points = points.astype(np.float32)
        self._xyz = [np.ascontiguousarray(self.points[:, i]) for i in range(3)]  # hot loop: no strides
        self.width, self.height = width, width // 2
        band = np.radians(BAND_DEG)
        lat = np.pi / 2 - (np.arange(self.height) + 0.5) / self.height * np.pi
        self.rows = np.flatnonzero(np.abs(lat) <= band)
        self._band = slice(self.rows[0] * width, (self.rows[-1] + 1) * width) if len(self.rows) else slice(0, 0)

    def disocclusion(self, position: np.ndarray) -> float:
        c = np.asarray(position, np.float32)
        px, py, pz = self._xyz
        dx, dy, dz = px - c[0], py - c[1], pz - c[2]
        u = ((np.arctan2(dy, dx) + np.float32(np.pi)) * np.float32(self.width / (2 * np.pi))).astype(np.int32)
        dx *= dx
        dy *= dy
        dx += dy
        lat = np.arctan2(dz, np.sqrt(dx, out=dx))
        v = ((np.float32(np.pi / 2) - lat) * np.float32(self.height / np.pi)).astype(np.int32)
        # u in [0, width], v in [0, height]: the wrap and the clip touch the extreme values only
        u[u >= self.width] -= self.width
        np.clip(v, 0, self.height - 1, out=v)
        v *= self.width
        v += u
        hit = np.zeros(self.height * self.width, bool)
        hit[v] = True
        band = hit[self._band]
        return float(1.0 - np.count_nonzero(band) / band.size) if band.size else 1.0


def door_visible(door: Opening, range_map: np.ndarray, pose: np.ndarray, need: float,
                 tolerance: float = 0.15) -> bool:
    """Whether enough of the door's centre line (0.3-1.8 m, within its height range) is in front
    of the panorama's depth (nothing nearer hides it)."""
    lo, hi = (list(door.height_range) + [0.0, 2.1])[:2]
    zs = np.linspace(max(lo, 0.3), min(hi, 1.8), 8)
    c = door_centre(door)
    pts = np.stack([np.full_like(zs, c[0]), np.full_like(zs, c[1]), zs], axis=1)
    local = geometry.transform_points(geometry.invert_pose(pose), pts)
    h, w = range_map.shape
    uv = geometry.dir_to_equirect(local, w, h)
    u = np.rint(uv[:, 0]).astype(int) % w
    v = np.clip(np.rint(uv[:, 1]).astype(int), 0, h - 1)
    seen = range_map[v, u]
    dist = np.linalg.norm(local, axis=1)
    visible = (seen <= 0) | (seen >= dist - tolerance)
    return bool(visible.mean() >= need)


class PathScorer:
    """Eq. 9's terms for a candidate path (Nx2 samples, split at the door)."""

    def __init__(self, config, floorplan: Floorplan, context: dict[str, np.ndarray]):
        self.config = config
        self.walls = walls_of(floorplan)
        shapely.prepare(self.walls)
        self.clutter = clutter_of(floorplan, config.clutter_margin)
        self.views = {}
        for end in ("source", "target"):
            depth, pose = context.get(f"{end}_depth"), context.get(f"{end}_pose")
            if depth is not None and pose is not None and config.disocclusion_views > 0:
                self.views[end] = CoarseView(np.asarray(depth, np.float32), np.asarray(pose, float),
                                             int(config.disocclusion_width))

    def wall_distances(self, xy: np.ndarray) -> np.ndarray:
        if self.walls.is_empty:
            return np.full(len(xy), np.inf)
        return shapely.distance(self.walls, shapely.points(xy))

    def clutter_hits(self, xy: np.ndarray) -> int:
        if self.clutter is None:
            return 0
        return int(np.count_nonzero(shapely.contains_xy(self.clutter, xy[:, 0], xy[:, 1])))

    def disocclusion(self, first: np.ndarray, second: np.ndarray) -> float:
        """Mean newly-visible fraction: source depth along the first segment, target depth along
        the second (each end panorama is what its half of the transition is synthesised from)."""
        vals = []
        k = int(self.config.disocclusion_views)
        for end, pts in (("source", first), ("target", second)):
            view = self.views.get(end)
            if view is None or len(pts) == 0:
                continue
            # interior viewpoints (the end node itself sees everything)
            for i in np.rint((np.arange(k) + 0.5) / k * (len(pts) - 1)).astype(int):
                vals.append(view.disocclusion(pts[i]))
        return float(np.mean(vals)) if vals else 0.0

    def report(self, first: np.ndarray, second: np.ndarray) -> dict[str, float]:
        """Path-quality numbers of a path given as 3D samples of its two halves."""
        xyz = np.concatenate([first, second[1:]])
        dist = self.wall_distances(xyz[:, :2])
        crosses = (not self.walls.is_empty) and len(xyz) > 1 and \
            bool(self.walls.intersects(LineString(xyz[:, :2])))
        return {
            "length": float(np.linalg.norm(np.diff(xyz, axis=0), axis=1).sum()),
            "disocclusion": self.disocclusion(first, second),
            "clutter_hits": float(self.clutter_hits(xyz[:, :2])),
            "wall_hits": float(np.count_nonzero(dist < self.config.wall_safety)),
            "min_wall_clearance": float(dist[1:-1].min()) if len(dist) > 2 else float(dist.min()),
            "crosses_wall": float(crosses),
        }


def sample_count(length: float, per_metre: float, least: int = 16) -> int:
    return max(least, int(np.ceil(length * per_metre)) + 1)


def heading_poses(xyz: np.ndarray) -> list[np.ndarray]:
    """T_world_pano per sample: gravity aligned, yawed along the direction of travel."""
    d = np.gradient(xyz[:, :2], axis=0) if len(xyz) > 1 else np.array([[1.0, 0.0]])
    yaw = np.arctan2(d[:, 1], d[:, 0])
    return [geometry.yaw_pose(p, a) for p, a in zip(xyz, yaw, strict=True)]


def finish(planner_config, scorer: PathScorer, door: Opening, context, first: np.ndarray,
           second: np.ndarray, extra: dict[str, float]) -> CameraPath:
    """Score, trim near a door one end cannot see, and turn samples into poses."""
    c = planner_config
    cost = scorer.report(first, second)
    cost.update(extra)
    vis = {}
    for end in ("source", "target"):
        depth, pose = context.get(f"{end}_depth"), context.get(f"{end}_pose")
        vis[end] = True if depth is None or pose is None else door_visible(
            door, np.asarray(depth, np.float32), np.asarray(pose, float), c.door_visible_fraction)
        cost[f"door_visible_{end}"] = float(vis[end])
    xyz = np.concatenate([first, second[1:]])
    keep = np.ones(len(xyz), bool)
    if not (vis["source"] and vis["target"]):
        near = np.linalg.norm(xyz[:, :2] - door_centre(door), axis=1) < c.trim_radius
        near[0] = near[-1] = False  # the ends stay at the nodes
        keep &= ~near
    cost["trimmed"] = float(np.count_nonzero(~keep))
    # each kept run resampled on its own: a trimmed stretch is a cut, not re-interpolated
    runs = np.split(np.flatnonzero(keep), np.flatnonzero(np.diff(np.flatnonzero(keep)) > 1) + 1)
    parts = [resample(xyz[r], c.frames_per_metre) for r in runs if len(r)]
    return CameraPath(heading_poses(np.concatenate(parts)), cost)


def resample(xyz: np.ndarray, per_metre: float) -> np.ndarray:
    """Points evenly spaced by arc length (ends kept exactly)."""
    if len(xyz) == 1:
        return xyz.copy()
    seg = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(np.ceil(s[-1] * per_metre)) + 1)
    t = np.linspace(0.0, s[-1], n)
    out = np.stack([np.interp(t, s, xyz[:, i]) for i in range(3)], axis=1)
    out[0], out[-1] = xyz[0], xyz[-1]
    return out


def node_xyz(node: GraphNode) -> np.ndarray:
    return np.asarray(node.position, float).reshape(3)
