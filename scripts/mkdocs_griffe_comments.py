"""A griffe extension: a ``#:`` comment above a module-level assignment documents it.

The code documents its constants Sphinx-style (``#: Frames per second ...`` on the lines
above ``DEFAULT_FPS = 10.0``); griffe reads only string docstrings, so the API reference
(mkdocs.yml) loads this extension to turn those comments into docstrings.
"""

from __future__ import annotations

from typing import Any

import griffe


class HashColonComments(griffe.Extension):
    """Give an attribute without a docstring the ``#:`` comment lines right above it."""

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
            attr.docstring = griffe.Docstring("\n".join(text), parent=attr)
