"""The trackers package imports without cycles: trackers -> backend -> kernels, never back.

Read from the source (``ast``), so that an import inside a function counts as much as
one at the top; imports under ``if TYPE_CHECKING:`` are not executed and are skipped.
"""

from __future__ import annotations

import ast
from pathlib import Path

import utrack_core.trackers

PACKAGE = Path(utrack_core.trackers.__file__).parent
#: Dotted names below ``utrack_core.trackers``: "bytetrack", "_numba._jit_kf", ...
MODULES = sorted(
    ".".join(p.relative_to(PACKAGE).with_suffix("").parts) for p in PACKAGE.rglob("*.py")
)
TRACKERS = {"bytetrack", "ocsort"}
#: Modules of numeric kernels: each may import other kernel modules and the rest of
#: utrack_core, never the trackers, the shared tracker code or the backend.
NUMBA = {f"_numba.{m}" for m in ("_jit_cache", "_jit_geom", "_jit_kf", "_jit_track")}
KERNELS = {"_np_geom", "_np_track", *NUMBA}


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _runtime_imports(name: str) -> set[str]:
    """Modules of this package that module `name` imports when it runs."""
    tree = ast.parse((PACKAGE / f"{name.replace('.', '/')}.py").read_text())
    package = name.split(".")[:-1]  # the importing module's package, below trackers
    found: set[str] = set()

    def add(parts: list[str], names: list[str]) -> None:
        found.add(".".join(parts))
        found.update(".".join([*parts, n]) for n in names)

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.ImportFrom):
            base = (node.module or "").split(".") if node.module else []
            names = [a.name for a in node.names]
            if 0 < node.level <= len(package) + 1:  # inside utrack_core.trackers
                add(package[: len(package) - node.level + 1] + base, names)
            elif node.level == 0 and (node.module or "").startswith("utrack_core.trackers"):
                add(base[2:], names)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("utrack_core.trackers."):
                    found.add(".".join(a.name.split(".")[2:]))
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
    assert {"_np_geom", "_np_track"} <= GRAPH["_backend"]


def test_only_the_backend_imports_the_numba_kernels():
    importers = {m for m in MODULES if GRAPH[m] & NUMBA and not m.startswith("_numba.")}
    assert importers == {"_backend"}
