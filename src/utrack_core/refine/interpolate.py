"""Linear gap filling with the rules of ByteTrack's ``tools/interpolation.py``.

Rules follow ifzhang/ByteTrack ``tools/interpolation.py`` ``dti`` (MIT, (c) 2021 Yifu
Zhang), re-implemented vectorised: per track id (ascending), tracks with more than
``n_min`` rows; between consecutive rows (in their order) at frames ``f1 < f2`` with
``1 < f2 - f1 < n_dti`` every missing frame gets the box
``(f - f1) * (b2 - b1) / (f2 - f1) + b1`` in ``x, y, w, h``; the rows are stacked track by
track (the track's rows, then its filled rows) and ordered by ``numpy.argsort`` of the
frame column, as the reference does. Changes: filled rows also get a covariance, and the
score of the input rows is kept (the reference's writer prints ``-1`` for every row).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray, IntArray
from ._results import ORIGIN_FILLED, TrackResults
from ._warps import FrameWarps, as_frame_warps
from .config import RefineConfig

__all__ = ["interpolate_tracks"]


def _fill_spans(
    results: TrackResults, min_rows: int, max_step: int
) -> tuple[IntArray, IntArray, IntArray]:
    """Order (by id, then input order), and the left row and step of every filled gap."""
    order = np.argsort(results.ids, kind="stable")
    ids = results.ids[order]
    frames = results.frames[order]
    counts = np.unique(ids, return_counts=True)[1]
    eligible = np.repeat(counts > min_rows, counts)
    step = np.diff(frames)
    same = ids[1:] == ids[:-1]
    gap = same & eligible[1:] & (step > 1) & (step < max_step)
    left = np.flatnonzero(gap)
    return order, left, step[left]


def interpolate_tracks(
    results: TrackResults,
    *,
    config: RefineConfig | None = None,
    camera_motion: npt.ArrayLike | FrameWarps | None = None,
) -> TrackResults:
    """Fill the short gaps of long tracks by linear interpolation (ByteTrack's rules).

    Parameters
    ----------
    results : TrackResults
        One sequence's rows, in output order (each track's rows in increasing frames).
    config : RefineConfig, optional
        ``interpolate_min_rows`` (``n_min``), ``interpolate_max_step`` (``n_dti``) and
        ``filled_score``.
    camera_motion : array_like, shape (N, 2, 3), optional
        Per-frame camera warps (as :func:`~utrack_core.refine.smooth_tracks`). Each filled
        frame interpolates the two end rows carried into its own pixels by the camera's
        warps (the earlier forward, the later backward; covariances through the warps'
        Jacobians): a straight line in the scene, not in the image. None or identities:
        the reference's output, bit for bit.

    Returns
    -------
    TrackResults
        The input rows and the filled rows (``origin == ORIGIN_FILLED``,
        ``detection_index == -1``), in the reference's output order. A filled box at
        fraction ``t`` of the gap has covariance ``(1 - t)**2 C1 + t**2 C2`` (the two
        rows' covariances, taken as independent) when `results` has covariances.

    Examples
    --------
    >>> r = TrackResults.from_arrays([1, 2, 3, 4, 5, 6, 9], [1] * 7, [[0, 0, 10, 10]] * 6
    ...     + [[6, 0, 16, 10]])
    >>> out = interpolate_tracks(r)
    >>> out.frames.tolist(), out.boxes[out.frames == 7, 0].tolist()
    ([1, 2, 3, 4, 5, 6, 7, 8, 9], [2.0])
    """
    cfg = RefineConfig() if config is None else config
    order, left, step = _fill_spans(results, cfg.interpolate_min_rows, cfg.interpolate_max_step)
    n_new = step - 1
    gap_of = np.repeat(np.arange(len(left)), n_new)
    offset = np.arange(int(n_new.sum())) - np.repeat(np.cumsum(n_new) - n_new, n_new) + 1
    li, ri = order[left[gap_of]], order[left[gap_of] + 1]
    f1 = results.frames[li].astype(np.float64)
    f2 = results.frames[ri].astype(np.float64)
    cur = offset + f1
    warps = as_frame_warps(camera_motion, int(results.frames.max()) if len(results) else 0)
    ends = _ends_at(results, li, ri, cur.astype(np.int64), warps)
    b1, b2 = _xywh(ends[0]), _xywh(ends[1])
    xywh = (cur - f1)[:, None] * (b2 - b1) / (f2 - f1)[:, None] + b1  # the reference's order
    boxes = np.column_stack([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]])
    covs = None
    if ends[2] is not None and ends[3] is not None:
        t = ((cur - f1) / (f2 - f1))[:, None, None]
        covs = (1 - t) ** 2 * ends[2] + t**2 * ends[3]
    filled = TrackResults.from_arrays(
        cur.astype(np.int64), results.ids[li], boxes, scores=np.full(len(li), cfg.filled_score),
        labels=results.labels[li], covariances=covs,
        origin=np.full(len(li), ORIGIN_FILLED), detection_index=np.full(len(li), -1),
    )  # fmt: skip
    return _reference_order(results, order, filled, results.ids[li])


def _ends_at(
    results: TrackResults, li: IntArray, ri: IntArray, cur: IntArray, warps: FrameWarps | None
) -> tuple[FloatArray, FloatArray, FloatArray | None, FloatArray | None]:
    """Return the gap's end boxes (and covariances) in the pixels of frames `cur`."""
    covs = results.covariances
    c1, c2 = (None, None) if covs is None else (covs[li], covs[ri])
    if warps is None:
        return results.boxes[li], results.boxes[ri], c1, c2
    b1, c1 = warps.between(results.frames[li], cur).boxes(results.boxes[li], c1)
    b2, c2 = warps.between(results.frames[ri], cur).boxes(results.boxes[ri], c2)
    return b1, b2, c1, c2


def _xywh(boxes: FloatArray) -> FloatArray:
    return np.column_stack([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]])


def _reference_order(
    results: TrackResults, order: IntArray, filled: TrackResults, filled_ids: IntArray
) -> TrackResults:
    """Concatenate per track (rows, then filled rows), then argsort by frame as the reference."""
    both = _concat(results.take(order), filled)
    track = np.concatenate([results.ids[order], filled_ids])
    part = np.concatenate([np.zeros(len(order), np.int64), np.ones(len(filled), np.int64)])
    stacked = np.lexsort((part, track))  # stable: keeps input order and fill order
    both = both.take(stacked)
    # the reference sorts a float64 table with the default (not stable) quicksort
    return both.take(np.argsort(both.frames.astype(np.float64)))


def _concat(a: TrackResults, b: TrackResults) -> TrackResults:
    covs = None
    if a.covariances is not None and b.covariances is not None:
        covs = np.concatenate([a.covariances, b.covariances])
    return TrackResults(
        frames=np.concatenate([a.frames, b.frames]), ids=np.concatenate([a.ids, b.ids]),
        boxes=np.concatenate([a.boxes, b.boxes]), scores=np.concatenate([a.scores, b.scores]),
        labels=np.concatenate([a.labels, b.labels]), covariances=covs,
        origin=np.concatenate([a.origin, b.origin]),
        detection_index=np.concatenate([a.detection_index, b.detection_index]),
    )  # fmt: skip
