"""Atomic file writing: a file at the target path is either the old one or the complete new one.

Every writer of :mod:`utrack_core.io` (and the command line, and ``probyolox``) writes through
:func:`atomic_write`:

1. the data goes to a new temporary file ``.<name>.<random>.tmp`` in the *same directory*
   (so the final rename never crosses a file system);
2. on success the file is flushed and ``fsync``-ed, then ``os.replace``-d over the target
   (atomic on POSIX and Windows), and the directory is ``fsync``-ed (POSIX) so the rename
   itself survives a power cut;
3. on any exception (including ``KeyboardInterrupt``) the temporary file is removed and the
   previous file at the target, if any, is untouched.

A process killed with ``SIGKILL`` (or a power cut) mid-write cannot run step 3: the
target is still untouched, but a stale ``.<name>.*.tmp`` file may remain next to it;
it is safe to delete.
"""

from __future__ import annotations

import codecs
import contextlib
import os
import secrets
import stat
from collections.abc import Iterator
from contextlib import AbstractContextManager
from typing import IO, Any, BinaryIO, Literal, TextIO, overload

__all__ = ["atomic_write", "temporary_name"]

#: How many random temporary names are tried before giving up (collisions are
#: astronomically unlikely; the bound only guarantees termination).
_NAME_ATTEMPTS = 100
_NEWLINES = (None, "", "\n", "\r", "\r\n")


def temporary_name(path: str | os.PathLike[str]) -> str:
    """Return a fresh temporary file name next to `path` (``.<name>.<random>.tmp``).

    Parameters
    ----------
    path : str or PathLike
        The target file.

    Returns
    -------
    str
        A path in the directory of `path` whose name starts with ``.`` + the target's
        name and ends with ``.tmp``. The file is not created.

    Examples
    --------
    >>> name = temporary_name("results/MOT17-02.txt")
    >>> name.startswith(os.path.join("results", ".MOT17-02.txt.")), name.endswith(".tmp")
    (True, True)
    """
    directory, name = os.path.split(os.fspath(path))
    return os.path.join(directory, f".{name}.{secrets.token_hex(6)}.tmp")


def _fsync_directory(directory: str) -> None:
    if os.name == "nt":  # directories cannot be opened for fsync on Windows
        return
    try:
        fd = os.open(directory or ".", os.O_RDONLY)
    except OSError:
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def _create_temporary(target: str) -> tuple[str, int]:
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(_NAME_ATTEMPTS):
        tmp = temporary_name(target)
        try:
            # mode 0o666 lets the kernel apply the umask, as open(path, "w") would
            fd = os.open(tmp, flags, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise _for_target(exc, tmp, target) from None
        return tmp, fd
    raise FileExistsError(f"could not create a temporary file next to {target!r}")


def _for_target(exc: OSError, tmp: str, target: str) -> OSError:
    """`exc` naming `target` where it names the temporary file (the user never sees `tmp`)."""
    if exc.filename != tmp:
        return exc
    return type(exc)(exc.errno, exc.strerror, target)


def _keep_mode(target: str, fd: int) -> None:
    """Give the new file the permission bits of the file it replaces."""
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        return
    if hasattr(os, "fchmod"):
        with contextlib.suppress(OSError):
            os.fchmod(fd, mode)


@contextlib.contextmanager
def _atomic(
    path: str | os.PathLike[str],
    binary: bool,
    encoding: str,
    newline: str | None,
) -> Iterator[IO[Any]]:
    target = os.fspath(path)
    tmp, fd = _create_temporary(target)
    try:
        _keep_mode(target, fd)
        if binary:
            handle: IO[Any] = open(fd, "wb")
        else:
            handle = open(fd, "w", encoding=encoding, newline=newline)
    except BaseException:
        with contextlib.suppress(OSError):
            os.close(fd)
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    try:
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        renamed = _for_target(exc, tmp, target)
        if renamed is exc:
            raise
        raise renamed from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    _fsync_directory(os.path.dirname(os.path.abspath(target)))


@overload
def atomic_write(
    path: str | os.PathLike[str],
    mode: Literal["w"] = ...,
    *,
    encoding: str = ...,
    newline: str | None = ...,
) -> AbstractContextManager[TextIO]: ...


@overload
def atomic_write(
    path: str | os.PathLike[str],
    mode: Literal["wb"],
    *,
    encoding: str = ...,
    newline: str | None = ...,
) -> AbstractContextManager[BinaryIO]: ...


def atomic_write(
    path: str | os.PathLike[str],
    mode: Literal["w", "wb"] = "w",
    *,
    encoding: str = "utf-8",
    newline: str | None = "\n",
) -> AbstractContextManager[IO[Any]]:
    r"""Open `path` for writing such that it never holds a half-written file.

    Parameters
    ----------
    path : str or PathLike
        Target file. Its directory must exist. An existing file is replaced (keeping its
        permission bits) only when the ``with`` block succeeds; a symbolic link at `path`
        is replaced by a regular file, not followed.
    mode : {"w", "wb"}
        Text or binary.
    encoding : str
        Text encoding (text mode only).
    newline : str or None
        Newline translation as for :func:`open` (text mode only); the default ``"\n"``
        writes ``\n`` on every platform.

    Returns
    -------
    context manager
        Yields the open file object (a temporary file in the target's directory).

    Raises
    ------
    ValueError
        For an unknown `mode` or `newline`.
    LookupError
        For an unknown `encoding`.
    OSError
        When the temporary file cannot be created or renamed.

    Notes
    -----
    On success the data is ``fsync``-ed before the ``os.replace``, and the directory
    after it. On an exception inside the ``with`` block the temporary file is deleted and
    the exception propagates. See the module docstring for ``SIGKILL``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> target = os.path.join(tempfile.mkdtemp(), "out.txt")
    >>> with atomic_write(target) as f:
    ...     _ = f.write("1,2,3\n")
    >>> Path(target).read_text()
    '1,2,3\n'
    >>> try:
    ...     with atomic_write(target) as f:
    ...         _ = f.write("half")
    ...         raise KeyboardInterrupt
    ... except KeyboardInterrupt:
    ...     pass
    >>> Path(target).read_text(), sorted(os.listdir(os.path.dirname(target)))
    ('1,2,3\n', ['out.txt'])
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    if newline not in _NEWLINES:
        raise ValueError(f"newline must be one of {_NEWLINES}, got {newline!r}")
    codecs.lookup(encoding)  # an unknown encoding fails before any file is created
    return _atomic(path, mode == "wb", encoding, newline)
