"""Exception and warning types of ``utrack_core``.

Every error we raise on bad input is a :class:`ValueError` subclass, so callers that
already catch ``ValueError`` keep working; the subclasses let callers tell *where*
the input came from (an array argument or a file).
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "FormatError",
    "UtrackError",
    "UtrackNumericalWarning",
    "UtrackWarning",
]


class UtrackError(ValueError):
    """Base class of the input errors raised by ``utrack_core``."""


class FormatError(UtrackError):
    """A file could not be parsed.

    Parameters
    ----------
    path : str or Path
        The file being read.
    line : int or None
        1-based line number (or record number for non-line formats); ``None`` when the
        problem concerns the whole file.
    message : str
        What is wrong, in words a user can act on.

    Notes
    -----
    ``str(error)`` is ``"path:line: message"`` (the compiler convention), so editors and
    terminals can jump to the offending line.
    """

    def __init__(self, path: str | Path, line: int | None, message: str) -> None:
        self.path = str(path)
        self.line = line
        self.message = message
        where = self.path if line is None else f"{self.path}:{line}"
        super().__init__(f"{where}: {message}")

    def __reduce__(self) -> tuple[type[FormatError], tuple[str, int | None, str]]:
        return (type(self), (self.path, self.line, self.message))


class UtrackWarning(UserWarning):
    """Base class of the warnings emitted by ``utrack_core``."""


class UtrackNumericalWarning(UtrackWarning, RuntimeWarning):
    """An input was repaired within a documented tolerance.

    Examples: a covariance symmetrised, a tiny negative eigenvalue clipped to zero.
    """
