"""Exception and warning types of ``utrack_core``.

Every error we raise on bad input is a :class:`ValueError` subclass, so callers that
already catch ``ValueError`` keep working; the subclasses let callers tell *where*
the input came from (an array argument or a file).
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

__all__ = [
    "FormatError",
    "UtrackError",
    "UtrackNumericalWarning",
    "UtrackWarning",
    "describe_os_error",
    "os_error_reason",
]

#: Operating-system errors in words (what the messages print instead of ``[Errno N] ...``).
_ERRNO_TEXT = {
    errno.ENOENT: "no such file or folder",
    errno.EISDIR: "is a folder, not a file",
    errno.ENOTDIR: "a part of this path is a file, not a folder",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EEXIST: "already exists",
    errno.ENOSPC: "no space left on the device",
    errno.EROFS: "the file system is read-only",
}


def os_error_reason(exc: OSError) -> str:
    """Return the reason of an operating-system error in words, without ``[Errno N]``.

    Examples
    --------
    >>> os_error_reason(PermissionError(13, "Permission denied", "out/.a.txt.1f.tmp"))
    'permission denied'
    """
    return _ERRNO_TEXT.get(exc.errno or -1) or (exc.strerror or str(exc)).lower()


def describe_os_error(exc: OSError) -> str:
    """One line for an operating-system error: the path, then the reason in words.

    Parameters
    ----------
    exc : OSError
        E.g. the ``IsADirectoryError`` of ``open("folder")``.

    Returns
    -------
    str
        ``"<path>: <reason>"`` without the ``[Errno N]`` prefix.

    Examples
    --------
    >>> describe_os_error(FileNotFoundError(2, "No such file or directory", "a/b.txt"))
    'a/b.txt: no such file or folder'
    """
    reason = os_error_reason(exc)
    if exc.filename is None:
        text = str(exc)
        return text if not text.startswith("[Errno") else reason
    return f"{os.fspath(exc.filename)}: {reason}"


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
