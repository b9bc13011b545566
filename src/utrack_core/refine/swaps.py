"""Swap repair: give back the people two coexisting tracks exchanged where they met.

Most identity switches left after camera-motion compensation and smoothing are swaps
between two tracks that exist at the same time (docs/offline.md, switch anatomy): where
two people cross or one hides the other, the online tracker, deciding with the past only,
lets the two tracks exchange people. Offline both tracks' futures are known: at each
meeting (the two boxes overlap), each track is cut into the fragment before and the one
after, the forward prediction of each "before" fragment is compared with the backward
prediction of each "after" fragment (the stitching machinery, with both covariances, over
the whole state: position, aspect, height and their velocities), and the two fragments
after the meeting exchange ids when the exchanged pairing is clearly the more likely.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _iou_pairs_trusted
from ..kalman import Gaussian
from ._results import ORIGIN_TRACKER, TrackResults
from ._warps import FrameWarps, as_frame_warps
from .config import RefineConfig
from .stitch import _end_states, _meet, _pair_mahalanobis_sq

__all__ = ["SwapEvents", "resolve_swaps", "swap_events"]


@dataclass(frozen=True, slots=True)
class SwapEvents:
    """The meetings :func:`resolve_swaps` decided, in the order it decided them.

    Attributes
    ----------
    spans : ndarray of int64, shape (K, 2)
        First and last frame whose rows of the two tracks exchange ids if `exchanged`
        (from the middle of the meeting on).
    ids : ndarray of int64, shape (K, 2)
        The two track ids (as they were when the exchange was decided).
    rows : ndarray of int64, shape (K, 4)
        Rows of the input: the first track's last row before the meeting and its first
        row after it, then the same two of the second track.
    gain : ndarray of float64, shape (K,)
        ``-2 ln`` likelihood of keeping minus that of exchanging (> 0: exchanging fits
        better).
    exchanged : ndarray of bool, shape (K,)
        ``gain > swap_margin``.
    """

    spans: IntArray
    ids: IntArray
    rows: IntArray
    gain: FloatArray
    exchanged: BoolArray


def _overlaps(results: TrackResults, cfg: RefineConfig) -> IntArray:
    """(P, 3) ``id_a < id_b, frame`` of the tracker rows that overlap by ``swap_min_iou``."""
    keep = np.flatnonzero(results.origin == ORIGIN_TRACKER)
    order = keep[np.argsort(results.frames[keep], kind="stable")]
    frames = results.frames[order]
    bounds = np.flatnonzero(np.diff(frames, prepend=-1, append=-1))
    found = [np.zeros((0, 3), np.int64)]
    for a, b in itertools.pairwise(bounds):  # a few tens of boxes a frame
        i, j = np.triu_indices(int(b - a), 1)
        rows = order[a:b]
        iou = _iou_pairs_trusted(results.boxes[rows[i]], results.boxes[rows[j]])
        hit = iou >= cfg.swap_min_iou
        ia, ib = results.ids[rows[i[hit]]], results.ids[rows[j[hit]]]
        found.append(np.stack([np.minimum(ia, ib), np.maximum(ia, ib),
                               np.full(len(ia), frames[a])], axis=1))
    pf: IntArray = np.concatenate(found)
    out: IntArray = pf[np.lexsort((pf[:, 2], pf[:, 1], pf[:, 0]))]
    return out


def _meetings(pf: IntArray, cfg: RefineConfig) -> IntArray:
    """(M, 4) ``id_a, id_b, first, last``: each pair's runs of consecutive overlapping frames.

    Runs of at most ``swap_max_overlap`` frames, ordered by first frame.
    """
    if not len(pf):
        return np.zeros((0, 4), np.int64)
    new = np.ones(len(pf), dtype=np.bool_)
    new[1:] = (pf[1:, 0] != pf[:-1, 0]) | (pf[1:, 1] != pf[:-1, 1]) | (
        pf[1:, 2] != pf[:-1, 2] + 1)
    start = np.flatnonzero(new)
    end = np.append(start[1:], len(pf)) - 1
    runs = np.stack([pf[start, 0], pf[start, 1], pf[start, 2], pf[end, 2]], axis=1)
    runs = runs[runs[:, 3] - runs[:, 2] + 1 <= cfg.swap_max_overlap]
    out: IntArray = runs[np.lexsort((runs[:, 1], runs[:, 0], runs[:, 2]))]
    return out


def _rows(ids: IntArray, frames: IntArray, tracker: BoolArray, tid: int, lo: int,
          hi: int) -> IntArray:
    """Tracker rows of track `tid` in frames ``lo..hi``, in row order."""
    return np.flatnonzero(tracker & (ids == tid) & (frames >= lo) & (frames <= hi))


def _gain(results: TrackResults, rows: list[IntArray], keep: list[tuple[int, int]],
          exchange: list[tuple[int, int]], cfg: RefineConfig, warps: FrameWarps | None) -> float:
    """``-2 ln`` likelihood of the `keep` joints minus the `exchange` joints.

    A joint ``(i, j)``: fragment ``i``'s forward prediction and fragment ``j``'s backward
    prediction meet in the middle frame between them (as stitching's), ``d^2 + ln det S``
    over the whole 8-D state with both covariances.
    """
    parts = results.take(np.concatenate(rows))
    frag = parts.replace_columns(ids=np.repeat(np.arange(len(rows)), [len(r) for r in rows]))
    end, start, first, last = _end_states(frag, np.arange(len(rows)), cfg, warps)
    i, j = np.array(keep + exchange).T
    gap = first[j] - last[i]
    ahead = (gap + 1) // 2
    a, b = _meet(Gaussian(end.mean[i], end.cov[i]), last[i], ahead,
                 Gaussian(start.mean[j], start.cov[j]), first[j], gap - ahead, cfg.motion, warps)
    nll = _pair_mahalanobis_sq(a, b, np.eye(8)) + np.linalg.slogdet(a.cov + b.cov)[1]
    return float(nll[: len(keep)].sum() - nll[len(keep):].sum())


#: Joints of the fragments (a before, a after, b before, b after): keep, exchange.
_KEEP, _EXCHANGE = [(0, 1), (2, 3)], [(0, 3), (2, 1)]


def swap_events(
    results: TrackResults,
    *,
    config: RefineConfig | None = None,
    camera_motion: npt.ArrayLike | FrameWarps | None = None,
) -> tuple[IntArray, SwapEvents]:
    """Decide every meeting of two tracks: keep their ids or exchange them.

    Parameters
    ----------
    results : TrackResults
        One sequence's rows.
    config : RefineConfig, optional
        ``swap_min_iou``, ``swap_max_overlap``, ``swap_context``, ``swap_min_rows``,
        ``swap_margin`` and ``motion``.
    camera_motion : array_like, shape (N, 2, 3), optional
        Per-frame camera warps, as for :func:`~utrack_core.refine.stitch_tracks`.

    Returns
    -------
    ids : ndarray of int64, shape (R,)
        The new id of every row (the input's ids where nothing was exchanged).
    events : SwapEvents
        Every meeting with four long enough fragments, exchanged or not.

    Notes
    -----
    A meeting is a run of at most ``swap_max_overlap`` consecutive frames where the two
    boxes overlap by IoU ``>= swap_min_iou``; meetings are decided one at a time in order
    of their first frame, each on the ids the earlier decisions left. Each track's last
    ``swap_context`` frames before the meeting and first ``swap_context`` after it are
    filtered forward (backward) with ``motion`` as stitching does; each pairing of a
    "before" with an "after" fragment compares the forward and the backward prediction
    in the middle frame between them, ``d^2 + ln det S`` over the 8-D state (``S``: both
    covariances). The rows after that frame exchange ids when keeping costs more than
    exchanging, summed over the two pairs, by more than ``swap_margin``.
    """
    cfg = RefineConfig() if config is None else config
    ids = results.ids.copy()
    found: list[tuple[list[int], list[int], list[int], float]] = []
    if len(results) >= 2:
        warps = as_frame_warps(camera_motion, int(results.frames.max()))
        tracker = results.origin == ORIGIN_TRACKER
        last_frame = int(results.frames.max())
        for id_a, id_b, f0, f1 in _meetings(_overlaps(results, cfg), cfg).tolist():
            at = (results.frames == f0) & tracker  # the ids these two tracks have now
            pair = [int(ids[at & (results.ids == t)][0]) for t in (id_a, id_b)]
            rows = [r for t in pair for r in (
                _rows(ids, results.frames, tracker, t, f0 - cfg.swap_context, f0 - 1),
                _rows(ids, results.frames, tracker, t, f1 + 1, f1 + cfg.swap_context))]
            if min(len(r) for r in rows) < max(cfg.swap_min_rows, 1):
                continue
            better = _gain(results, rows, _KEEP, _EXCHANGE, cfg, warps)
            ends = [int(rows[0][-1]), int(rows[1][0]), int(rows[2][-1]), int(rows[3][0])]
            meet = (int(results.frames[ends[0]]) + int(results.frames[ends[1]]) + 1) // 2
            found.append(([meet + 1, last_frame], pair, ends, better))
            if better > cfg.swap_margin:
                later = results.frames > meet
                a, b = later & (ids == pair[0]), later & (ids == pair[1])
                ids[a], ids[b] = pair[1], pair[0]
    gain = np.array([g for *_, g in found], dtype=np.float64)
    return ids, SwapEvents(
        np.array([f[0] for f in found], np.int64).reshape(-1, 2),
        np.array([f[1] for f in found], np.int64).reshape(-1, 2),
        np.array([f[2] for f in found], np.int64).reshape(-1, 4), gain, gain > cfg.swap_margin,
    )


def resolve_swaps(
    results: TrackResults,
    *,
    config: RefineConfig | None = None,
    camera_motion: npt.ArrayLike | FrameWarps | None = None,
) -> TrackResults:
    """Exchange the ids of two tracks after they meet when their motion says they swapped.

    Parameters
    ----------
    results : TrackResults
        One sequence's rows.
    config : RefineConfig, optional
        The ``swap_*`` settings and ``motion`` (:func:`swap_events`).
    camera_motion : array_like, shape (N, 2, 3), optional
        Per-frame camera warps, as for :func:`~utrack_core.refine.stitch_tracks`.

    Returns
    -------
    TrackResults
        The same rows in the same order with some ids exchanged (boxes unchanged); the
        input itself when nothing was exchanged.

    Examples
    --------
    >>> frames = list(range(1, 21))
    >>> a = [[4.0 * f, 0, 4.0 * f + 40, 100] for f in frames]       # tall, walks right
    >>> b = [[80 - 4.0 * f, 0, 120 - 4.0 * f, 60] for f in frames]  # short, walks left
    >>> swapped = a[:10] + b[10:], b[:10] + a[10:]                  # ids swap at frame 11
    >>> r = TrackResults.from_arrays(frames * 2, [1] * 20 + [2] * 20, [*swapped[0], *swapped[1]])
    >>> out = resolve_swaps(r)
    >>> out.ids[r.boxes[:, 3] == 100].tolist() == [1] * 20
    True
    """
    ids, events = swap_events(results, config=config, camera_motion=camera_motion)
    return results.replace_columns(ids=ids) if events.exchanged.any() else results
