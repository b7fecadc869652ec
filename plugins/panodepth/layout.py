"""The `layout` panoramic depth plugin: a classical single-panorama room layout, no learned
weights (the real-photo route, docs/panofloor.md "Real photographs").

Inputs are the photograph, its gravity-aligned pose and the camera's height above the floor
(pose z - `floor_z`). Steps (plugins/panodepth/layout_evidence.py, layout_dp.py):

1. boundary evidence: Lab colour change between vertically neighbouring pixels;
2. the room's Manhattan yaw from line segments (horizontal world lines' directions);
3. the ceiling ratio rho = (ceiling height - h) / h under which the floor and ceiling
   boundaries agree (walls are vertical);
4. the wall chain by dynamic programming over the columns (each column sees one wall along one
   of `directions` normals, corners and occlusion jumps cost), then rho re-read along the found
   walls and the chain solved once more;
5. the range of every pixel from that layout: the wall at D between the floor and the ceiling
   boundaries (range D / cos(lat)), the floor plane h below, the ceiling rho h above.

The result is a layout (what HorizonNet-style networks predict), not a depth map of the
furniture: the density map then holds the walls only.
"""

from __future__ import annotations

import numpy as np

from engine import geometry
from engine.artifacts import Panorama
from engine.errors import ConfigError, InputError
from engine.stages import PanoramaDepthEstimator
from plugins.panodepth import LayoutConfig


def camera_height(panorama: Panorama, floor_z: float) -> float:
    """Metres above the floor of a gravity-aligned panorama (one InputError line otherwise)."""
    name = panorama.name or "panorama"
    pose = None if panorama.pose is None else np.asarray(panorama.pose, np.float64)
    if pose is None or pose.shape != (4, 4):
        raise InputError(f"{name}: pano_depth 'layout' needs the panorama's 4x4 pose")
    if abs(pose[2, 2]) < 0.999:
        raise InputError(f"{name}: pano_depth 'layout' needs a gravity-aligned panorama (pose "
                         f"z axis {np.round(pose[:3, 2], 3).tolist()}); level it first")
    h = float(pose[2, 3] - floor_z)
    if h <= 0.1:
        raise InputError(f"{name}: camera {h:.2f} m above the floor (pose z - "
                         f"pano_depth.floor_z={floor_z}); check the pose or set pano_depth.floor_z")
    return h


def layout_range(distance: np.ndarray, height: int, h: float, rho: float,
                 max_distance: float = np.inf) -> np.ndarray:
    """HxW range of the layout: per column the wall at horizontal `distance` (W) between the floor
    (h below the camera) and the ceiling (rho h above); 0 (no reading) in columns whose wall is
    farther than `max_distance` (a wall seen at a grazing angle, or none found)."""
    lat = geometry.equirect_to_lonlat(0, np.arange(height), 1, height)[1][:, None]
    d = np.asarray(distance, np.float64)[None, :]
    wall = d / np.cos(lat)
    with np.errstate(divide="ignore"):
        floor = h / np.sin(-np.minimum(lat, -1e-9))
        ceil = rho * h / np.sin(np.maximum(lat, 1e-9))
    lat_f = -np.arctan(h / d)
    lat_c = np.arctan(rho * h / d)
    out = np.where(lat < lat_f, floor, np.where(lat > lat_c, ceil, wall))
    out = np.where(d <= max_distance, out, 0.0)
    return out.astype(np.float32)


class LayoutPanoramaDepth(PanoramaDepthEstimator):
    Config = LayoutConfig

    def __init__(self, config=None, **fields):
        super().__init__(config, **fields)
        c = self.config
        if c.directions not in (4, 8):
            raise ConfigError(f"pano_depth.directions={c.directions}: use 4 (Manhattan) or 8 "
                              "(with diagonals)")
        if c.yaw not in ("lines", "pose"):
            raise ConfigError(f"pano_depth.yaw={c.yaw!r}: use lines (from the image) or pose "
                              "(the world axes)")
        if c.support not in ("both", "floor", "ceiling"):
            raise ConfigError(f"pano_depth.support={c.support!r}: use both, floor or ceiling")
        if c.max_ratio <= c.min_ratio:
            raise ConfigError(f"pano_depth.min_ratio={c.min_ratio} must be below "
                              f"pano_depth.max_ratio={c.max_ratio}")

    # the stage's entry points -----------------------------------------------------------------
    def estimate(self, panorama: Panorama) -> np.ndarray:
        return self.solve(panorama)["range"]

    def estimate_for_map(self, panorama: Panorama):
        return self.estimate_with_outline(panorama)[:2]

    def estimate_with_outline(self, panorama: Panorama):
        """(range, the columns whose wall lies beyond `map_distance` (left out of the density
        map), the layout's outline Kx2 in the panorama frame)."""
        return self.outputs(self.solve(panorama))

    def outputs(self, out: dict) -> tuple:
        far = out["distance"] > self.config.map_distance
        leave = np.broadcast_to(far[None, :], out["range"].shape) if far.any() else None
        return out["range"], None if leave is None else leave.copy(), out["layout"].outline()

    def estimate_home(self, panoramas: list[Panorama]) -> list[tuple]:
        """Every panorama's layout with `fusion`: each one's evidence joined by what the home's
        other panoramas see at the same place (plugins/panodepth/layout_fusion.py)."""
        return [self.outputs(o) for o in self.solve_home(panoramas)]

    def solve(self, panorama: Panorama) -> dict:
        """One panorama on its own (see `solve_home`)."""
        return self.solve_home([panorama], fusion=False)[0]

    # the steps ----------------------------------------------------------------------------------
    def solve_home(self, panoramas: list[Panorama], fusion: bool | None = None) -> list[dict]:
        """Per panorama {"range": HxW float32, "distance": W horizontal wall distance per image
        column, "layout": layout_dp.Layout, "rho": ceiling ratio, "yaw": radians,
        "camera_height": metres}."""
        from plugins.panodepth import layout_fusion

        c = self.config
        fusion = c.fusion if fusion is None else fusion
        evs = [self.evidence(p) for p in panoramas]
        fused = None
        if fusion and len(evs) > 1:
            fused = layout_fusion.HomeEvidence(evs, self.grid(), c)
        return [self.layout(e, None if fused is None else fused.for_view(i))
                for i, e in enumerate(evs)]

    def grid(self) -> np.ndarray:
        from plugins.panodepth import layout_evidence as le

        c = self.config
        return le.distance_grid(c.min_distance, c.max_distance, c.distance_step)

    def evidence(self, panorama: Panorama) -> dict:
        """The panorama's boundary evidence at the DP's columns (rows: boundaries between image
        rows of the working size), its yaw and camera height."""
        from plugins.panodepth import layout_evidence as le
        from plugins.panodepth.net import panorama_image

        c = self.config
        image = panorama_image(panorama)
        h_img, w_img = image.shape[:2]
        h = camera_height(panorama, c.floor_z)
        width = int(min(c.width, w_img)) if c.width else w_img
        columns = int(min(c.columns, width))
        lab = le.lab_image(image, width)
        pole = np.deg2rad(90.0 - c.pole_cut_deg)
        ev = le.boundary_evidence(lab, c.sigma_lon_deg, c.sigma_lat_deg, c.step_deg)
        if c.support_band_deg > 0:
            half = ev.shape[0] // 2
            for floor, part in ((False, slice(0, half)), (True, slice(half, None))):
                if c.support not in ("both", "floor" if floor else "ceiling"):
                    continue
                sup = le.surface_support(lab, pole, c.support_band_deg, c.support_sigma,
                                         c.support_lightness, floor)
                ev[part] *= sup[part] ** c.support_power
        return {"ev": le.column_average(ev, columns), "yaw": self.yaw(panorama, lab),
                "camera_height": h, "pole": pole, "shape": (h_img, w_img),
                "pose": np.asarray(panorama.pose, np.float64)}

    def ratios(self) -> np.ndarray:
        c = self.config
        return np.arange(c.min_ratio, c.max_ratio + 1e-9, 0.01)

    def layout(self, e: dict, view=None) -> dict:
        """The wall chain of one panorama from its evidence `e`; `view` (layout_fusion) adds the
        other panoramas' evidence and proposes the home's ceiling ratio."""
        from plugins.panodepth import layout_dp, layout_evidence as le

        c = self.config
        ev, h, pole, yaw = e["ev"], e["camera_height"], e["pole"], e["yaw"]
        columns = ev.shape[1]
        dist = self.grid()
        ratios = self.ratios()
        per_deg = columns / 360.0
        costs = {"directions": int(c.directions), "corner_cost": c.corner_cost_deg * per_deg,
                 "jump_cost": c.jump_cost_deg * per_deg}

        floor_d = le.distance_evidence(ev, ev, dist, h, None, pole)
        if c.door_closure > 0:
            # a wall's foot at D may be a door: the floor goes on through it to a boundary farther
            # away, which then supports the wall at D too (less than its own foot would)
            beyond = np.maximum.accumulate(floor_d[::-1], axis=0)[::-1]
            floor_d = np.maximum(floor_d, c.door_closure * beyond)

        def unary(rho):
            own = floor_d if rho is None else \
                floor_d + le.distance_evidence(ev, ev, dist, h, rho, pole) - \
                le.distance_evidence(ev, ev, dist, h, None, pole)
            return own if view is None else own + view(rho)

        def chain(rho):
            return layout_dp.solve(unary(rho), dist, yaw, **costs)

        rho, lay = None, None
        if not c.ceiling:
            lay = chain(None)
        else:
            cands = []
            if view is not None and getattr(view, "rho", None) is not None:
                cands.append(float(view.rho))  # the home's ceiling, seen by every panorama
            else:
                # the ratio read along the walls the floor boundary alone gives (weighted by how
                # clearly each column's foot was seen), and the best peaks of the per-column
                # agreement of both boundaries
                base = layout_dp.solve(floor_d, dist, yaw, **costs)
                cands.append(self.read_ratio(ev, h, pole, base, ratios))
                coarse = ratios[::4]
                agree = le.agreement(ev, floor_d, dist, h, coarse, pole)
                for i in np.argsort(-agree):
                    if len(cands) > c.ratio_candidates:
                        break
                    if all(abs(coarse[i] - r) >= 0.05 for r in cands):
                        cands.append(float(coarse[i]))
            for r in cands:
                cand = chain(r)
                if lay is None or cand.score > lay.score:
                    rho, lay = r, cand
            # the chosen ratio refined along its walls (a coarse grid, or another room's ceiling)
            near = ratios[np.abs(ratios - rho) <= c.ratio_refine]
            fine = self.read_ratio(ev, h, pole, lay, near)
            if fine != rho:
                cand = chain(fine)
                if cand.score > lay.score:
                    rho, lay = fine, cand
        h_img, w_img = e["shape"]
        lon = geometry.equirect_to_lonlat(np.arange(w_img), 0, w_img, h_img)[0]
        distance = lay.distances(lon)
        rho_out = rho if rho is not None else c.fallback_ratio
        return {"range": layout_range(distance, h_img, h, rho_out, c.max_distance),
                "distance": distance, "layout": lay, "rho": rho_out, "yaw": yaw,
                "camera_height": h}

    @staticmethod
    def read_ratio(ev, h, pole, lay, ratios) -> float:
        """The ceiling ratio whose boundary has the most evidence above the chain's walls,
        each column weighted by the evidence of its wall's foot."""
        from plugins.panodepth import layout_dp, layout_evidence as le

        d_cols = lay.distances(layout_dp.column_longitudes(ev.shape[1]))
        seen = le.sample_rows(ev, -np.arctan(h / d_cols), pole)[None, :]
        lat = np.arctan(ratios[:, None] * h / d_cols[None, :])
        return float(ratios[int(np.argmax((le.sample_rows(ev, lat, pole) * seen).sum(axis=1)))])

    def yaw(self, panorama: Panorama, lab: np.ndarray) -> float:
        """The room axes' yaw in the panorama frame (radians): from line segments, or (`yaw:
        pose`) the world's x axis, for captures whose world frame is drawn along the walls."""
        from plugins.panodepth import layout_evidence as le

        if self.config.yaw == "pose":
            pose = np.asarray(panorama.pose, np.float64)
            return float((-np.arctan2(pose[1, 0], pose[0, 0])) % (np.pi / 2))
        yaw, _ = le.manhattan_yaw(lab)
        return 0.0 if yaw is None else yaw
