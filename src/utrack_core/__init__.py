"""UncertaintyTrack core: multi-object tracking that uses detection box covariances.

NumPy is the only runtime dependency. The public surface is listed in ``__all__``:

>>> from utrack_core import ByteTrack, Detections, UncertaintyConfig

The trackers, their configurations and :class:`Tracks` are loaded on first access
(PEP 562 module ``__getattr__``), so ``import utrack_core`` costs only the input types and
the errors; it never imports SciPy, lap or numba (tests/core/test_imports.py).

"SPEC section N" in the docstrings cites section N of the algorithm specification,
``docs/spec.md`` in the repository (the documentation site's Specification page).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from ._version import __version__
from .detections import Detection, Detections
from .errors import FormatError, UtrackError, UtrackNumericalWarning, UtrackWarning

if TYPE_CHECKING:  # the lazy names, for type checkers and IDEs
    from .config import ByteTrackConfig, OCSORTConfig, UncertaintyConfig
    from .trackers import OCSORT, ByteTrack
    from .tracks import Track, Tracks

# name -> submodule that defines it; imported by __getattr__ on first use
_LAZY: dict[str, str] = {
    "ByteTrack": "trackers",
    "OCSORT": "trackers",
    "ByteTrackConfig": "config",
    "OCSORTConfig": "config",
    "UncertaintyConfig": "config",
    "Track": "tracks",
    "Tracks": "tracks",
}

__all__ = [
    "OCSORT",
    "ByteTrack",
    "ByteTrackConfig",
    "Detection",
    "Detections",
    "FormatError",
    "OCSORTConfig",
    "Track",
    "Tracks",
    "UncertaintyConfig",
    "UtrackError",
    "UtrackNumericalWarning",
    "UtrackWarning",
    "__version__",
]


def __getattr__(name: str) -> Any:
    """Import a lazy top-level name on first access (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'utrack_core' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
