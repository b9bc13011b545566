"""MOTChallenge text files: detections, ground truth, tracker results.

All three are comma-separated, one box per line, boxes as ``x, y, w, h`` (top-left
corner, width, height) in pixels; the readers return xyxy boxes ``x, y, x + w, y + h``
and apply no 1-based pixel shift (TrackEval uses the numbers as they are too).

========================  ======================================================
file                      columns
========================  ======================================================
``det/det.txt``           ``frame, id, x, y, w, h, score, ...`` (7 or more; the
                          id and trailing columns are ignored)
``gt/gt.txt`` MOT16/17/20 ``frame, id, x, y, w, h, conf, class, visibility`` (9)
``gt/gt.txt`` MOT15       ``frame, id, x, y, w, h, conf, X, Y, Z`` (10; world
                          coordinates, usually -1, are ignored)
results                   ``frame, id, x, y, w, h, score, -1, -1, -1`` (7 or more)
========================  ======================================================

Rows may come in any order (MOT17 ground truth is sorted by track id); the readers sort
them by frame, keeping the file order within a frame. Frames without rows are absent
from the output.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Collection, Iterable, Iterator
from typing import Literal

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..detections import Detections
from ..errors import FormatError, UtrackError
from . import _lines
from ._lines import MAX_INTEGER, all_columns, bad_integer, fmt, raise_first
from .annotations import UNKNOWN, Annotations, TrackRows
from .atomic import atomic_write

__all__ = [
    "ScoreMode",
    "read_mot_detections",
    "read_mot_ground_truth",
    "read_mot_ground_truth_rows",
    "read_mot_results",
    "write_mot_results",
]

#: Scores outside [0, 1] in a MOT file: reject, clip to [0, 1], or rescale the range.
ScoreMode = Literal["strict", "clip", "rescale"]
_SCORE_MODES = ("strict", "clip", "rescale")
_DET_LAYOUT = "MOTChallenge det.txt: frame,id,x,y,w,h,score,..."
_GT_LAYOUT = (
    "MOTChallenge gt.txt: frame,id,x,y,w,h,conf,class,visibility (MOT16/17/20) "
    "or frame,id,x,y,w,h,conf,X,Y,Z (MOT15)"
)
_RESULT_LAYOUT = "MOTChallenge results: frame,id,x,y,w,h,score,-1,-1,-1"


def _read_table(path: str, *, min_cols: int, layout: str) -> tuple[FloatArray, IntArray]:
    parts: list[FloatArray] = []
    numbers: list[IntArray] = []
    ncols: int | None = None
    with open(path, "rb") as stream:
        for block in _lines.iter_line_blocks(stream, path):
            values, nums = _lines.parse_rows(
                block.lines, block.first_line, path, ncols=ncols, min_cols=min_cols, layout=layout
            )
            if len(values):
                ncols = values.shape[1]
                parts.append(values)
                numbers.append(nums)
    if not parts:
        return np.zeros((0, min_cols)), np.zeros(0, dtype=np.int64)
    if len(parts) == 1:
        return parts[0], numbers[0]
    return np.concatenate(parts), np.concatenate(numbers)


def _box_checks(values: FloatArray) -> tuple[FloatArray, list[_lines.Check]]:
    """Return the xyxy boxes and the checks of the frame and x, y, w, h columns."""
    frame = values[:, 0]
    xywh = values[:, 2:6]
    finite = all_columns(np.isfinite(xywh))
    with np.errstate(invalid="ignore"):
        negative = finite & ((xywh[:, 2] < 0) | (xywh[:, 3] < 0))
    boxes = np.empty_like(xywh)
    boxes[:, :2] = xywh[:, :2]
    with np.errstate(all="ignore"):
        boxes[:, 2:] = xywh[:, :2] + xywh[:, 2:]
    overflow = finite & ~all_columns(np.isfinite(boxes))
    checks: list[_lines.Check] = [
        (bad_integer(frame, 1), lambda r: f"frame must be an integer >= 1, got {fmt(frame[r])}"),
        (~finite, lambda r: f"box x,y,w,h contains NaN or inf: {xywh[r].tolist()}"),
        (
            negative,
            lambda r: (
                f"box width and height must be >= 0, got w={fmt(xywh[r, 2])}, h={fmt(xywh[r, 3])}"
            ),
        ),
        (overflow, lambda r: f"box x + w or y + h overflows: {xywh[r].tolist()}"),
    ]
    return boxes, checks


def _id_check(values: FloatArray) -> _lines.Check:
    ids = values[:, 1]
    return (
        bad_integer(ids, -MAX_INTEGER),
        lambda r: f"track id must be an integer, got {fmt(ids[r])}",
    )


def _finite_check(column: FloatArray, name: str) -> _lines.Check:
    return (~np.isfinite(column), lambda r: f"{name} must be a finite number, got {fmt(column[r])}")


def _frame_groups(frames: IntArray) -> tuple[IntArray | None, list[int]]:
    """Stable order by frame (``None`` when already sorted) and the group boundaries."""
    order: IntArray | None = None
    if len(frames) > 1 and (np.diff(frames) < 0).any():
        order = np.argsort(frames, kind="stable")
        frames = frames[order]
    starts = np.flatnonzero(np.diff(frames, prepend=-1) != 0)
    return order, [*starts.tolist(), len(frames)]


def _check_duplicates(path: str, frames: IntArray, ids: IntArray, numbers: IntArray) -> None:
    if len(frames) < 2:
        return
    order = np.lexsort((numbers, ids, frames))
    f, i, n = frames[order], ids[order], numbers[order]
    dup = (f[1:] == f[:-1]) & (i[1:] == i[:-1])
    if dup.any():
        later, earlier = n[1:][dup], n[:-1][dup]
        k = int(np.argmin(later))
        frame, track = int(f[1:][dup][k]), int(i[1:][dup][k])
        raise FormatError(
            path,
            int(later[k]),
            f"track id {track} appears twice in frame {frame} (also on line {int(earlier[k])})",
        )


def _check_score_mode(scores: str) -> None:
    if scores not in _SCORE_MODES:
        raise ValueError(f"scores must be one of {_SCORE_MODES}, got {scores!r}")


def read_mot_detections(
    path: str | os.PathLike[str],
    *,
    frames: Collection[int] | None = None,
    scores: ScoreMode = "strict",
) -> Iterator[tuple[int, Detections]]:
    r"""Read a MOTChallenge detection file (``det.txt``).

    Parameters
    ----------
    path : str or PathLike
        Rows ``frame, id, x, y, w, h, score, ...`` (7 or more columns, the same number on
        every line; the id and the columns after the score are ignored). Frames may
        appear in any order.
    frames : collection of int, optional
        Only yield these frames (e.g. ``range(302, 601)``; a set or range is fastest).
    scores : {"strict", "clip", "rescale"}
        What to do with scores outside [0, 1]. ``"strict"``: reject them. ``"clip"``:
        clip to [0, 1]. ``"rescale"``: map the file's smallest score to 0 and its
        largest to 1 linearly (all scores 1 when they are equal), for raw detector
        outputs such as the ACF scores of the MOT15 public detections; the ranking is
        kept, thresholds change meaning.

    Returns
    -------
    iterator of (int, Detections)
        ``(frame, detections)`` in increasing frame order, boxes xyxy ``(N, 4)`` in
        pixels, labels 0, no covariances. Frames without rows are absent.

    Raises
    ------
    FormatError
        On a malformed row (wrong column count, non-number, NaN/inf, negative width or
        height, frame not an integer >= 1, score outside [0, 1] with ``"strict"``),
        naming the file and line. Raised when the iteration starts: the whole file is
        read first.
    ValueError
        For an unknown `scores` mode.
    OSError
        When the file cannot be read.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = os.path.join(tempfile.mkdtemp(), "det.txt")
    >>> _ = Path(path).write_text("1,-1,10,20,30,40,12.5,-1,-1,-1\n1,-1,0,0,5,5,-2.5,-1,-1,-1\n")
    >>> [d.scores.tolist() for _, d in read_mot_detections(path, scores="rescale")]
    [[1.0, 0.0]]
    """
    _check_score_mode(scores)
    return _iter_mot_detections(os.fspath(path), frames, scores)


def _iter_mot_detections(
    path: str, frames: Collection[int] | None, mode: ScoreMode
) -> Iterator[tuple[int, Detections]]:
    values, numbers = _read_table(path, min_cols=7, layout=_DET_LAYOUT)
    boxes, checks = _box_checks(values)
    score = values[:, 6]
    checks.append(_finite_check(score, "score"))
    if mode == "strict":
        checks.append(
            (
                ~((score >= 0) & (score <= 1)),
                lambda r: (
                    f"score must lie in [0, 1], got {fmt(score[r])} (raw detector scores: "
                    "--scores clip or --scores rescale on the command line, scores='clip' or "
                    "'rescale' in read_detections / read_mot_detections)"
                ),
            )
        )
    raise_first(path, numbers, checks)
    if mode == "clip":
        score = np.clip(score, 0.0, 1.0)
    elif mode == "rescale" and len(score):
        low, high = float(score.min()), float(score.max())
        score = (score - low) / (high - low) if high > low else np.ones_like(score)
    frame = values[:, 0].astype(np.int64)
    order, bounds = _frame_groups(frame)
    if order is not None:
        frame, boxes, score = frame[order], boxes[order], score[order]
    else:
        score = np.ascontiguousarray(score)
    labels = np.zeros(len(frame), dtype=np.int64)
    for start, stop in itertools.pairwise(bounds):
        f = int(frame[start])
        if frames is not None and f not in frames:
            continue
        yield (
            f,
            Detections.trusted(boxes[start:stop], score[start:stop], labels[start:stop], None, {}),
        )


def _annotation_frames(
    path: str,
    frames: Collection[int] | None,
    values: FloatArray,
    numbers: IntArray,
    boxes: FloatArray,
    scores: FloatArray,
    labels: IntArray,
    visibility: FloatArray,
    ignore: BoolArray,
) -> list[tuple[int, Annotations]]:
    frame = values[:, 0].astype(np.int64)
    ids = values[:, 1].astype(np.int64)
    _check_duplicates(path, frame, ids, numbers)
    order, bounds = _frame_groups(frame)
    if order is not None:
        frame, ids, boxes = frame[order], ids[order], boxes[order]
        scores, labels, visibility, ignore = (
            scores[order],
            labels[order],
            visibility[order],
            ignore[order],
        )
    else:
        scores, visibility = np.ascontiguousarray(scores), np.ascontiguousarray(visibility)
    out: list[tuple[int, Annotations]] = []
    for start, stop in itertools.pairwise(bounds):
        f = int(frame[start])
        if frames is not None and f not in frames:
            continue
        s = slice(start, stop)
        out.append(
            (
                f,
                Annotations._trusted(
                    ids[s], boxes[s], scores[s], labels[s], visibility[s], ignore[s]
                ),
            )
        )
    return out


def read_mot_ground_truth(
    path: str | os.PathLike[str], *, frames: Collection[int] | None = None
) -> list[tuple[int, Annotations]]:
    r"""Read a MOTChallenge ground-truth file (``gt/gt.txt``).

    Parameters
    ----------
    path : str or PathLike
        9 columns ``frame, id, x, y, w, h, conf, class, visibility`` (MOT16/17/20) or
        10 columns ``frame, id, x, y, w, h, conf, X, Y, Z`` (MOT15, whose last three
        are world coordinates and are ignored). Rows in any order.
    frames : collection of int, optional
        Only return these frames.

    Returns
    -------
    list of (int, Annotations)
        In increasing frame order. ``boxes`` xyxy pixels; ``scores`` the ``conf``
        column; ``ignore`` is ``conf == 0`` (TrackEval's "zero marked": not a target);
        ``labels`` the class column (MOT17: 1 pedestrian, 2 person on vehicle, 3 car,
        4 bicycle, 5 motorbike, 6 non-motorised vehicle, 7 static person, 8 distractor,
        9 occluder, 10 occluder on the ground, 11 occluder full, 12 reflection) or -1
        for MOT15; ``visibility`` in [0, 1] or -1 for MOT15. Frames without rows are
        absent.

    Raises
    ------
    FormatError
        On a malformed row (column count other than 9 or 10, non-number, NaN/inf,
        negative width or height, non-integer frame, id or class, visibility outside
        [0, 1]) or a track id repeated within a frame, naming the file and line.
    OSError
        When the file cannot be read.

    Notes
    -----
    Class-based filtering (MOT17 distractors, the pedestrian class) is the evaluator's
    job; this reader keeps every row.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = os.path.join(tempfile.mkdtemp(), "gt.txt")
    >>> _ = Path(path).write_text("1,1,912,484,97,109,0,7,1\n1,2,10,20,30,40,1,1,0.25\n")
    >>> frame, gt = read_mot_ground_truth(path)[0]
    >>> frame, gt.ids.tolist(), gt.ignore.tolist(), gt.labels.tolist(), gt.boxes[0].tolist()
    (1, [1, 2], [True, False], [7, 1], [912.0, 484.0, 1009.0, 593.0])
    """
    name = os.fspath(path)
    values, numbers, boxes = _gt_table(name)
    conf = values[:, 6]
    n = len(values)
    if values.shape[1] == 9:
        labels, visibility = values[:, 7].astype(np.int64), values[:, 8]
    else:
        labels, visibility = np.full(n, UNKNOWN, dtype=np.int64), np.full(n, float(UNKNOWN))
    return _annotation_frames(
        name, frames, values, numbers, boxes, conf, labels, visibility, conf == 0
    )


def _gt_table(name: str) -> tuple[FloatArray, IntArray, FloatArray]:
    """Read and check a gt.txt: its rows, their line numbers and the xyxy boxes."""
    values, numbers = _read_table(name, min_cols=9, layout=_GT_LAYOUT)
    ncols = values.shape[1]
    if ncols not in (9, 10):
        raise FormatError(
            name,
            int(numbers[0]),
            f"expected 9 columns (MOT16/17/20: frame,id,x,y,w,h,conf,class,visibility) or "
            f"10 (MOT15: frame,id,x,y,w,h,conf,X,Y,Z), got {ncols}",
        )
    boxes, checks = _box_checks(values)
    conf = values[:, 6]
    checks += [_id_check(values), _finite_check(conf, "conf")]
    if ncols == 9:
        cls, vis = values[:, 7], values[:, 8]
        checks += [
            (
                bad_integer(cls, -MAX_INTEGER),
                lambda r: f"class must be an integer, got {fmt(cls[r])}",
            ),
            (
                ~((vis >= 0) & (vis <= 1)),
                lambda r: f"visibility must lie in [0, 1], got {fmt(vis[r])}",
            ),
        ]
    raise_first(name, numbers, checks)
    return values, numbers, boxes


def read_mot_ground_truth_rows(path: str | os.PathLike[str]) -> tuple[FloatArray, IntArray]:
    r"""Read a MOTChallenge ``gt.txt`` as a table, checked like :func:`read_mot_ground_truth`.

    For checks that must name a line (an evaluator's rules on classes and frames).

    Parameters
    ----------
    path : str or PathLike
        9 columns (MOT16/17/20) or 10 (MOT15), as for :func:`read_mot_ground_truth`.

    Returns
    -------
    rows : ndarray of float64, shape (N, 9) or (N, 10)
        The rows in file order, ``x, y, w, h`` as in the file; shape (0, 9) for a file
        without rows.
    lines : ndarray of int64, shape (N,)
        The 1-based line number of each row.

    Raises
    ------
    FormatError
        As :func:`read_mot_ground_truth`.
    OSError
        When the file cannot be read.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = os.path.join(tempfile.mkdtemp(), "gt.txt")
    >>> _ = Path(path).write_text("\n1,1,912,484,97,109,0,7,1\n")
    >>> rows, lines = read_mot_ground_truth_rows(path)
    >>> rows.shape, lines.tolist(), rows[0].tolist()
    ((1, 9), [2], [1.0, 1.0, 912.0, 484.0, 97.0, 109.0, 0.0, 7.0, 1.0])
    """
    name = os.fspath(path)
    values, numbers, _ = _gt_table(name)
    _check_duplicates(name, values[:, 0].astype(np.int64), values[:, 1].astype(np.int64), numbers)
    return values, numbers


def read_mot_results(
    path: str | os.PathLike[str], *, frames: Collection[int] | None = None
) -> list[tuple[int, Annotations]]:
    r"""Read a MOTChallenge tracker result file.

    Parameters
    ----------
    path : str or PathLike
        Rows ``frame, id, x, y, w, h, score, ...`` (7 or more columns; the columns after
        the score, ``-1, -1, -1`` in 2D results, are ignored). Rows in any order.
    frames : collection of int, optional
        Only return these frames.

    Returns
    -------
    list of (int, Annotations)
        In increasing frame order; ``scores`` as in the file (often -1), ``labels`` and
        ``visibility`` -1, ``ignore`` False. Frames without rows are absent.

    Raises
    ------
    FormatError
        On a malformed row, a negative track id or a track id repeated within a frame
        (TrackEval rejects those too), naming the file and line.
    OSError
        When the file cannot be read.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = os.path.join(tempfile.mkdtemp(), "MOT17-02.txt")
    >>> _ = Path(path).write_text("1,3,10,20,30,40,-1,-1,-1,-1\n")
    >>> [(f, r.ids.tolist(), r.boxes.tolist()) for f, r in read_mot_results(path)]
    [(1, [3], [[10.0, 20.0, 40.0, 60.0]])]
    """
    name = os.fspath(path)
    values, numbers = _read_table(name, min_cols=7, layout=_RESULT_LAYOUT)
    boxes, checks = _box_checks(values)
    score = values[:, 6]
    ids = values[:, 1]
    checks += [
        # TrackEval indexes its id maps by id: a negative one crashes it, or wraps around.
        (bad_integer(ids, 0), lambda r: f"track id must be an integer >= 0, got {fmt(ids[r])}"),
        _finite_check(score, "score"),
    ]
    raise_first(name, numbers, checks)
    n = len(values)
    return _annotation_frames(
        name,
        frames,
        values,
        numbers,
        boxes,
        score,
        np.full(n, UNKNOWN, dtype=np.int64),
        np.full(n, float(UNKNOWN)),
        np.zeros(n, dtype=np.bool_),
    )


# --------------------------------------------------------------------------- writing


def _format_lines(
    frames: IntArray,
    ids: IntArray,
    xywh: FloatArray,
    scores: FloatArray,
    decimals: int | None,
    score_decimals: int | None,
) -> str:
    def column(values: FloatArray, digits: int | None) -> list[str]:
        if digits is None:
            return list(map(repr, values.tolist()))
        spec = f".{digits}f"
        return [format(v, spec) for v in values.tolist()]

    cols = [column(xywh[:, k], decimals) for k in range(4)] + [column(scores, score_decimals)]
    body = [",".join(row) for row in zip(*cols, strict=True)]
    lines = [
        f"{f},{i},{b},-1,-1,-1" for f, i, b in zip(frames.tolist(), ids.tolist(), body, strict=True)
    ]
    return "".join(line + "\n" for line in lines)


def _check_result_rows(
    frames: FloatArray, ids: FloatArray, xywh: FloatArray, scores: FloatArray, where: str
) -> None:
    problems = [
        (bad_integer(frames, 1), "frame must be an integer >= 1"),
        (bad_integer(ids, -MAX_INTEGER), "track id must be an integer"),
        (~all_columns(np.isfinite(xywh)), "box contains NaN or inf"),
        (~np.isfinite(scores), "score contains NaN or inf"),
    ]
    with np.errstate(invalid="ignore"):
        problems.append(((xywh[:, 2] < 0) | (xywh[:, 3] < 0), "box width and height must be >= 0"))
    for bad, message in problems:
        if bad.any():
            raise UtrackError(f"{where}: {message} (row {int(np.argmax(bad))})")


def write_mot_results(
    path: str | os.PathLike[str],
    data: FloatArray | Iterable[tuple[int, TrackRows]],
    *,
    decimals: int | None = None,
    score_decimals: int | None = None,
) -> None:
    r"""Write tracker output as a MOTChallenge result file, atomically.

    Parameters
    ----------
    path : str or PathLike
        Target file (replaced only when everything was written).
    data : ndarray, shape (R, C) with C >= 7, or iterable of (int, Tracks)
        Either rows ``frame, id, x, y, w, h, score, ...`` (written in the given order;
        columns after the 7th are replaced by ``-1, -1, -1``), or ``(frame, tracks)``
        pairs in strictly increasing frame order, where ``tracks`` is a
        :class:`~utrack_core.tracks.Tracks` or :class:`Annotations` (xyxy boxes, pixels).
        Pairs may come from a generator and are written as they arrive.
    decimals : int, optional
        Digits after the decimal point for boxes and scores (ByteTrack writes 2).
        ``None`` (default) writes the shortest exact representation (``repr``). The
        official ByteTrack and OC-SORT writers round boxes to 1 digit and scores to 2
        (``decimals=1, score_decimals=2``, the default of ``utrack track``).
    score_decimals : int, optional
        Digits after the decimal point for the scores; default: as `decimals`.

    Raises
    ------
    UtrackError
        For non-integer frames or ids, NaN/inf, negative width or height, frames out of
        order, or a wrong array shape. Nothing is written then, and a previous file at
        `path` is kept.

    Notes
    -----
    Each line is ``frame,id,x,y,w,h,score,-1,-1,-1`` with ``w = x2 - x1`` and
    ``h = y2 - y1``, the format TrackEval's ``MotChallenge2DBox`` reads.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from utrack_core.tracks import Tracks
    >>> tracks = Tracks(ids=np.array([7]), boxes=np.array([[10.0, 20.0, 40.0, 60.0]]),
    ...                 covariances=np.zeros((1, 4, 4)), scores=np.array([0.875]),
    ...                 labels=np.array([0]), detection_index=np.array([0]))
    >>> path = os.path.join(tempfile.mkdtemp(), "MOT17-02-FRCNN.txt")
    >>> write_mot_results(path, [(1, tracks), (2, Tracks.empty())])
    >>> Path(path).read_text()
    '1,7,10.0,20.0,30.0,40.0,0.875,-1,-1,-1\n'
    """
    for name, value in (("decimals", decimals), ("score_decimals", score_decimals)):
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 17
        ):
            raise ValueError(f"{name} must be an int in [0, 17] or None, got {value!r}")
    if score_decimals is None:
        score_decimals = decimals
    if isinstance(data, np.ndarray):
        rows = np.asarray(data, dtype=np.float64)
        if rows.ndim != 2 or (rows.shape[0] and rows.shape[1] < 7):
            raise UtrackError(f"result rows must have shape (R, C) with C >= 7, got {rows.shape}")
        if not rows.shape[0]:
            rows = np.zeros((0, 7))
        _check_result_rows(rows[:, 0], rows[:, 1], rows[:, 2:6], rows[:, 6], "result rows")
        text = _format_lines(
            rows[:, 0].astype(np.int64),
            rows[:, 1].astype(np.int64),
            rows[:, 2:6],
            rows[:, 6],
            decimals,
            score_decimals,
        )
        with atomic_write(path) as handle:
            handle.write(text)
        return
    with atomic_write(path) as handle:
        previous = 0
        for item in data:
            if not isinstance(item, tuple) or len(item) != 2:
                raise TypeError(f"data must hold (frame, Tracks) tuples, got {item!r:.80}")
            frame, tracks = item
            if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)):
                raise TypeError(f"frame must be an int, got {type(frame).__name__}")
            if frame <= previous:
                raise UtrackError(
                    f"frames must be strictly increasing and >= 1: frame {frame} after {previous}"
                )
            previous = int(frame)
            if not len(tracks.ids):
                continue
            boxes = np.asarray(tracks.boxes, dtype=np.float64)
            xywh = np.column_stack([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]])
            ids = np.asarray(tracks.ids)
            scores = np.asarray(tracks.scores, dtype=np.float64)
            frames_col = np.full(len(ids), float(frame))
            _check_result_rows(frames_col, ids.astype(np.float64), xywh, scores, f"frame {frame}")
            handle.write(
                _format_lines(
                    frames_col.astype(np.int64),
                    ids.astype(np.int64),
                    xywh,
                    scores,
                    decimals,
                    score_decimals,
                )
            )
