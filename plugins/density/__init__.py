"""Density-map denoisers: specs here (light imports only), implementations in submodules."""

from dataclasses import dataclass

from engine.registry import PluginSpec


@dataclass
class IdentityConfig:
    """Passes the density map through unchanged (the "plain density" ablation)."""


@dataclass
class ClassicalConfig:
    """Speckle removal, grey closing and an edge-preserving bilateral filter."""

    speckle_support: int = 1
    """A non-empty pixel is kept only if at least this many of its 8 neighbours are non-empty."""
    closing_px: int = 0
    """Radius (pixels) of the grey closing that bridges small gaps along walls; 0 disables."""
    bilateral_d: int = 5
    """Diameter (pixels) of the bilateral filter neighbourhood; 0 disables the filter."""
    sigma_color: float = 0.08
    """Bilateral range sigma, in units of the normalised density."""
    sigma_space: float = 1.0
    """Bilateral spatial sigma, pixels."""


SPECS = [
    PluginSpec(name="none", stage="denoiser", config=IdentityConfig,
               target="plugins.density.identity.IdentityDenoiser",
               description="no denoising (plain density)"),
    PluginSpec(name="classical", stage="denoiser", config=ClassicalConfig,
               target="plugins.density.classical.ClassicalDenoiser",
               description="speckle removal + grey closing + bilateral filter baseline"),
]
