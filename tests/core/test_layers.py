"""The package layout's layers (docs/api/index.md): primitives and trackers never import apps.

Read from the source (``ast``), so that an import inside a function counts as much as one
at the top; what ``if TYPE_CHECKING:`` guards is skipped (never executed).
"""

from __future__ import annotations

import ast
from pathlib import Path

import utrack_core

ROOT = Path(utrack_core.__file__).parent
APPLICATIONS = {"io", "eval", "calibration", "refine", "viz", "parallel", "tuning", "cli"}
PRIMITIVES = sorted(p.stem for p in ROOT.glob("*.py") if p.stem != "__init__")


def _imported_subpackages(path: Path, depth: int) -> set[str]:
    """First-level ``utrack_core`` subpackages `path` imports (`depth`: its package depth)."""
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom):
            parts = (node.module or "").split(".") if node.module else []
            if node.level == depth + 1 and parts:  # relative to utrack_core itself
                found.add(parts[0])
            elif node.level == depth + 1:  # from .. import x
                found.update(a.name for a in node.names)
            elif node.level == 0 and parts[:1] == ["utrack_core"] and len(parts) > 1:
                found.add(parts[1])
        elif isinstance(node, ast.Import):
            for a in node.names:
                parts = a.name.split(".")
                if parts[0] == "utrack_core" and len(parts) > 1:
                    found.add(parts[1])
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text()))
    return found


def test_the_root_holds_no_application_module():
    assert not set(PRIMITIVES) & APPLICATIONS
    for name in ("runner", "config_io", "adapters", "cmc_video", "parallel", "tuning"):
        assert not (ROOT / f"{name}.py").exists(), f"{name}.py belongs in a subpackage"
    for package in APPLICATIONS | {"trackers"}:
        assert (ROOT / package / "__init__.py").is_file(), package


def test_primitives_import_no_application():
    for name in PRIMITIVES:
        bad = _imported_subpackages(ROOT / f"{name}.py", 0) & APPLICATIONS
        assert not bad, f"utrack_core/{name}.py imports {sorted(bad)}"


def test_trackers_import_no_application():
    for path in (ROOT / "trackers").rglob("*.py"):
        depth = len(path.relative_to(ROOT).parts) - 1
        bad = _imported_subpackages(path, depth) & APPLICATIONS
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}"


def test_the_check_sees_an_application_import(tmp_path):
    """The checker itself: a planted import of an application is found at each form."""
    planted = tmp_path / "m.py"
    planted.write_text(
        "from .io import x\nfrom .. import cli\nimport utrack_core.eval\n"
        "def f():\n    from utrack_core.viz import draw\n"
    )
    assert _imported_subpackages(planted, 0) >= {"io", "eval", "viz"}
    assert "cli" in _imported_subpackages(planted, 1)
