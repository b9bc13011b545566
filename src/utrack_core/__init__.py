"""UncertaintyTrack core: multi-object tracking that uses detection box covariances.

NumPy is the only runtime dependency. The public surface is listed in ``__all__``.
"""

from __future__ import annotations

from .detections import Detection, Detections
from .errors import FormatError, UtrackError, UtrackNumericalWarning, UtrackWarning

__version__ = "0.1.0"

__all__ = [
    "Detection",
    "Detections",
    "FormatError",
    "UtrackError",
    "UtrackNumericalWarning",
    "UtrackWarning",
    "__version__",
]
