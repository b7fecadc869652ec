"""Pose plugins: frame localizers (one query against one anchor) and sequence pose estimators.
Specs here (light imports only); implementations in submodules."""

from dataclasses import dataclass

from engine.registry import PluginSpec


@dataclass
class SiftPnPConfig:
    """Localize a generated frame against an RGB-D anchor (TranSpace section 5.2): SIFT on both,
    brute-force L2 kNN matching with Lowe's ratio test, matches labelled by the anchor's space map
    and balanced by capping the dominant anchor space, back-projection with the anchor depth,
    PnP-RANSAC then Levenberg-Marquardt on the inliers, and three quality gates."""

    ratio: float = 0.75
    """Lowe's ratio test threshold (nearest / second nearest descriptor distance)."""
    max_features: int = 1000
    """SIFT keypoints kept per image (0: no limit)."""
    contrast_threshold: float = 0.01
    """SIFT contrast threshold (lower finds more features on smooth generated content)."""
    cap_ratio: float = 2.0
    """Balance: the dominant anchor space (A or B) keeps at most cap_ratio x the minority's matches
    (and at least `cap_floor`)."""
    cap_floor: int = 30
    """The dominant space always keeps this many matches, so a view that sees little of one space
    still has enough constraints (the balance gate then judges it)."""
    transition_matches: bool = False
    """Also use matches whose anchor pixel lies in the transition region T (their depth is the
    anchor's aligned generated depth, and their content may drift); never counted in the balance.
    Off by default: the seed localizes on trusted anchor pixels."""
    ransac_px: float = 2.0
    """PnP-RANSAC inlier threshold in pixels (tight: the gate is < 1 px)."""
    ransac_iterations: int = 2000
    """PnP-RANSAC iterations."""
    ransac_confidence: float = 0.999
    """PnP-RANSAC confidence."""
    refine_px: float = 1.5
    """After LM refinement, inliers are re-selected with this reprojection threshold."""
    min_inliers: int = 25
    """Gate 1, fixed floor of the adaptive inlier threshold."""
    inlier_fraction: float = 0.2
    """Gate 1, adaptive part: inliers must also reach this fraction of the balanced matches."""
    max_reprojection_px: float = 1.0
    """Gate 2: mean reprojection error of the inliers after refinement, pixels."""
    min_balance: float = 0.2
    """Gate 3: minority / majority ratio of inliers between anchor spaces A and B."""
    depth_edge: float = 0.05
    """Reject keypoints on anchor depth discontinuities: relative depth change to a neighbour."""


SPECS: list = [
    PluginSpec(
        name="sift_pnp",
        stage="localizer",
        config=SiftPnPConfig,
        target="plugins.pose.sift_pnp.SiftPnPLocalizer",
        description="SIFT + Lowe ratio + space-balanced PnP-RANSAC/LM with quality gates (TranSpace)",
        test_overrides={"min_inliers": 8, "max_features": 500},
    ),
]
