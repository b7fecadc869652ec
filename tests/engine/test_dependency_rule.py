"""The dependency rule of docs/architecture.md, checked on the source: flows -> engine <- plugins.

engine/ imports nothing from plugins/ or flows/; flows/ never import a plugin (they name slots,
and configuration decides which plugin fills them); plugins/ never import a flow. Imports are
read with `ast`, so nothing is imported to check them.
"""

from __future__ import annotations

import ast
import glob
import os

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FORBIDDEN = {"engine": {"plugins", "flows"}, "flows": {"plugins"}, "plugins": {"flows"}}


def imported_packages(path: str) -> set[str]:
    """Top-level packages a module imports by absolute import (relative imports stay inside)."""
    out = set()
    for node in ast.walk(ast.parse(open(path, encoding="utf-8").read(), path)):
        if isinstance(node, ast.Import):
            out |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out


def violations(root: str = ROOT) -> list[str]:
    bad = []
    for package, forbidden in FORBIDDEN.items():
        for path in sorted(glob.glob(os.path.join(root, package, "**", "*.py"), recursive=True)):
            for name in sorted(imported_packages(path) & forbidden):
                bad.append(f"{os.path.relpath(path, root)} imports {name}")
    return bad


def test_flows_engine_plugins_import_in_one_direction():
    assert not violations(), "\n".join(violations())


def test_the_check_sees_a_wrong_import(tmp_path):
    (tmp_path / "engine").mkdir()
    (tmp_path / "engine" / "bad.py").write_text("from plugins.render import raycast\n")
    (tmp_path / "flows").mkdir()
    (tmp_path / "flows" / "ok.py").write_text("from engine.dag import Flow\nfrom . import sibling\n")
    (tmp_path / "plugins").mkdir()
    (tmp_path / "plugins" / "bad.py").write_text("def f():\n    import flows.panofloor\n")
    assert violations(str(tmp_path)) == ["engine/bad.py imports plugins", "plugins/bad.py imports flows"]
