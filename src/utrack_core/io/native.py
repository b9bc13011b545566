"""The ``utrack-detections`` text format: per-frame detections with box covariances.

A versioned, comma-separated text format, one file per sequence (specification and a
worked example in ``docs/formats.md``)::

    # utrack-detections v1
    frame,x1,y1,x2,y2,score,label,c00,c01,c02,c03,c11,c12,c13,c22,c23,c33,extra:iou_pred
    1,10.5,20.0,50.25,120.0,0.9,0,4.0,0.0,1.0,0.0,9.0,0.0,2.0,4.0,0.0,9.0,0.75

* line 1 names the format and its version;
* line 2 names the columns: ``frame,x1,y1,x2,y2,score,label``, then optionally the
  upper triangle of the ``(x1, y1, x2, y2)`` covariance in pixels squared
  (``c00,c01,c02,c03,c11,c12,c13,c22,c23,c33``, row-major), then any number of scalar
  ``extra:<name>`` columns; a file is all-with or all-without covariances;
* then one row per detection, frames in non-decreasing order (the rows of a frame
  are contiguous); frames without detections have no rows.

Floats are written with :func:`repr` (the shortest string that parses back to the same
float64), so a write-read round trip is bit-exact.
"""

from __future__ import annotations

import itertools
import os
import re
from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, TextIO

import numpy as np

from .._typing import FloatArray, IntArray
from .._validation import PSD_RTOL
from ..detections import Detections
from ..errors import FormatError, UtrackError
from . import _lines
from ._lines import MAX_INTEGER, all_columns, bad_integer, fmt, raise_first
from .atomic import atomic_write

if TYPE_CHECKING:
    from .mot import ScoreMode

__all__ = [
    "BASE_COLUMNS",
    "COVARIANCE_COLUMNS",
    "EXTRA_PREFIX",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "DetectionWriter",
    "read_detections",
    "write_detections",
]

#: First token of line 1 of a ``utrack-detections`` file.
FORMAT_NAME = "# utrack-detections"
#: Version written by :class:`DetectionWriter` and the only one :func:`read_detections` reads.
FORMAT_VERSION = 1
#: Columns every file has, in this order.
BASE_COLUMNS = ("frame", "x1", "y1", "x2", "y2", "score", "label")
#: Upper triangle (row-major) of the xyxy covariance, pixels squared.
COVARIANCE_COLUMNS = ("c00", "c01", "c02", "c03", "c11", "c12", "c13", "c22", "c23", "c33")
#: Prefix of extra scalar columns (``extra:<name>``).
EXTRA_PREFIX = "extra:"

_VERSION_LINE = f"{FORMAT_NAME} v{FORMAT_VERSION}"
_EXTRA_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*\Z")
_TRIU = np.triu_indices(4)
_LAYOUT = "utrack-detections v1"


@dataclass(frozen=True, slots=True)
class _Header:
    covariances: bool
    extras: tuple[str, ...]

    @property
    def ncols(self) -> int:
        return len(BASE_COLUMNS) + 10 * self.covariances + len(self.extras)

    def line(self) -> str:
        cols = [*BASE_COLUMNS, *(COVARIANCE_COLUMNS if self.covariances else ())]
        cols += [EXTRA_PREFIX + name for name in self.extras]
        return ",".join(cols)


def _parse_version(line: str, path: str) -> None:
    rest = line[len(FORMAT_NAME) :]
    tokens = rest.split()
    if not rest[:1].isspace() or len(tokens) != 1:
        raise FormatError(
            path, 1, f"expected the header {_VERSION_LINE!r}, got {_lines.show(line)}"
        )
    version = tokens[0]
    if version != f"v{FORMAT_VERSION}":
        raise FormatError(
            path,
            1,
            f"unknown format version {_lines.show(version)}; this reader supports "
            f"v{FORMAT_VERSION} (upgrade utrack_core to read newer files)",
        )


def _parse_columns(line: str | None, path: str) -> _Header:
    if line is None:
        raise FormatError(
            path, 1, "end of file after the version line: line 2 must be the column header"
        )
    cols = [c.strip() for c in line.split(",")]
    n_base = len(BASE_COLUMNS)
    expected = ",".join(BASE_COLUMNS)
    if tuple(cols[:n_base]) != BASE_COLUMNS:
        raise FormatError(
            path, 2, f"column header must start with {expected!r}, got {_lines.show(line, 80)}"
        )
    rest = cols[n_base:]
    covariances = bool(rest) and rest[0] == COVARIANCE_COLUMNS[0]
    if covariances:
        if tuple(rest[:10]) != COVARIANCE_COLUMNS:
            raise FormatError(
                path,
                2,
                f"covariance columns must be {','.join(COVARIANCE_COLUMNS)!r} in this order",
            )
        rest = rest[10:]
    extras: list[str] = []
    for col in rest:
        name = col[len(EXTRA_PREFIX) :]
        if not col.startswith(EXTRA_PREFIX) or not _EXTRA_NAME.match(name):
            raise FormatError(
                path,
                2,
                f"unexpected column {_lines.show(col)}; after {expected!r} come the optional "
                f"covariance columns, then columns named 'extra:<name>' "
                "(name: letters, digits, '_', '.', '-')",
            )
        if name in extras:
            raise FormatError(path, 2, f"duplicate column {_lines.show(col)}")
        extras.append(name)
    return _Header(covariances, tuple(extras))


@dataclass(slots=True)
class _Rows:
    """Validated rows of one block (or part of one), as contiguous column arrays."""

    frames: IntArray
    boxes: FloatArray
    scores: FloatArray
    labels: IntArray
    covariances: FloatArray | None
    extras: dict[str, FloatArray]

    def slice(self, start: int, stop: int) -> _Rows:
        return _Rows(
            self.frames[start:stop],
            self.boxes[start:stop],
            self.scores[start:stop],
            self.labels[start:stop],
            None if self.covariances is None else self.covariances[start:stop],
            {k: v[start:stop] for k, v in self.extras.items()},
        )


def _join(parts: list[_Rows]) -> Detections:
    if len(parts) == 1:
        p = parts[0]
        return Detections.trusted(p.boxes, p.scores, p.labels, p.covariances, p.extras)
    covs = None
    if parts[0].covariances is not None:
        covs = np.concatenate([p.covariances for p in parts if p.covariances is not None])
    return Detections.trusted(
        np.concatenate([p.boxes for p in parts]),
        np.concatenate([p.scores for p in parts]),
        np.concatenate([p.labels for p in parts]),
        covs,
        {k: np.concatenate([p.extras[k] for p in parts]) for k in parts[0].extras},
    )


def _eigenvalues(covs: FloatArray) -> FloatArray:
    """Ascending eigenvalues (N, 4); NaN where LAPACK fails (extreme magnitudes)."""
    if not len(covs):
        return np.zeros((0, 4))
    with np.errstate(all="ignore"):
        try:
            return np.asarray(np.linalg.eigvalsh(covs), dtype=np.float64)
        except np.linalg.LinAlgError:
            out = np.full((len(covs), 4), np.nan)
            for i, cov in enumerate(covs):
                try:
                    out[i] = np.linalg.eigvalsh(cov)
                except np.linalg.LinAlgError:
                    pass
            return out


def _covariance_checks(
    upper: FloatArray,
) -> tuple[FloatArray, list[_lines.Check]]:
    n = upper.shape[0]
    full = np.empty((n, 4, 4))
    full[:, _TRIU[0], _TRIU[1]] = upper
    full[:, _TRIU[1], _TRIU[0]] = upper
    finite = all_columns(np.isfinite(upper))
    safe = np.where(finite[:, None, None], full, 0.0)
    diag = np.diagonal(safe, axis1=1, axis2=2)
    negative_var = ~all_columns(diag >= 0)
    evals = _eigenvalues(safe)
    with np.errstate(invalid="ignore"):
        not_psd = ~(evals[:, 0] >= -PSD_RTOL * np.maximum(evals[:, -1], 0.0))  # NaN: not PSD
    checks: list[_lines.Check] = [
        (~finite, lambda r: "covariance contains NaN or inf"),
        (
            negative_var & finite,
            lambda r: f"covariance has a negative variance (diagonal {diag[r].tolist()})",
        ),
        (
            not_psd & finite & ~negative_var,
            lambda r: (
                "covariance is not positive semi-definite (smallest eigenvalue "
                f"{evals[r, 0]:.6g}, largest {evals[r, -1]:.6g})"
            ),
        ),
    ]
    return full, checks


def _validate(
    values: FloatArray, numbers: IntArray, path: str, header: _Header, previous: int
) -> _Rows:
    frame = values[:, 0]
    boxes = np.ascontiguousarray(values[:, 1:5])
    scores = np.ascontiguousarray(values[:, 5])
    label = values[:, 6]
    bad_frame = bad_integer(frame, 1)
    finite_box = all_columns(np.isfinite(boxes))
    with np.errstate(invalid="ignore"):
        disorder = finite_box & ((boxes[:, 2] < boxes[:, 0]) | (boxes[:, 3] < boxes[:, 1]))
        bad_score = ~((scores >= 0) & (scores <= 1))
    order = np.zeros(len(frame), dtype=np.bool_)
    if len(frame):
        order[0] = frame[0] < previous
        order[1:] = frame[1:] < frame[:-1]
    order &= ~bad_frame

    def before(r: int) -> str:
        prev = previous if r == 0 else frame[r - 1]
        return (
            f"frame {fmt(frame[r])} comes after frame {fmt(prev)}; frames must be in "
            "increasing order (the rows of a frame together)"
        )

    checks: list[_lines.Check] = [
        (bad_frame, lambda r: f"frame must be an integer >= 1, got {fmt(frame[r])}"),
        (order, before),
        (~finite_box, lambda r: f"box contains NaN or inf: {boxes[r].tolist()}"),
        (
            disorder,
            lambda r: f"box must have x1 <= x2 and y1 <= y2, got {boxes[r].tolist()}",
        ),
        (bad_score, lambda r: f"score must lie in [0, 1], got {fmt(scores[r])}"),
        (
            bad_integer(label, -MAX_INTEGER),
            lambda r: f"label must be an integer, got {fmt(label[r])}",
        ),
    ]
    covs = None
    if header.covariances:
        covs, cov_checks = _covariance_checks(values[:, 7:17])
        checks += cov_checks
    raise_first(path, numbers, checks)
    first_extra = 7 + 10 * header.covariances
    extras = {
        name: np.ascontiguousarray(values[:, first_extra + i])
        for i, name in enumerate(header.extras)
    }
    return _Rows(frame.astype(np.int64), boxes, scores, label.astype(np.int64), covs, extras)


def _iter_native(path: str, frames: Collection[int] | None) -> Iterator[tuple[int, Detections]]:
    last_wanted = max(frames) if frames else None
    with open(path, "rb") as stream:
        first = _lines.read_first_line(stream, path)
        if first is None:
            return
        _parse_version(first.rstrip(), path)
        blocks = _lines.iter_line_blocks(stream, path, first_line=2)
        columns_line: str | None = None
        pending_block: _lines.LineBlock | None = None
        for block in blocks:  # the column line is the first line of the first block
            columns_line = block.lines[0]
            pending_block = _lines.LineBlock(block.first_line + 1, block.lines[1:])
            break
        header = _parse_columns(columns_line, path)
        if frames is not None and not frames:
            return
        pending: list[_Rows] = []
        pending_frame = 0

        def chain() -> Iterator[_lines.LineBlock]:
            if pending_block is not None:
                yield pending_block
            yield from blocks

        truncated = False
        for block in chain():
            try:
                values, numbers = _lines.parse_rows(
                    block.lines, block.first_line, path, ncols=header.ncols, layout=_LAYOUT
                )
                rows = _validate(values, numbers, path, header, pending_frame)
            except FormatError as err:
                # rows after the last requested frame are not read: an error there is
                # not ours to report, so cut the block before the first such row
                cut = _cut_after(block, err, last_wanted)
                if cut is None:
                    raise
                truncated = True
                block = _lines.LineBlock(block.first_line, block.lines[:cut])
                values, numbers = _lines.parse_rows(
                    block.lines, block.first_line, path, ncols=header.ncols, layout=_LAYOUT
                )
                rows = _validate(values, numbers, path, header, pending_frame)
            starts = np.flatnonzero(np.diff(rows.frames, prepend=-1) != 0)
            bounds = [*starts.tolist(), len(rows.frames)]
            for start, stop in itertools.pairwise(bounds):
                frame = int(rows.frames[start])
                if frame != pending_frame and pending:
                    if frames is None or pending_frame in frames:
                        yield pending_frame, _join(pending)
                    pending = []
                if last_wanted is not None and frame > last_wanted:
                    return
                pending.append(rows.slice(start, stop))
                pending_frame = frame
            if truncated:
                break
        if pending and (frames is None or pending_frame in frames):
            yield pending_frame, _join(pending)


def _cut_after(block: _lines.LineBlock, err: FormatError, last: int | None) -> int | None:
    """Index of the first line of `block` before the error whose frame exceeds `last`."""
    if last is None or err.line is None:
        return None
    for i, text in enumerate(block.lines[: err.line - block.first_line]):
        head = text.split(",", 1)[0].strip()
        if not head:
            continue
        try:
            frame = float(head)
        except ValueError:
            return None
        if frame > last:
            return i
    return None


def _sniff(path: str) -> str:
    with open(path, "rb") as stream:
        first = _lines.read_first_line(stream, path)
    if first is not None and first.startswith(FORMAT_NAME):
        return "native"
    if first is not None and first.lstrip().startswith("#"):
        raise FormatError(
            path,
            1,
            f"unrecognised header {_lines.show(first)}; expected {_VERSION_LINE!r} or "
            "MOTChallenge det.txt rows (frame,id,x,y,w,h,score,...)",
        )
    return "mot"


def read_detections(
    path: str | os.PathLike[str],
    *,
    frames: Collection[int] | None = None,
    scores: ScoreMode = "strict",
) -> Iterator[tuple[int, Detections]]:
    r"""Read per-frame detections from a ``utrack-detections`` or MOTChallenge ``det.txt`` file.

    Parameters
    ----------
    path : str or PathLike
        A ``utrack-detections`` file (line 1 ``# utrack-detections v1``; see
        ``docs/formats.md``) or a MOTChallenge detection file (``frame,id,x,y,w,h,score``
        and further columns, which are ignored). The format is recognised from line 1.
    frames : collection of int, optional
        Only yield these frames (e.g. ``range(302, 601)``; a set or range is fastest).
        Reading a ``utrack-detections`` file stops at the first row of a frame after
        the largest requested one; later rows are neither read nor checked.
    scores : {"strict", "clip", "rescale"}
        Scores outside [0, 1] in a MOTChallenge file: see
        :func:`~utrack_core.io.read_mot_detections`. A ``utrack-detections`` file always
        needs scores in [0, 1].

    Returns
    -------
    iterator of (int, Detections)
        ``(frame, detections)`` in increasing frame order; boxes xyxy in pixels, shape
        (N, 4), covariances (N, 4, 4) in pixels squared when the file has them. Frames
        without detections are absent; :func:`~utrack_core.io.iter_frames` fills them in.

    Raises
    ------
    FormatError
        On a malformed file, naming the file and the line: a wrong header or version, a
        wrong column count, a non-number, NaN/inf, ``x2 < x1`` (or a negative width),
        a score outside [0, 1], a frame that is not an integer >= 1, frames out of
        order (``utrack-detections`` only), or a covariance that is not symmetric
        positive semi-definite. With a ``utrack-detections`` file the error is raised
        during the iteration: frames before the bad line may already have been
        yielded.
    OSError
        When the file cannot be read.

    Notes
    -----
    A ``utrack-detections`` file is streamed: it is read in blocks of about 1 MiB and each
    frame is yielded when complete, so memory stays bounded by a block plus a frame.
    Covariances are stored exactly as written; they are checked to be positive
    semi-definite within ``utrack_core._validation.PSD_RTOL`` but never repaired, which
    keeps the round trip bit-exact.

    A MOTChallenge file may list frames in any order: it is read whole and its rows are
    sorted by frame (stable, so rows keep their file order within a frame). Its scores
    must lie in [0, 1]; for raw detector scores use
    :func:`~utrack_core.io.read_mot_detections` with ``scores="clip"`` or
    ``"rescale"``. Its class labels are 0.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = os.path.join(tempfile.mkdtemp(), "det.txt")
    >>> _ = Path(path).write_text("2,-1,10,20,30,40,0.9,-1,-1,-1\n1,-1,0,0,5,5,0.5,-1,-1,-1\n")
    >>> [(frame, dets.boxes.tolist()) for frame, dets in read_detections(path)]
    [(1, [[0.0, 0.0, 5.0, 5.0]]), (2, [[10.0, 20.0, 40.0, 60.0]])]
    """
    name = os.fspath(path)
    if _sniff(name) == "native":
        return _iter_native(name, frames)
    from .mot import read_mot_detections

    return read_mot_detections(name, frames=frames, scores=scores)


# --------------------------------------------------------------------------- writing


def _check_frame(frame: object, previous: int) -> int:
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)):
        raise TypeError(f"frame must be an int, got {type(frame).__name__}")
    value = int(frame)
    if not 1 <= value <= MAX_INTEGER:
        raise UtrackError(f"frame must be an integer in [1, {MAX_INTEGER}], got {value}")
    if value <= previous:
        raise UtrackError(
            f"frames must be written in strictly increasing order: frame {value} "
            f"after frame {previous}"
        )
    return value


class DetectionWriter:
    """Write a ``utrack-detections`` file frame by frame, atomically.

    Parameters
    ----------
    path : str or PathLike
        Target file. Nothing appears at `path` (and a previous file there stays
        untouched) until the ``with`` block ends without an exception.
    covariances : bool, optional
        Whether the file has covariance columns. ``None`` (default): as the first
        non-empty frame. ``False`` drops covariances; ``True`` requires them.
    extras : sequence of str, optional
        Names of the extra scalar fields to write (each frame's ``extras[name]`` must
        have shape (N,); values are stored as float64). ``None`` (default): those of the
        first non-empty frame, and every later frame must have the same names.

    Raises
    ------
    UtrackError
        For an invalid extra name.

    Notes
    -----
    Use it as a context manager. :meth:`write` takes frames in strictly increasing
    order; empty frames are allowed and produce no rows. See
    :func:`~utrack_core.io.atomic.atomic_write` for the atomicity guarantee.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = os.path.join(tempfile.mkdtemp(), "dets.txt")
    >>> dets = Detections(boxes=[[10, 20, 30, 60]], scores=[0.9], covariances=[[4, 4, 9, 9]])
    >>> with DetectionWriter(path) as writer:
    ...     writer.write(1, dets)
    ...     writer.write(3, Detections.empty())
    >>> print(Path(path).read_text(), end="")
    # utrack-detections v1
    frame,x1,y1,x2,y2,score,label,c00,c01,c02,c03,c11,c12,c13,c22,c23,c33
    1,10.0,20.0,30.0,60.0,0.9,0,4.0,0.0,0.0,0.0,4.0,0.0,0.0,9.0,0.0,9.0
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        covariances: bool | None = None,
        extras: Sequence[str] | None = None,
    ) -> None:
        if extras is not None:
            if isinstance(extras, str):
                raise TypeError("extras must be a sequence of names, not a str")
            names = tuple(extras)
            _check_extra_names(names)
            self._extras: tuple[str, ...] | None = names
        else:
            self._extras = None
        self._path = path
        self._covariances = covariances
        self._explicit_cov = covariances is not None
        self._explicit_extras = extras is not None
        self._context: AbstractContextManager[TextIO] | None = None
        self._file: TextIO | None = None
        self._header_written = False
        self._last = 0

    def __enter__(self) -> DetectionWriter:
        if self._context is not None or self._header_written:
            raise RuntimeError("a DetectionWriter can be entered only once")
        context = atomic_write(self._path, "w")
        self._file = context.__enter__()
        self._context = context
        self._file.write(_VERSION_LINE + "\n")
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> bool | None:
        context, handle = self._context, self._file
        self._file = None
        if context is None or handle is None:
            raise RuntimeError("DetectionWriter.__exit__ called without __enter__")
        if exc_type is None:
            try:
                if not self._header_written:
                    self._write_header(handle)
            except BaseException as err:
                context.__exit__(type(err), err, err.__traceback__)
                raise
        return context.__exit__(exc_type, exc, tb)

    def _write_header(self, handle: TextIO) -> None:
        header = _Header(bool(self._covariances), self._extras or ())
        handle.write(header.line() + "\n")
        self._header_written = True

    def write(self, frame: int, detections: Detections) -> None:
        """Append the detections of one frame.

        Parameters
        ----------
        frame : int
            Frame number, >= 1 and greater than the previous one.
        detections : Detections
            The frame's detections (N may be 0). Boxes xyxy in pixels, covariances
            (N, 4, 4) in pixels squared.

        Raises
        ------
        UtrackError
            For a frame out of order, covariances or extras that differ from the file's
            columns, a label beyond +-2**53, or a non-scalar extra.
        TypeError
            If `detections` is not :class:`~utrack_core.Detections`.
        RuntimeError
            Outside the ``with`` block.
        """
        handle = self._file
        if handle is None:
            raise RuntimeError(
                "DetectionWriter.write called outside its with block: "
                "use `with DetectionWriter(path) as writer: writer.write(frame, dets)`"
            )
        if not isinstance(detections, Detections):
            raise TypeError(f"detections must be Detections, got {type(detections).__name__}")
        frame = _check_frame(frame, self._last)
        self._last = frame
        n = len(detections)
        if n == 0:
            return
        covariances, names = self._covariances, self._extras
        if not self._header_written:  # the first non-empty frame decides the columns
            if covariances is None:
                covariances = detections.has_covariances
            if names is None:
                names = tuple(detections.extras)
                _check_extra_names(names)
        tail = self._columns_for(frame, detections, bool(covariances), names or ())
        if not self._header_written:
            self._covariances, self._extras = covariances, names
            self._write_header(handle)
        handle.write(_format_rows(frame, detections, tail))

    def _columns_for(
        self, frame: int, dets: Detections, covariances: bool, names: tuple[str, ...]
    ) -> list[FloatArray]:
        """Validate one frame against the file's columns; return its covariance/extra columns."""
        parts: list[FloatArray] = []
        if covariances:
            if dets.covariances is None:
                raise UtrackError(
                    f"frame {frame} has no covariances but the file has covariance columns "
                    "(pass covariances=False to write none)"
                )
            parts.append(dets.covariances[:, _TRIU[0], _TRIU[1]])
        elif dets.covariances is not None and not self._explicit_cov:
            raise UtrackError(
                f"frame {frame} has covariances but the first non-empty frame had none; a "
                "file is all-with or all-without (pass covariances=False to drop them)"
            )
        if not self._explicit_extras and set(dets.extras) != set(names):
            raise UtrackError(
                f"frame {frame} has extras {sorted(dets.extras)} but the file has columns for "
                f"{sorted(names)} (pass extras=[...] to choose the columns)"
            )
        n = len(dets)
        for name in names:
            if name not in dets.extras:
                raise UtrackError(f"frame {frame} lacks the extra field {name!r}")
            arr = np.asarray(dets.extras[name])
            if arr.shape != (n,) or not (
                np.issubdtype(arr.dtype, np.integer)
                or np.issubdtype(arr.dtype, np.floating)
                or arr.dtype == np.bool_
            ):
                raise UtrackError(
                    f"extra field {name!r} must be a numeric array of shape ({n},) to be "
                    f"written as a column, got {arr.dtype} {arr.shape} "
                    "(pass extras=[...] to leave it out)"
                )
            parts.append(arr.astype(np.float64)[:, None])
        bad = np.abs(dets.labels) > MAX_INTEGER
        if bad.any():
            raise UtrackError(
                f"frame {frame}: label {int(dets.labels[bad][0])} exceeds the magnitude "
                f"{MAX_INTEGER} that the text format stores exactly"
            )
        return parts


def _check_extra_names(names: tuple[str, ...]) -> None:
    for name in names:
        if not isinstance(name, str) or not _EXTRA_NAME.match(name):
            raise UtrackError(
                f"extra field name {name!r} cannot be a column name; use letters, digits, "
                "'_', '.' and '-', starting with a letter or '_'"
            )
    if len(set(names)) != len(names):
        raise UtrackError(f"duplicate extra field names in {list(names)}")


def _format_rows(frame: int, dets: Detections, tail: list[FloatArray]) -> str:
    head = np.column_stack([dets.boxes, dets.scores]).tolist()
    labels = dets.labels.tolist()
    prefix = f"{frame},"
    if not tail:
        rows = [
            prefix + ",".join(map(repr, h)) + f",{lab}" for h, lab in zip(head, labels, strict=True)
        ]
    else:
        rest = np.column_stack(tail).tolist()
        rows = [
            prefix + ",".join(map(repr, h)) + f",{lab}," + ",".join(map(repr, t))
            for h, lab, t in zip(head, labels, rest, strict=True)
        ]
    return "\n".join(rows) + "\n"


def write_detections(
    path: str | os.PathLike[str],
    pairs: Iterable[tuple[int, Detections]] | Mapping[int, Detections],
    *,
    covariances: bool | None = None,
    extras: Sequence[str] | None = None,
) -> None:
    """Write per-frame detections to a ``utrack-detections`` file, atomically.

    Parameters
    ----------
    path : str or PathLike
        Target file (replaced only when everything was written).
    pairs : iterable of (int, Detections), or mapping of int to Detections
        Frames in strictly increasing order with their detections (boxes xyxy in
        pixels, covariances (N, 4, 4) in pixels squared). May be a generator; it is
        consumed once, frame by frame.
    covariances, extras
        As for :class:`DetectionWriter`.

    Raises
    ------
    UtrackError
        As :meth:`DetectionWriter.write`. Whatever the error (also one raised by a
        generator in `pairs`), no file is written and a previous file at `path` is
        kept.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = os.path.join(tempfile.mkdtemp(), "dets.txt")
    >>> dets = Detections(boxes=[[0.1, 0.2, 0.3, 0.4]], scores=[1 / 3])
    >>> write_detections(path, [(5, dets)])
    >>> [(f, d.equals(dets)) for f, d in read_detections(path)]
    [(5, True)]
    """
    items: Iterable[tuple[int, Detections]] = pairs.items() if isinstance(pairs, Mapping) else pairs
    with DetectionWriter(path, covariances=covariances, extras=extras) as writer:
        for item in items:
            if not isinstance(item, tuple) or len(item) != 2:
                raise TypeError(f"pairs must hold (frame, Detections) tuples, got {item!r:.80}")
            writer.write(item[0], item[1])
