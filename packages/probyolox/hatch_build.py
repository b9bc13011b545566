"""Hatch hooks of the `probyolox` distribution: where its source is, and its version.

In the repository the package lives at ``../../src/probyolox`` (one ``src/`` tree for both
distributions); an sdist carries a copy at ``src/probyolox``. Built from the repository,
the build hook adds the package to the sdist (at ``src/probyolox``) and to the wheel (at
``probyolox``); built from an sdist, the wheel's ``packages`` selects the copy. The metadata
hook reads ``__version__`` from ``_version.py``.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface
from hatchling.metadata.plugin.interface import MetadataHookInterface


def package_dir(root: str) -> Path:
    """Return the probyolox package folder: the sdist's copy, else the repository's."""
    here = Path(root)
    for candidate in (here / "src" / "probyolox", here.parents[1] / "src" / "probyolox"):
        if (candidate / "__init__.py").is_file():
            return candidate
    raise FileNotFoundError(f"probyolox sources not found under {root}/src or {root}/../../src")


class CustomMetadataHook(MetadataHookInterface):
    """Version from ``probyolox/_version.py`` (written once there)."""

    def update(self, metadata: dict[str, Any]) -> None:
        """Set ``metadata["version"]``."""
        text = (package_dir(self.root) / "_version.py").read_text(encoding="utf-8")
        match = re.search(r'^__version__ = "([^"]+)"', text, flags=re.MULTILINE)
        if match is None:
            raise ValueError("probyolox/_version.py: no __version__ = \"...\" line")
        metadata["version"] = match.group(1)


class CustomBuildHook(BuildHookInterface):  # type: ignore[type-arg]
    """Include the package (sources, weights and model cards) from wherever it is."""

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        """Add the package folder to ``force_include`` (not for editable wheels)."""
        if self.target_name == "wheel" and version == "editable":
            return  # dev-mode-dirs puts ../../src on the path instead
        source = package_dir(self.root)
        if source.parent == Path(self.root) / "src":
            return  # building from an sdist: `packages` selects its copy
        target = "src/probyolox" if self.target_name == "sdist" else "probyolox"
        build_data["force_include"][str(source)] = target
