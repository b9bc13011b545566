"""The trackers package imports without cycles: trackers -> backend -> kernels, never back.

Read from the source (``ast``), so that an import inside a function counts as much as
one at the top; imports under ``if TYPE_CHECKING:`` are not executed and are skipped.
"""

from __future__ import annotations

import ast
from pathlib import Path

import utrack_core.trackers

PACKAGE = Path(utrack_core.trackers.__file__).parent
MODULES = sorted(p.stem for p in PACKAGE.glob("*.py"))
TRACKERS = {"bytetrack", "ocsort"}
#: Modules of numeric kernels: each may import other kernel modules and the rest of
#: utrack_core, never the trackers, the shared tracker code or the backend.
KERNELS = {"_assign", "_fastkf", "_fastkf_block", "_np_geom", "_np_track", "_jit_assign",
           "_jit_cache", "_jit_geom", "_jit_kf", "_jit_track"}


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _runtime_imports(name: str) -> set[str]:
    """Modules of this package that module `name` imports when it runs."""
    tree = ast.parse((PACKAGE / f"{name}.py").read_text())
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level == 1:
                if base:
                    found.add(base.split(".")[0])
                else:
                    found.update(a.name for a in node.names)
            elif node.level == 0 and base.startswith("utrack_core.trackers"):
                rest = base.removeprefix("utrack_core.trackers").lstrip(".")
                if rest:
                    found.add(rest.split(".")[0])
                else:
                    found.update(a.name for a in node.names)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("utrack_core.trackers."):
                    found.add(a.name.split(".")[2])
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found & set(MODULES)


GRAPH = {m: _runtime_imports(m) for m in MODULES}


def test_the_package_has_the_modules_this_test_knows():
    assert TRACKERS | KERNELS | {"_backend", "_common", "_store"} <= set(MODULES)


def test_no_import_cycle():
    state: dict[str, int] = {}

    def walk(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(GRAPH[m]):
            assert state.get(n) != 1, f"import cycle: {' -> '.join([*path, m, n])}"
            if n not in state:
                walk(n, [*path, m])
        state[m] = 2

    for m in MODULES:
        if m not in state:
            walk(m, [])


def test_trackers_import_the_backend_and_never_the_reverse():
    for t in TRACKERS:
        assert "_backend" in GRAPH[t]
    assert not GRAPH["_backend"] & (TRACKERS | {"_common", "__init__"})
    for k in KERNELS:
        assert not GRAPH[k] & (TRACKERS | {"_common", "_backend", "__init__"}), k


def test_the_backend_takes_every_numpy_kernel_from_a_kernel_module():
    assert {"_assign", "_fastkf", "_np_geom", "_np_track"} <= GRAPH["_backend"]
