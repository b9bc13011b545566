"""Exception types of ``probyolox``.

All subclass ``ValueError`` (bad input), so callers that catch ``ValueError`` keep working.
"""

from __future__ import annotations

__all__ = ["TORCH_MISSING", "CheckpointError", "ConfigError", "ProbYOLOXError", "SourceError"]

#: What to do when torch is not installed (the pin of packages/probyolox/pyproject.toml).
TORCH_MISSING = (
    "probyolox needs PyTorch: pip install torch==2.13.0 (the probyolox distribution "
    "requires it: pip install ./packages/probyolox from a checkout)"
)


class ProbYOLOXError(ValueError):
    """Base class of the input errors raised by ``probyolox``."""


class ConfigError(ProbYOLOXError):
    """A configuration value is invalid or unknown."""


class CheckpointError(ProbYOLOXError):
    """A file is not a usable checkpoint, or its weights do not fit the model."""


class SourceError(ProbYOLOXError):
    """A video or image folder cannot be read, or a frame range is invalid."""
