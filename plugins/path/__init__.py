"""Path planner plugins: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class PathScoringConfig:
    """What both planners share: how a path is sampled and scored (PanoFloor Eq. 9)."""

    samples_per_metre: float = ranged(8.0, "(0, inf)")
    """Path samples per metre for the wall and clutter terms (at least 16 per segment)."""
    wall_safety: float = ranged(0.3, "[0, inf)")
    """Metres: a sample closer than this to a wall counts in the wall term."""
    clutter_margin: float = ranged(0.15, "[0, inf)")
    """Metres the clutter polygons are grown by for the clutter term."""
    disocclusion_views: int = ranged(3, "[0, inf)")
    """Interior viewpoints per segment at which the end panorama's depth is forward-warped to count newly
    visible pixels (0: no disocclusion term)."""
    disocclusion_width: int = ranged(64, "[2, inf)")
    """Equirect width of that coarse warp (the depth is subsampled to twice this)."""
    trim_radius: float = ranged(0.6, "[0, inf)")
    """Metres around a door that one end panorama cannot see, cut from the transition."""
    door_visible_fraction: float = ranged(0.3, "[0, 1]")
    """A door is visible from a panorama when at least this fraction of the door's sample points
    (centre line, 0.3-1.8 m high) is not hidden behind nearer geometry of its depth."""
    frames_per_metre: float = ranged(30.0, "(0, inf)")
    """Poses per metre of the returned path (the video steps resample by time anyway)."""


@dataclass
class HermiteAnnealingConfig(PathScoringConfig):
    """PanoFloor Sec. 5.1: two cubic Hermite segments source -> door -> target sharing the door
    tangent (C1), tangent directions and magnitudes optimised with scipy's dual_annealing on
    C = w_l length + w_d disocclusion + w_c clutter + w_w wall."""

    w_length: float = ranged(0.01, "[0, inf)")
    """w_l: weight of the path length (metres, Gauss-Legendre quadrature of |dP/dt|)."""
    w_disocclusion: float = ranged(1.0, "[0, inf)")
    """w_d: weight of the mean newly-visible fraction over the sampled viewpoints."""
    w_clutter: float = ranged(100.0, "[0, inf)")
    """w_c: weight per path sample inside (grown) clutter."""
    w_wall: float = ranged(100.0, "[0, inf)")
    """w_w: weight per path sample closer than wall_safety to a wall (or crossing one)."""
    door_cone_deg: float = ranged(60.0, "[0, 90]")
    """The door tangent may turn this far from the door's normal."""
    max_tangent: float = ranged(2.0, "(0, inf)")
    """Tangent magnitudes are bounded by this times the segment's chord."""
    maxiter: int = ranged(60, "[1, inf)")
    """dual_annealing global iterations."""
    maxfun: int = ranged(200, "[1, inf)")
    """Cost evaluations at most (the budget that keeps runs deterministic; ~1 s here)."""
    retry_maxfun: int = ranged(800, "[0, inf)")
    """When the best path still has a clutter or wall hit after `maxfun` and the corridor repair
    (plugins/path/corridor.py) did not clear it, a second annealing run (next seed, from that
    path) with this many more evaluations (0: none)."""
    time_budget_s: float = ranged(2.0, "(0, inf)")
    """Safety net per arc: past 95 % of it the annealing stops and the best path so far is kept
    (reported as cost["out_of_time"]; results then depend on machine speed); the rest is for the
    corridor repair and measure."""
    seed: int = ranged(0, "[0, inf)")
    """dual_annealing seed."""


@dataclass
class StraightConfig(PathScoringConfig):
    """Baseline of the seed's Fig. 8: pose interpolation (linear in position)."""

    via_door: bool = True
    """True: straight source -> door centre -> target; False: straight source -> target (crosses
    the wall unless the nodes see each other through the door)."""


_TEST = {"disocclusion_views": 2, "disocclusion_width": 32, "frames_per_metre": 5.0}

SPECS: list = [
    PluginSpec("hermite_annealing", "path_planner", HermiteAnnealingConfig,
               "plugins.path.hermite.HermiteAnnealingPlanner",
               "Two C1 Hermite segments through the door, tangents by dual annealing (Eq. 9)",
               test_overrides={**_TEST, "maxiter": 5, "maxfun": 80, "retry_maxfun": 40,
                                         "time_budget_s": 1.0}),
    PluginSpec("straight", "path_planner", StraightConfig, "plugins.path.straight.StraightPlanner",
               "Pose interpolation baseline (straight through the door centre)",
               test_overrides=_TEST),
]
