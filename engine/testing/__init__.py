"""Test support published for plugin packages: the stage contract suite and sample artifacts."""

from __future__ import annotations

from engine.registry import PluginSpec, registry
from engine.testing.contracts import ContractError, check_declaration, check_plugin

__all__ = ["ContractError", "check_declaration", "check_plugin", "specs_of_package", "all_specs"]


def all_specs() -> list[PluginSpec]:
    return sorted(registry().all(), key=lambda s: (s.stage, s.name))


def specs_of_package(package: str) -> list[PluginSpec]:
    """Every plugin a distribution registers (for parametrising its own contract tests)."""
    return [s for s in all_specs() if s.package == package]
