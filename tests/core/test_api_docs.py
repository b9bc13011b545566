"""The API reference (docs/api/*.md, built by mkdocstrings) covers every public name.

Every name in the ``__all__`` of a public module of utrack_core and probyolox must be
rendered: its module has a ``::: module`` directive (with no ``members`` list, or one that
names it), or a package above it re-exports it and has a directive. Every such function,
class and constant must have documentation (a docstring, or a ``#:`` comment that
scripts/griffe_docstrings.py turns into one). Static analysis with griffe, as
mkdocstrings does: nothing is imported, so torch is not needed.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

griffe = pytest.importorskip("griffe", reason="griffe comes with mkdocstrings (dev group)")

ROOT = Path(__file__).resolve().parents[2]
_DIRECTIVE = re.compile(r"^::: (\S+)\n((?:[ \t]+\S.*\n)*)", re.MULTILINE)
_MEMBERS = re.compile(r"^\s+members:\s*(.+)$", re.MULTILINE)


def _directives() -> dict[str, set[str] | None]:
    """Module -> the members its directive renders (None: all public ones; empty: none)."""
    found: dict[str, set[str] | None] = {}
    for page in sorted((ROOT / "docs" / "api").glob("*.md")):
        for path, options in _DIRECTIVE.findall(page.read_text(encoding="utf-8") + "\n"):
            m = _MEMBERS.search(options)
            if m is None:
                found[path] = None
            elif m.group(1).strip() == "false":
                found[path] = set()
            else:
                found[path] = {n.strip() for n in m.group(1).strip("[] ").split(",")}
    return found


#: The command-line modules that are public API (probyolox's commands are built from them).
CLI_API = {"utrack_core.cli.conventions", "utrack_core.cli.parallel_args"}


def _public_modules():
    ext = griffe.load_extensions("scripts/griffe_docstrings.py:DocstringExtras")
    loader = griffe.GriffeLoader(search_paths=[str(ROOT / "src")], extensions=ext)
    for package in ("utrack_core", "probyolox"):
        loader.load(package)
    loader.resolve_aliases(external=False)

    def walk(module):
        yield module
        for sub in module.modules.values():
            if not sub.is_alias:  # `from . import colors` inside a module is not a new module
                yield from walk(sub)

    for package in ("utrack_core", "probyolox"):
        for module in walk(loader.modules_collection[package]):
            parts = module.path.split(".")
            # private modules, the command lines and `python -m` entry points are not API,
            # except the building blocks that commands of other packages use (docs/api/cli.md)
            if any(p.startswith("_") for p in parts[1:]):
                continue
            if "cli" in parts and module.path not in CLI_API:
                continue
            yield module


def _exports(module) -> list[str]:
    names = [e if isinstance(e, str) else e.name for e in (module.exports or [])]
    return [n for n in names if not n.startswith("__")]


def _covered(directives, collection, module_path: str, name: str) -> bool:
    """Whether `module_path.name` is rendered by its module's or a package's directive."""
    parts = module_path.split(".")
    for i in range(len(parts), 0, -1):
        owner = ".".join(parts[:i])
        if owner not in directives:
            continue
        members = directives[owner]
        exported = owner == module_path or name in _exports(collection[owner])
        if exported and (members is None or name in members):
            return True
    return False


def test_every_public_name_is_in_the_api_reference() -> None:
    directives = _directives()
    assert "utrack_core.io.adapters" in directives and "probyolox" in directives
    missing, undocumented, checked = [], [], 0
    for module in _public_modules():
        collection = module.modules_collection
        for name in _exports(module):
            checked += 1
            obj = module[name]
            target = obj.final_target if obj.is_alias else obj
            if target.is_module and name in target.members and not target[name].is_module:
                # `from .nms import nms`: griffe sees the submodule, Python the function;
                # mkdocstrings renders the function only from its own directive
                own = directives.get(target.path, set())  # the submodule's own directive
                if f"{target.path}.{name}" not in directives and not (own is None or name in own):
                    missing.append(f"{target.path}.{name}")
                if not target[name].docstring:
                    undocumented.append(f"{target.path}.{name}")
                continue
            if target.is_module:
                if target.path not in directives:
                    missing.append(target.path)
                continue
            # a re-exported name may be documented where it is defined
            if not (
                _covered(directives, collection, module.path, name)
                or _covered(directives, collection, target.parent.path, target.name)
            ):
                missing.append(f"{module.path}.{name}")
            if not (target.docstring and target.docstring.value.strip()):
                undocumented.append(f"{module.path}.{name}")
    assert checked > 400  # the walk really sees both packages
    assert not missing, f"not in docs/api/*.md: {missing}"
    assert not undocumented, f"no docstring or #: comment: {undocumented}"


def test_directives_name_real_modules() -> None:
    modules = list(_public_modules())
    known = {m.path for m in modules} | {f"{m.path}.{n}" for m in modules for n in m.members}
    unknown = sorted(set(_directives()) - known)
    assert not unknown, f"docs/api directives for unknown modules: {unknown}"


def test_sphinx_roles_render_as_code() -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "griffe_docstrings", ROOT / "scripts" / "griffe_docstrings.py"
    )
    assert spec is not None and spec.loader is not None
    ext = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ext)
    text = "See :func:`~utrack_core.boxes.box_iou`, :class:`utrack_core.Detections` and "
    text += ":meth:`Detections.from_array <utrack_core.Detections.from_array>`."
    assert ext.plain_roles(text) == (
        "See `box_iou`, `utrack_core.Detections` and `Detections.from_array`."
    )
