"""Pose plugins: frame localizers (one query against one anchor) and sequence pose estimators.
Specs here (light imports only); implementations in submodules."""

from dataclasses import dataclass, field

from engine.ranges import ranged
from engine.registry import PluginSpec


@dataclass
class PnPGatesConfig:
    """Space-balanced PnP-RANSAC + Levenberg-Marquardt with the three TranSpace quality gates
    (seed section 5.2), shared by every matcher-based localizer: matches labelled by the anchor's
    space map and balanced by capping the dominant anchor space, back-projected with the anchor
    depth."""

    cap_ratio: float = ranged(2.0, "(0, inf)")
    """Balance: the dominant anchor space (A or B) keeps at most cap_ratio x the minority's matches
    (and at least `cap_floor`)."""
    cap_floor: int = ranged(30, "[0, inf)")
    """The dominant space always keeps this many matches, so a view that sees little of one space
    still has enough constraints (the balance gate then judges it)."""
    transition_matches: bool = False
    """Also use matches whose anchor pixel lies in the transition region T (their depth is the
    anchor's aligned generated depth, and their content may drift); never counted in the balance.
    Off by default: the seed localizes on trusted anchor pixels."""
    ransac_px: float = ranged(2.0, "(0, inf)")
    """PnP-RANSAC inlier threshold in pixels (tight: the gate is < 1 px)."""
    ransac_iterations: int = ranged(2000, "[1, inf)")
    """PnP-RANSAC iterations."""
    ransac_confidence: float = ranged(0.999, "(0, 1)")
    """PnP-RANSAC confidence."""
    refine_px: float = ranged(1.5, "(0, inf)")
    """After LM refinement, inliers are re-selected with this reprojection threshold."""
    min_inliers: int = ranged(25, "[1, inf)")
    """Gate 1, fixed floor of the adaptive inlier threshold."""
    inlier_fraction: float = ranged(0.2, "[0, 1]")
    """Gate 1, adaptive part: inliers must also reach this fraction of the balanced matches."""
    max_reprojection_px: float = ranged(1.0, "(0, inf)")
    """Gate 2: mean reprojection error of the inliers after refinement, pixels."""
    min_balance: float = ranged(0.2, "[0, 1]")
    """Gate 3: minority / majority ratio of inliers between anchor spaces A and B."""
    depth_edge: float = ranged(0.05, "(0, inf)")
    """Reject keypoints on anchor depth discontinuities: relative depth change to a neighbour."""


@dataclass
class SiftPnPConfig(PnPGatesConfig):
    """Localize a generated frame against an RGB-D anchor (TranSpace section 5.2): SIFT on both,
    brute-force L2 kNN matching with Lowe's ratio test, then the space-balanced, gated PnP of
    PnPGatesConfig."""

    ratio: float = ranged(0.75, "(0, 1]")
    """Lowe's ratio test threshold (nearest / second nearest descriptor distance)."""
    max_features: int = ranged(1000, "[0, inf)")
    """SIFT keypoints kept per image (0: no limit). Fewer would be faster (descriptors are about
    two thirds of an extraction at 320x240) but cost accuracy: on the development pairs
    (conf/suite/transition_dev.yaml) 700 / 500 raised the median rotation error from 0.064 to
    0.081 / 0.126 deg and left 88 / 76 % of the frames localized instead of 96 %."""
    contrast_threshold: float = ranged(0.01, "[0, inf)")
    """SIFT contrast threshold (lower finds more features on smooth generated content; on the
    development pairs 0.02 / 0.03 raised the median rotation error from 0.064 to 0.079 / 0.102
    deg)."""
    feature_cache: int = ranged(16, "[0, inf)")
    """SIFT results kept per localizer, keyed by image content, so an image localized or used as
    an anchor again (the closing iteration, a pass resumed after re-generation, one anchor for
    several queries) is not extracted twice; 0 disables. Results are identical either way."""
    carry_features: bool = False
    """An anchor blended from a frame this localizer localized takes that frame's SIFT features
    instead of a second extraction: descriptors as extracted on the frame, points moved onto the
    anchor image by Lucas-Kanade flow (outside the blend mask the anchor shows the scene rendered
    at the estimated pose, a fraction of a pixel away from what the frame showed). It saves one
    SIFT extraction per frame (-22 % CPU in the loop) but is off by default: on point-sampled
    renders the flow recovers only 60-70 % of sub-pixel moves, so part of each estimate's error
    passes on to the next anchor; on the transition suite it raised the median rotation /
    translation error from 0.058 deg / 0.28 cm to 0.062 / 0.31 and the mean from 0.081 / 0.41 to
    0.097 / 0.49, where null changes (max_features 999) moved them by under 3 %
    (docs/benchmarks.md); on the development pairs the median rotation error rose from 0.064 to
    0.079 deg (means 0.099 and 0.100). Worth trying with anti-aliased renders or real generated
    video."""
    carry_window: int = ranged(21, "[3, 101]")
    """Lucas-Kanade window side in pixels for moving carried features. Larger windows average out
    more of the renders' aliasing (median flow error 0.10-0.16 px at 11 px, 0.10-0.14 at 21 on a
    test room); 21 was chosen on 6 dev pairs (scene seeds 5101-5602, none of them in the
    transition suite), where it came closest to the pose errors of extracting every anchor (11
    and 15 px were further off; docs/benchmarks.md)."""
    carry_levels: int = ranged(0, "[0, 8]")
    """Lucas-Kanade pyramid levels above full resolution: none are needed for the few-pixel moves
    that `carry_max_shift` keeps (same flow error with 0 and 1 on the test room)."""
    carry_max_shift: float = ranged(4.0, "(0, inf)")
    """A carried feature whose flow moves it further than this (pixels, per axis) is dropped: the
    anchor does not show what the frame showed there (a hallucinated blob, a frame's drift). A
    0.3 deg / 1 cm pose error moves points ~2 px (2 px dropped half of them there and broke that
    localization); 4 px was chosen with the window on the dev pairs."""


@dataclass
class ColmapConfig:
    """COLMAP incremental SfM (pycolmap) on the frames, one shared PINHOLE camera at the known
    intrinsics (kept fixed), then a similarity alignment: frame 0 onto the front keyframe's pose,
    scale from the front -> rear keyframe distance. Unregistered frames are reported as such."""

    matching: str = "sequential"
    """Pair selection: sequential (each frame with the next `overlap`) or exhaustive (all pairs)."""
    overlap: int = ranged(10, "[1, inf)")
    """Sequential matching: how many following frames each frame is matched with."""
    max_features: int = ranged(4096, "[1, inf)")
    """SIFT features per image."""
    num_threads: int = ranged(2, "[-1, inf)")
    """Threads for extraction and mapping (-1: all cores)."""
    seed: int = ranged(0, "[0, inf)")
    """COLMAP's random seed (RANSAC, initial pair trials)."""
    peak_threshold: float = ranged(0.004, "(0, inf)")
    """SIFT peak (contrast) threshold; COLMAP's default 0.0067 finds few features on smooth
    generated walls."""
    min_num_matches: int = ranged(15, "[1, inf)")
    """Fewest verified matches for an image pair to enter the scene graph."""
    init_min_num_inliers: int = ranged(100, "[1, inf)")
    """Fewest inliers of the initial image pair."""
    init_min_tri_angle: float = ranged(16.0, "(0, 180)")
    """Smallest triangulation angle (degrees) of the initial pair."""
    abs_pose_min_num_inliers: int = ranged(30, "[1, inf)")
    """Fewest 2D-3D inliers to register a further image."""


@dataclass
class SiftChainConfig:
    """Frame-to-frame SIFT-PnP chaining from the front keyframe on the raw generated frames: each
    frame against the last localized one, whose depth is the depth plugin's estimate corrected by
    one global scale/shift fitted on frame 0 against the front keyframe's depth."""

    localizer: str = "sift_pnp"
    """Localizer plugin used for each link (built through the registry)."""
    localizer_settings: dict = field(default_factory=lambda: {"min_balance": 0.0, "cap_floor": 1000000})
    """Settings of that localizer; raw frames carry no A/B space labels, so the balance gate is off
    and so is the cap on the dominant space (every pixel counts as A: with the cap the chain kept
    only `cap_floor` = 30 matches per link, a handicap the anchoring loop does not have)."""
    depth: str = "oracle"
    """Depth plugin that gives a localized raw frame its depth when it becomes the next anchor."""
    depth_settings: dict = field(default_factory=dict)
    """Settings of that depth plugin."""
    max_consecutive_failures: int = ranged(0, "[0, inf)")
    """Stop the chain after this many failures in a row (0: keep trying every frame against the
    last localized one)."""


@dataclass
class PrescribedConfig:
    """The requested camera path (the prompt's arc) taken as the poses; no settings."""

    note: str = ""
    """Free text kept with the run (the estimator has nothing to tune)."""


SPECS: list = [
    PluginSpec(
        name="sift_pnp",
        stage="localizer",
        config=SiftPnPConfig,
        target="plugins.pose.sift_pnp.SiftPnPLocalizer",
        description="SIFT + Lowe ratio + space-balanced PnP-RANSAC/LM with quality gates (TranSpace)",
        test_overrides={"min_inliers": 8, "max_features": 500},
    ),
    PluginSpec(
        name="colmap",
        stage="pose_estimator",
        config=ColmapConfig,
        target="plugins.pose.colmap.ColmapEstimator",
        description="pycolmap SIFT + sequential/exhaustive matching + incremental mapping, "
                    "Sim(3)-aligned to the keyframes",
        test_overrides={"max_features": 1024, "init_min_num_inliers": 30, "init_min_tri_angle": 4.0,
                        "abs_pose_min_num_inliers": 15},
    ),
    PluginSpec(
        name="sift_chain",
        stage="pose_estimator",
        config=SiftChainConfig,
        target="plugins.pose.sift_chain.SiftChainEstimator",
        description="Frame-to-frame SIFT-PnP chain on raw generated frames from the front keyframe",
        test_overrides={"localizer_settings": {"min_balance": 0.0, "cap_floor": 1000000, "min_inliers": 8}},
    ),
    PluginSpec(
        name="prescribed",
        stage="pose_estimator",
        config=PrescribedConfig,
        target="plugins.pose.prescribed.PrescribedPoses",
        description="The prompt's requested camera trajectory taken as the poses",
        test_overrides={},
    ),
]


@dataclass
class LearnedPnPConfig(PnPGatesConfig):
    """Localize a generated frame against an RGB-D anchor with a learned matcher through kornia
    (LoFTR, or DISK features + LightGlue) instead of SIFT, then the same space-balanced, gated PnP
    as sift_pnp (PnPGatesConfig). Needs `pip install 'doorway[kornia]'`."""

    matcher: str = "loftr"
    """loftr (detector-free, dense) | disk_lightglue (DISK keypoints matched by LightGlue)."""
    weights: str = "indoor"
    """Matcher checkpoint: a local file (.ckpt/.pth state dict), or a kornia name downloaded on
    first use when local_files_only=false (loftr: indoor | indoor_new | outdoor; disk_lightglue:
    disk)."""
    feature_weights: str = "depth"
    """disk_lightglue only: DISK checkpoint, a local file or a kornia name (depth | epipolar)."""
    model_config: dict = field(default_factory=dict)
    """Architecture overrides for checkpoints trained with another configuration (merged into
    kornia's LoFTR config; LightGlue keyword arguments). Empty for the published weights."""
    resolution: int = ranged(640, "[0, inf)")
    """Matching resolution: long side in pixels (rounded to the matcher's multiple); matches are
    scaled back to the frames' pixels. 0: the frames' size."""
    max_keypoints: int = ranged(2048, "[1, inf)")
    """disk_lightglue only: DISK keypoints per image."""
    min_confidence: float = ranged(0.0, "[0, 1]")
    """Drop matches below this matcher confidence (on top of the matcher's own threshold)."""
    device: str = "auto"
    """auto (CUDA when torch sees one, else CPU) | cpu | cuda | cuda:N."""
    dtype: str = "float32"
    """auto (float16 on CUDA, float32 on CPU) | float32 | float16 | bfloat16."""
    local_files_only: bool = True
    """Never reach the network: named kornia checkpoints are refused; set false to let kornia
    download (or read its cache)."""


SPECS.append(PluginSpec(
    name="learned_pnp",
    stage="localizer",
    config=LearnedPnPConfig,
    target="plugins.pose.learned_pnp.LearnedPnPLocalizer",
    description="kornia LoFTR or DISK+LightGlue matches + space-balanced PnP-RANSAC/LM with the "
                "TranSpace gates",
    test_overrides={"min_inliers": 8, "device": "cpu"},
    fixture="plugins.pose.learned_pnp.write_tiny_model",
    path_settings=("weights", "feature_weights"),
))
