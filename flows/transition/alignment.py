"""Global scale-and-shift alignment of estimated depth to rendered depth (TranSpace eq. 4).

Text2Room aligns in disparity; the seed (and we) solve in metric depth:
    min_{gamma, beta} || notM * (gamma * D_est + beta - D) ||^2
in closed form (ordinary least squares over the unmasked pixels with valid rendered depth).

The scale is only identifiable when the rendered depth varies over those pixels. A straight-down
BASE view of an empty floor sees one constant z-depth outside M: the least-squares slope is then
set by the estimate's own noise (regression dilution) and collapses towards 0, the "aligned"
depth becomes a flat plane at the floor's depth and every candidate fails the MAE test whatever it
shows (suite pair 0 once its rooms left the floor around the passage empty). There the fit keeps
eq. 4 with beta = 0 (a scale-only least-squares fit), the one parameter the pixels determine."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from engine.errors import InputError

MIN_RELATIVE_SPREAD = 0.02
"""std / mean of the rendered depth over the fit pixels below which the scale-and-shift fit is
degenerate and the scale-only fit is used (with ~1 % estimator noise the least-squares slope is
already diluted by ~20 % at a 2 % spread; the suite's other views have 5-22 %)."""


@dataclass
class DepthAlignment:
    scale: float
    shift: float
    pixels: int  # how many pixels the fit used
    scale_only: bool = False  # True when the rendered depth was too flat to fit a shift

    def apply(self, depth: np.ndarray) -> np.ndarray:
        return (self.scale * depth + self.shift).astype(np.float32)


def align_depth(estimated: np.ndarray, rendered: np.ndarray, mask: np.ndarray,
                min_pixels: int = 50, min_spread: float = MIN_RELATIVE_SPREAD) -> DepthAlignment:
    """Fit gamma, beta over pixels outside `mask` (True = transition/generated) where both depths
    are valid; scale only (beta = 0) when the rendered depth there is flatter than `min_spread`
    (relative std). Raises InputError when too few pixels remain (e.g. a view that sees only T)."""
    est = np.asarray(estimated, np.float64)
    ren = np.asarray(rendered, np.float64)
    if est.shape != ren.shape or mask.shape != ren.shape:
        raise InputError(f"align_depth: shapes differ (estimated {est.shape}, rendered {ren.shape}, "
                         f"mask {mask.shape})")
    use = (~mask) & (ren > 0) & (est > 0) & np.isfinite(est)
    n = int(use.sum())
    if n < min_pixels:
        raise InputError(f"align_depth: only {n} unmasked pixels with valid rendered depth "
                         f"(need {min_pixels}); the view must see some anchor geometry")
    x, y = est[use], ren[use]
    if y.std() < min_spread * y.mean():
        return DepthAlignment(float(x @ y / (x @ x)), 0.0, n, scale_only=True)
    A = np.stack([x, np.ones_like(x)], axis=1)
    (gamma, beta), *_ = np.linalg.lstsq(A, y, rcond=None)
    return DepthAlignment(float(gamma), float(beta), n)


def masked_mae(a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
    """Mean absolute difference over `mask` pixels where both are valid (inf if none)."""
    use = mask & (a > 0) & (b > 0)
    if not use.any():
        return float("inf")
    return float(np.mean(np.abs(a[use].astype(np.float64) - b[use])))
