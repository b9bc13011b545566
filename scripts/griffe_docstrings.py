"""A griffe extension for the API reference (mkdocs.yml loads it).

The code documents itself for Sphinx-style readers; griffe (behind mkdocstrings) reads
plain docstrings only. This extension, applied to every object as it is loaded:

- turns the ``#:`` comment lines right above a module-level assignment into that
  attribute's docstring (``#: Frames per second ...`` above ``DEFAULT_FPS = 10.0``);
- renders Sphinx roles as code: ``:func:`~utrack_core.boxes.box_iou``` becomes
  ```box_iou```, ``:meth:`text <target>``` becomes ```text```, so the pages do not show
  raw ``:class:`` markup.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|obj|exc|const|ref):`([^`]+)`")


def _role_as_code(match: re.Match[str]) -> str:
    inner = match.group(1).strip()
    if inner.endswith(">") and "<" in inner:  # :meth:`shown text <target>`
        return f"`{inner[: inner.index('<')].strip()}`"
    if inner.startswith("~"):  # :func:`~a.b.name` shows the last component
        return f"`{inner[1:].split('.')[-1]}`"
    return f"`{inner}`"


def plain_roles(text: str) -> str:
    """Return `text` with every Sphinx role replaced by its displayed text in backticks."""
    return _ROLE.sub(_role_as_code, text)


class DocstringExtras(griffe.Extension):
    """``#:`` comments as attribute docstrings; Sphinx roles rendered as code."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = plain_roles(obj.docstring.value)

    def on_attribute_instance(self, *, attr: griffe.Attribute, **kwargs: Any) -> None:
        if attr.docstring is not None or attr.lineno is None:
            return
        try:
            lines = attr.module.lines
        except (AttributeError, OSError, griffe.BuiltinModuleError):
            return
        text: list[str] = []
        i = attr.lineno - 2  # the line above, 0-based
        while i >= 0 and lines[i].lstrip().startswith("#:"):
            text.insert(0, lines[i].lstrip()[2:].strip())
            i -= 1
        if text:
            attr.docstring = griffe.Docstring(plain_roles("\n".join(text)), parent=attr)
