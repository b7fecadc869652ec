"""Keyframe views per sub-region (TranSpace section 4.2) and the arc between them.

V = (I, D, M) rendered from the composite with shared intrinsics: a front view (in A) and a rear
view (in B) per LEFT / RIGHT, both looking at the region, and one downward view for BASE."""

from __future__ import annotations

import numpy as np

from engine.artifacts import SEM, SPACE_T, Frame, PinholeCamera, artifact
from engine.geometry import intrinsics_from_fov, look_at, make_pose
from engine.settings import as_settings
from engine.stages import Renderer
from flows.transition.composition import Composite, RegionSpec
from flows.transition.settings import KeyframeSettings


@artifact
class KeyframeView:
    """Where one keyframe is rendered from."""

    region: str
    role: str  # "front" | "rear" | "down"
    pose: np.ndarray
    camera: PinholeCamera
    target: np.ndarray  # the point the camera looks at (the arc's centre for LEFT / RIGHT)


def shared_camera(k: KeyframeSettings) -> PinholeCamera:
    return PinholeCamera(intrinsics_from_fov(k.width, k.height, np.radians(k.hfov_deg)), k.width,
                         k.height)


def region_target(region: RegionSpec, k: KeyframeSettings,
                  opening: list[float] | None = None) -> np.ndarray:
    """The point LEFT / RIGHT cameras look at: on the region's inner part, `target_inset` metres
    from the opening edge (the outer part may hide behind a narrower anchor's side wall)."""
    c = region.centre.copy()
    c[2] = min(k.target_height, region.hi[2] - 0.1)
    if opening is not None and region.side != 0:
        edge = opening[1] if region.side > 0 else opening[0]
        c[1] = edge + region.side * min(k.target_inset, 0.5 * (region.hi[1] - region.lo[1]))
    return c


def view_quality(frame: Frame, k: KeyframeSettings) -> float:
    """How usable a keyframe view is: it must see the transition and both anchors, and nothing
    close in front of the lens (furniture); higher is better, <= 0 unusable."""
    m = generation_mask(frame).mean()
    a, b = (frame.space == 1).mean(), (frame.space == 2).mean()
    valid = frame.depth[frame.depth > 0]
    near = np.percentile(valid, 5) if valid.size else 0.0
    balance = min(a, b) / max(a, b, 1e-9)
    if m < k.min_mask or min(a, b) < k.min_anchor or near < k.min_clearance \
            or balance < k.min_anchor_balance:
        return 0.0
    return float(min(m, 0.3) + min(a, b) + 0.2 * balance)


def side_views(composite: Composite, k: KeyframeSettings, renderer=None) -> list[KeyframeView]:
    """Front (A side, x < 0) and rear (B side) views of LEFT and RIGHT. With a renderer, the first
    usable camera of a small search (stand-off distances x lateral offsets) is taken, so
    furniture right in front of a default position does not spoil the keyframe."""
    cam = shared_camera(k)
    views = []
    o_mid = 0.5 * (composite.opening[0] + composite.opening[1])
    standoffs = [k.standoff, *k.standoff_search]
    laterals = [k.lateral_offset, *k.lateral_search]
    for region in composite.regions:
        if region.kind != "wall":
            continue
        target = region_target(region, k, composite.opening)
        for role, sign in (("front", -1.0), ("rear", 1.0)):
            best, best_q = None, -1.0
            for lat in laterals:
                for st in standoffs:
                    eye = np.array([sign * st, o_mid - region.side * lat, k.camera_height])
                    pose = look_at(eye, target)
                    if renderer is None:
                        best = pose
                        break
                    q = view_quality(render_frame(composite, renderer, cam, pose), k)
                    if q > best_q:
                        best, best_q = pose, q
                    if q > 0:
                        break
                if renderer is None or best_q > 0:
                    break
            views.append(KeyframeView(region.name, role, best, cam, target))
    return views


def render_frame(composite: Composite, renderer, camera, pose) -> Frame:
    return renderer.render(composite.scene, camera, pose)


def base_view(composite: Composite, k: KeyframeSettings) -> KeyframeView:
    cam = shared_camera(k)
    region = composite.region("BASE")
    c = region.centre.copy()
    eye = np.array([c[0], c[1] if k.base_y is None else k.base_y, k.base_height])
    target = eye.copy()
    target[2] = region.hi[2]
    # straight down, image x along world -y so the passage axis runs along the image rows
    R = np.stack([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]], axis=1)
    return KeyframeView("BASE", "down", make_pose(R, eye), cam, target)


def plan_side_views(composite: Composite, renderer: Renderer, params) -> list[KeyframeView]:
    """Step: the four LEFT / RIGHT keyframe views (`params`: the `keyframes` section)."""
    return side_views(composite, as_settings(params, KeyframeSettings), renderer)


def plan_base_view(composite: Composite, params) -> KeyframeView:
    """Step: the BASE downward view (`params`: the `keyframes` section)."""
    return base_view(composite, as_settings(params, KeyframeSettings))


def render_view(view: KeyframeView, composite: Composite, renderer: Renderer) -> Frame:
    """Step: (I, D, M) of a keyframe view; `mask` = placeholder pixels still to be generated."""
    frame = renderer.render(composite.scene, view.camera, view.pose)
    frame.mask = generation_mask(frame)
    frame.name = f"{view.region}/{view.role}"
    return frame


def generation_mask(frame: Frame) -> np.ndarray:
    """Pixels of T that are still blueprint placeholders (a reconstructed BASE is not)."""
    return (frame.space == SPACE_T) & (frame.semantic == SEM["transition"])


@artifact
class Arc:
    """The camera arc of a side region: around `target` from the front camera (angle0, r0, z0)
    sweeping `sweep` radians to the rear camera (r1, z1). Its radius dips to `r_mid` half-way, so
    the path goes through the opening rather than through the structure."""

    target: np.ndarray
    angle0: float
    sweep: float
    r0: float
    r1: float
    r_mid: float
    z0: float
    z1: float

    def position(self, s: float) -> np.ndarray:
        a = self.angle0 + s * self.sweep
        lin = (1 - s) * self.r0 + s * self.r1
        r = lin + (self.r_mid - 0.5 * (self.r0 + self.r1)) * np.sin(np.pi * s)
        return np.array([self.target[0] + r * np.cos(a), self.target[1] + r * np.sin(a),
                         (1 - s) * self.z0 + s * self.z1])

    def param(self, position: np.ndarray) -> float:
        """Arc parameter s of the point closest in angle to `position`."""
        v = np.asarray(position)[:2] - self.target[:2]
        d = (np.arctan2(v[1], v[0]) - self.angle0 + np.pi) % (2 * np.pi) - np.pi
        return float(np.clip(d / self.sweep, 0.0, 1.0)) if self.sweep else 0.0

    def poses(self, pose_a: np.ndarray, pose_b: np.ndarray, n: int) -> list[np.ndarray]:
        """`n` poses from pose_a to pose_b along the arc (ends kept exactly as given)."""
        sa, sb = self.param(pose_a[:3, 3]), self.param(pose_b[:3, 3])
        out = [look_at(self.position(s), self.target) for s in np.linspace(sa, sb, int(n))]
        out[0], out[-1] = np.asarray(pose_a).copy(), np.asarray(pose_b).copy()
        return out


def make_arc(front: np.ndarray, rear: np.ndarray, target: np.ndarray,
             r_mid: float | None = None) -> Arc:
    pf, pr = front[:3, 3], rear[:3, 3]
    vf, vr = pf[:2] - target[:2], pr[:2] - target[:2]
    af, ar = np.arctan2(vf[1], vf[0]), np.arctan2(vr[1], vr[0])
    d = (ar - af + np.pi) % (2 * np.pi) - np.pi  # the shorter way round
    rf, rr = float(np.linalg.norm(vf)), float(np.linalg.norm(vr))
    return Arc(np.asarray(target, np.float64), float(af), float(d), rf, rr,
               0.5 * (rf + rr) if r_mid is None else float(r_mid), float(pf[2]), float(pr[2]))


def arc_poses(front: np.ndarray, rear: np.ndarray, target: np.ndarray, n: int,
              r_mid: float | None = None) -> list[np.ndarray]:
    """`n` poses (ends included) on the arc from the front camera to the rear one."""
    return make_arc(front, rear, target, r_mid).poses(front, rear, n)


def mid_radius(composite: Composite, view_target: np.ndarray, side: float, clearance: float) -> float:
    """Arc radius at the middle: the path crosses the passage `clearance` metres from the far
    side of the opening, as far from the region as it can."""
    far = composite.opening[0] if side > 0 else composite.opening[1]
    return abs(view_target[1] - far) - clearance
