"""Line-oriented reading of comma-separated numeric text files (private).

The readers of :mod:`utrack_core.io` share one pipeline:

1. :func:`iter_line_blocks` reads the file in chunks of :data:`CHUNK_BYTES`, splits them
   at newlines, decodes UTF-8 and yields blocks of whole lines with their 1-based
   line numbers. Lines longer than :data:`MAX_LINE_LENGTH` (binary garbage, a file
   without newlines) are rejected before they are buffered.
2. :func:`parse_rows` turns one block into a float64 array with NumPy's C parser
   (:func:`numpy.loadtxt`). Only when that fast path fails does a per-line scan run,
   to name the first offending line and column.
3. :func:`raise_first` reports, among vectorised row checks, the one that fails on the
   earliest line.

Every problem becomes a :class:`~utrack_core.errors.FormatError` naming the file and the
line. I/O errors (missing file, permissions) propagate as :class:`OSError`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Iterator
from typing import BinaryIO, NamedTuple

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..errors import FormatError

__all__ = [
    "CHUNK_BYTES",
    "MAX_INTEGER",
    "MAX_LINE_LENGTH",
    "LineBlock",
    "all_columns",
    "bad_integer",
    "decode_text",
    "fmt",
    "iter_line_blocks",
    "parse_rows",
    "raise_first",
    "read_first_line",
    "show",
]

#: Bytes read from disk at a time (the streaming readers buffer about this much).
CHUNK_BYTES = 1 << 20
#: Longest accepted line, in bytes before decoding / characters after. Longer lines
#: are rejected (they are binary data or a file without newlines, not detections).
MAX_LINE_LENGTH = 1 << 16
#: Largest magnitude of an integer column (frame, id, label): the largest integer up to
#: which float64, which the columns are parsed into, holds every integer exactly.
MAX_INTEGER = 2**53

_BOM = "\ufeff"
#: What the per-line scan accepts as a number: plain ASCII decimal floats, inf, nan.
_NUMBER = re.compile(
    r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|inf(?:inity)?|nan)\Z",
    re.IGNORECASE | re.ASCII,
)


class LineBlock(NamedTuple):
    """Consecutive lines of a file: ``lines[i]`` is line ``first_line + i`` (1-based)."""

    first_line: int
    lines: list[str]


def show(text: str, limit: int = 40) -> str:
    """Quote a field for an error message, shortened to about `limit` characters."""
    if len(text) > limit:
        return repr(text[:limit]) + f"... ({len(text)} characters)"
    return repr(text)


def decode_text(data: bytes, path: str, first_line: int) -> str:
    r"""Decode UTF-8 `data` whose first byte is on line `first_line`.

    Parameters
    ----------
    data : bytes
        Raw file content.
    path : str
        File name for error messages.
    first_line : int
        1-based line number of ``data[0]``.

    Returns
    -------
    str
        The text, with ``\r\n`` line ends turned into ``\n``.

    Raises
    ------
    FormatError
        If `data` is not valid UTF-8 (naming the line of the first bad byte).
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = first_line + data.count(b"\n", 0, exc.start)
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise FormatError(
            path,
            line,
            f"not UTF-8 text (byte 0x{data[exc.start]:02x} at byte {column} of the line); "
            "is this a binary file?",
        ) from None
    if "\r" in text:
        text = text.replace("\r\n", "\n")
    return text


def _split(data: bytes, path: str, first_line: int, at_start: bool) -> list[str]:
    text = decode_text(data, path, first_line)
    if at_start and text.startswith(_BOM):
        text = text[1:]
    lines = text.split("\n")
    longest = max(map(len, lines))
    if longest > MAX_LINE_LENGTH:
        index = next(i for i, s in enumerate(lines) if len(s) == longest)
        raise FormatError(
            path,
            first_line + index,
            f"line is longer than the limit of {MAX_LINE_LENGTH} characters ({longest})",
        )
    return lines


def read_first_line(stream: BinaryIO, path: str) -> str | None:
    """Read and decode line 1 of `stream` (without its newline); ``None`` at end of file.

    A UTF-8 byte-order mark is dropped. Raises :class:`FormatError` when the line is
    longer than :data:`MAX_LINE_LENGTH` or is not UTF-8.
    """
    raw = stream.readline(MAX_LINE_LENGTH + 2)
    if not raw:
        return None
    if raw.endswith(b"\n"):
        raw = raw[:-2] if raw.endswith(b"\r\n") else raw[:-1]
    if len(raw) > MAX_LINE_LENGTH:
        raise FormatError(path, 1, f"line is longer than the limit of {MAX_LINE_LENGTH} characters")
    return _split(raw, path, 1, at_start=True)[0]


def iter_line_blocks(
    stream: BinaryIO,
    path: str,
    *,
    first_line: int = 1,
    chunk_bytes: int = CHUNK_BYTES,
) -> Iterator[LineBlock]:
    """Yield the remaining lines of `stream` in blocks of whole lines.

    Parameters
    ----------
    stream : binary file
        Positioned at the start of line `first_line`.
    path : str
        File name for error messages.
    first_line : int
        1-based number of the line the stream is positioned at.
    chunk_bytes : int
        Bytes read per call; a block holds roughly this much text.

    Yields
    ------
    LineBlock
        Lines without their newline characters. A final empty string after the last
        newline is not produced, so an empty remainder yields nothing.

    Raises
    ------
    FormatError
        On invalid UTF-8 or an over-long line.
    """
    carry = b""
    line = first_line
    at_start = first_line == 1
    while True:
        chunk = stream.read(chunk_bytes)
        if not chunk:
            break
        buf = carry + chunk
        cut = buf.rfind(b"\n")
        if cut < 0:
            if len(buf) > MAX_LINE_LENGTH:
                raise FormatError(
                    path, line, f"line is longer than the limit of {MAX_LINE_LENGTH} characters"
                )
            carry = buf
            continue
        complete, carry = buf[:cut], buf[cut + 1 :]
        lines = _split(complete, path, line, at_start)
        if len(carry) > MAX_LINE_LENGTH:
            raise FormatError(
                path,
                line + len(lines),
                f"line is longer than the limit of {MAX_LINE_LENGTH} characters",
            )
        at_start = False
        yield LineBlock(line, lines)
        line += len(lines)
    if carry:
        yield LineBlock(line, _split(carry, path, line, at_start))


def _is_number(field: str) -> bool:
    return _NUMBER.match(field.strip(" \t")) is not None


def _scan_for_error(
    lines: list[str],
    numbers: IntArray,
    path: str,
    ncols: int | None,
    min_cols: int,
    layout: str,
    exc: Exception,
) -> FormatError:
    expected = ncols
    for text, number in zip(lines, numbers.tolist(), strict=True):
        fields = text.split(",")
        if expected is None:
            if len(fields) < min_cols:
                return FormatError(
                    path,
                    number,
                    f"expected at least {min_cols} comma-separated columns ({layout}), "
                    f"got {len(fields)}",
                )
            expected = len(fields)
        if len(fields) != expected:
            return FormatError(
                path,
                number,
                f"expected {expected} comma-separated columns ({layout}), got {len(fields)}",
            )
        for column, field in enumerate(fields, start=1):
            if not _is_number(field):
                return FormatError(path, number, f"column {column}: {show(field)} is not a number")
    return FormatError(  # the C parser rejected something the scan accepts
        path, int(numbers[0]), f"could not parse the block of lines starting here ({layout}): {exc}"
    )


def parse_rows(
    lines: list[str],
    first_line: int,
    path: str,
    *,
    ncols: int | None,
    min_cols: int = 1,
    layout: str,
) -> tuple[FloatArray, IntArray]:
    """Parse comma-separated numbers, one row per non-blank line.

    Parameters
    ----------
    lines : list of str
        Lines without newline characters; blank (whitespace-only) lines are skipped.
    first_line : int
        1-based line number of ``lines[0]``.
    path : str
        File name for error messages.
    ncols : int or None
        Required number of columns; ``None`` takes the first line's count, which must
        be at least `min_cols`.
    min_cols : int
        Smallest acceptable column count when `ncols` is ``None``.
    layout : str
        Description of the expected columns, quoted in error messages.

    Returns
    -------
    values : ndarray of float64, shape (R, C)
        One row per non-blank line (``nan``/``inf`` are parsed; callers check them).
    line_numbers : ndarray of int64, shape (R,)
        1-based file line number of each row.

    Raises
    ------
    FormatError
        On a wrong column count or a field that is not a number, naming the first such
        line and column.
    """
    keep = [i for i, s in enumerate(lines) if s and not s.isspace()]
    if len(keep) != len(lines):
        lines = [lines[i] for i in keep]
        numbers = first_line + np.asarray(keep, dtype=np.int64)
    else:
        numbers = first_line + np.arange(len(lines), dtype=np.int64)
    if not lines:
        return np.zeros((0, ncols or 0)), numbers
    try:
        values = np.loadtxt(
            lines, delimiter=",", dtype=np.float64, ndmin=2, comments=None, quotechar=None
        )
    except ValueError as exc:
        raise _scan_for_error(lines, numbers, path, ncols, min_cols, layout, exc) from None
    width = values.shape[1]
    if ncols is not None and width != ncols:
        raise FormatError(
            path,
            int(numbers[0]),
            f"expected {ncols} comma-separated columns ({layout}), got {width}",
        )
    if width < min_cols:
        raise FormatError(
            path,
            int(numbers[0]),
            f"expected at least {min_cols} comma-separated columns ({layout}), got {width}",
        )
    return values, numbers


def bad_integer(column: FloatArray, low: float, high: float = MAX_INTEGER) -> BoolArray:
    """Return the mask of entries that are not integers in ``[low, high]`` (NaN is bad)."""
    with np.errstate(invalid="ignore"):
        ok = (column >= low) & (column <= high) & (column == np.floor(column))
    return np.asarray(~ok, dtype=np.bool_)


def all_columns(mask: BoolArray) -> BoolArray:
    """Return whether every column of each row of an (R, C) mask is true, shape (R,)."""
    return np.asarray(mask.all(axis=1), dtype=np.bool_)


Check = tuple[BoolArray, Callable[[int], str]]


def raise_first(path: str, numbers: IntArray, checks: Iterable[Check]) -> None:
    """Raise for the earliest line on which any check fails.

    Parameters
    ----------
    path : str
        File name for error messages.
    numbers : ndarray of int64, shape (R,)
        1-based line number of each row.
    checks : iterable of (mask, message)
        ``mask`` (R,) marks the bad rows; ``message(row)`` describes row ``row``. Among
        the checks that fail on the same row, the first listed wins.

    Raises
    ------
    FormatError
        For the earliest bad row, if any.
    """
    best: tuple[int, Callable[[int], str]] | None = None
    for bad, message in checks:
        if bad.any():
            row = int(np.argmax(bad))
            if best is None or row < best[0]:
                best = (row, message)
    if best is not None:
        row, message = best
        raise FormatError(path, int(numbers[row]), message(row))


def fmt(value: float) -> str:
    """Format a parsed number for an error message (integers without ``.0``)."""
    if math.isfinite(value) and value == math.floor(value) and abs(value) < 1e16:
        return str(int(value))
    return repr(float(value))
