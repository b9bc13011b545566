"""Per-frame CLEAR MOT decisions for error pictures: false negatives, false positives, id switches.

A small pure-NumPy re-implementation of the per-frame matching of TrackEval's CLEAR
metric (``trackeval/metrics/clear.py``, MIT, (c) 2020 Jonathon Luiten) and of the
MOTChallenge preprocessing (``trackeval/datasets/mot_challenge_2d_box.py``), written from
the published rules so that every box can be coloured. Per frame:

1. *Preprocessing* (``preprocess=True``): track boxes matched (IoU >= 0.5, optimal
   assignment) to a gt box of a distractor class are ignored; gt rows marked ``conf == 0``
   or of a class outside `target_classes` are ignored (neither FN nor matchable).
   Ground truth without classes (MOT15, label -1) has no distractors and every row with
   ``conf != 0`` is a target, as TrackEval's ``BENCHMARK=MOT15``.
2. *Matching*: score ``1000 * [track id == the id this gt id had at the previous
   evaluated frame] + IoU``, pairs with ``IoU < threshold`` are forbidden, and the
   assignment maximising the total score is taken. So a match is continued whenever it
   is still valid, and IoU decides otherwise.
3. *Errors*: unmatched target gt boxes are false negatives, unmatched (not ignored) track
   boxes false positives, and a matched gt id whose previous match, *any number of frames
   earlier*, was a different track id is an id switch (CLEAR MOT, Bernardin & Stiefelhagen
   2008).

As in TrackEval, "the previous evaluated frame" skips frames without gt or without
tracks. The result approximates TrackEval's decisions: our assignment solver
(:func:`~utrack_core.matching.linear_sum_assignment_numpy`) may break exact ties
differently from SciPy's, and TrackEval removes distractor matches with a separate
assignment that ignores the id bonus (we do the same). The totals equal TrackEval's
CLEAR ``FN``, ``FP`` and ``IDSW`` on the sequences we test (``tests/viz``).
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import box_iou
from ..errors import UtrackError
from ..io.annotations import UNKNOWN, Annotations
from ..matching import linear_sum_assignment_numpy

__all__ = [
    "CLEAR_IOU_THRESHOLD",
    "CONTINUATION_BONUS",
    "MOT17_DISTRACTOR_CLASSES",
    "MOT_PEDESTRIAN_CLASSES",
    "ErrorCounts",
    "FrameErrors",
    "clear_frame_errors",
    "count_errors",
]

#: CLEAR MOT's match threshold on IoU (TrackEval ``THRESHOLD``).
CLEAR_IOU_THRESHOLD = 0.5
#: Score added to a pair that continues the previous frame's match (TrackEval's 1000).
CONTINUATION_BONUS = 1000.0
#: Tolerance of the threshold and the "actually matched" test (TrackEval: float eps).
_EPS = float(np.finfo(np.float64).eps)
#: MOT16/17 distractor classes: person on vehicle, static person, distractor, reflection.
MOT17_DISTRACTOR_CLASSES: tuple[int, ...] = (2, 7, 8, 12)
#: Target classes of the MOTChallenge pedestrian evaluation.
MOT_PEDESTRIAN_CLASSES: tuple[int, ...] = (1,)


@dataclass(frozen=True, slots=True, eq=False)
class FrameErrors:
    """The CLEAR decisions of one frame.

    Row indices refer to the frame's gt rows (G) and result rows (T) in their input order;
    every row is kept, ignored ones are flagged.

    Attributes
    ----------
    frame : int
        Frame number (as in the files, from 1).
    gt_ids : ndarray of int64, shape (G,)
        Ground-truth ids.
    gt_boxes : ndarray of float64, shape (G, 4)
        Ground-truth boxes, xyxy pixels.
    gt_ignored : ndarray of bool, shape (G,)
        Not a target (zero-marked or non-target class): never FN, never matched.
    track_ids : ndarray of int64, shape (T,)
        Result track ids.
    track_boxes : ndarray of float64, shape (T, 4)
        Result boxes, xyxy pixels.
    track_ignored : ndarray of bool, shape (T,)
        Removed by preprocessing (matched to a distractor gt box): never FP.
    matches : ndarray of int64, shape (K, 2)
        Matched ``(gt_row, track_row)`` pairs, sorted by gt row.
    false_negative : ndarray of bool, shape (G,)
        Target gt rows left unmatched.
    false_positive : ndarray of bool, shape (T,)
        Result rows (not ignored) left unmatched.
    id_switch : ndarray of bool, shape (K,)
        Per match: its gt id was last matched to a different track id.
    previous_track_id : ndarray of int64, shape (K,)
        Per match: the track id of the gt id's previous match, -1 if none.
    """

    frame: int
    gt_ids: IntArray
    gt_boxes: FloatArray
    gt_ignored: BoolArray
    track_ids: IntArray
    track_boxes: FloatArray
    track_ignored: BoolArray
    matches: IntArray
    false_negative: BoolArray
    false_positive: BoolArray
    id_switch: BoolArray
    previous_track_id: IntArray

    @property
    def counts(self) -> ErrorCounts:
        """The frame's TP, FN, FP and IDSW counts."""
        return ErrorCounts(
            tp=len(self.matches),
            fn=int(self.false_negative.sum()),
            fp=int(self.false_positive.sum()),
            idsw=int(self.id_switch.sum()),
        )


@dataclass(frozen=True, slots=True)
class ErrorCounts:
    """CLEAR MOT counts.

    Attributes
    ----------
    tp, fn, fp, idsw : int
        Matches, false negatives, false positives and identity switches.
    """

    tp: int = 0
    fn: int = 0
    fp: int = 0
    idsw: int = 0

    def __add__(self, other: ErrorCounts) -> ErrorCounts:
        return ErrorCounts(
            self.tp + other.tp, self.fn + other.fn, self.fp + other.fp, self.idsw + other.idsw
        )

    @property
    def mota(self) -> float:
        """``1 - (FN + FP + IDSW) / (TP + FN)`` (1.0 for no ground truth), a fraction."""
        gt = max(1, self.tp + self.fn)
        return 1.0 - (self.fn + self.fp + self.idsw) / gt


def count_errors(frames: Iterable[FrameErrors]) -> ErrorCounts:
    """Sum the counts of frames.

    Parameters
    ----------
    frames : iterable of FrameErrors
        E.g. the output of :func:`clear_frame_errors`.

    Returns
    -------
    ErrorCounts

    Examples
    --------
    >>> count_errors([])
    ErrorCounts(tp=0, fn=0, fp=0, idsw=0)
    """
    total = ErrorCounts()
    for f in frames:
        total = total + f.counts
    return total


def _max_score_pairs(score: FloatArray) -> tuple[IntArray, IntArray]:
    """Optimal assignment maximising `score` (G, T); keep pairs with score > eps."""
    if score.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty.copy()
    rows, cols = linear_sum_assignment_numpy(-score)
    keep = score[rows, cols] > _EPS
    return rows[keep], cols[keep]


def _as_frame_map(
    pairs: Iterable[tuple[int, Annotations]] | Mapping[int, Annotations], name: str
) -> dict[int, Annotations]:
    items = pairs.items() if isinstance(pairs, Mapping) else pairs
    out: dict[int, Annotations] = {}
    for frame, ann in items:
        if not isinstance(ann, Annotations):
            raise UtrackError(
                f"{name} must hold (frame, Annotations) pairs, got {type(ann).__name__} "
                f"at frame {frame!r} (read files with utrack_core.io.read_mot_ground_truth "
                "or read_mot_results)"
            )
        f = int(frame)
        if f in out:
            raise UtrackError(f"{name}: frame {f} appears twice")
        out[f] = ann
    return out


def clear_frame_errors(
    gt: Iterable[tuple[int, Annotations]] | Mapping[int, Annotations],
    results: Iterable[tuple[int, Annotations]] | Mapping[int, Annotations],
    *,
    iou_threshold: float = CLEAR_IOU_THRESHOLD,
    preprocess: bool = True,
    distractor_classes: Collection[int] = MOT17_DISTRACTOR_CLASSES,
    target_classes: Collection[int] | None = MOT_PEDESTRIAN_CLASSES,
) -> list[FrameErrors]:
    """Match tracker results to ground truth frame by frame, as CLEAR MOT does.

    Parameters
    ----------
    gt : iterable of (int, Annotations) or mapping of int to Annotations
        Ground truth per frame (:func:`~utrack_core.io.read_mot_ground_truth`): ids,
        xyxy boxes in pixels, ``ignore`` (``conf == 0``), ``labels`` (class, -1 unknown).
    results : iterable of (int, Annotations) or mapping of int to Annotations
        Tracker output per frame (:func:`~utrack_core.io.read_mot_results`).
    iou_threshold : float, keyword-only
        A pair can match when its IoU is at least this, in (0, 1].
    preprocess : bool, keyword-only
        Apply the MOTChallenge preprocessing (module docstring). ``False``: every gt row
        not marked ``ignore`` is a target and no track is ignored.
    distractor_classes : collection of int, keyword-only
        Gt classes whose matched tracks are ignored (MOT17 default; ``()`` for none).
    target_classes : collection of int or None, keyword-only
        Gt classes that are targets; gt rows of other known classes are ignored. Rows
        with label -1 (no class column) are always targets. ``None``: every class.

    Returns
    -------
    list of FrameErrors
        One per frame present in `gt` or `results`, in increasing frame order. A frame
        missing from one of them counts as empty there.

    Raises
    ------
    UtrackError
        If an input does not hold ``(frame, Annotations)`` pairs, a frame repeats, or
        `iou_threshold` is not in (0, 1].

    Examples
    --------
    gt id 1 is covered by track 5, then by track 6 (an id switch); gt id 2 is missed
    once, and track 9 covers nothing:

    >>> box = [[0., 0., 10., 10.]]
    >>> gt = {1: Annotations(ids=[1], boxes=box),
    ...       2: Annotations(ids=[1, 2], boxes=box + [[50., 50., 60., 60.]])}
    >>> res = {1: Annotations(ids=[5, 9], boxes=box + [[90., 0., 99., 9.]]),
    ...        2: Annotations(ids=[6], boxes=box)}
    >>> [f.counts for f in clear_frame_errors(gt, res)]  # doctest: +NORMALIZE_WHITESPACE
    [ErrorCounts(tp=1, fn=0, fp=1, idsw=0), ErrorCounts(tp=1, fn=1, fp=0, idsw=1)]
    """
    threshold = float(iou_threshold)
    if not 0.0 < threshold <= 1.0:
        raise UtrackError(f"iou_threshold must lie in (0, 1], got {iou_threshold!r}")
    gt_map = _as_frame_map(gt, "gt")
    res_map = _as_frame_map(results, "results")
    distractors = np.asarray(sorted({int(c) for c in distractor_classes}), dtype=np.int64)
    targets = (
        None
        if target_classes is None
        else np.asarray(sorted({int(c) for c in target_classes}), dtype=np.int64)
    )
    empty = Annotations(ids=np.zeros(0, dtype=np.int64), boxes=np.zeros((0, 4)))
    last_match: dict[int, int] = {}  # gt id -> track id of its latest match (IDSW)
    previous_frame: dict[int, int] = {}  # gt id -> track id at the previous evaluated frame
    out: list[FrameErrors] = []
    for frame in sorted(gt_map.keys() | res_map.keys()):
        g = gt_map.get(frame, empty)
        r = res_map.get(frame, empty)
        iou = box_iou(g.boxes, r.boxes)  # (G, T)
        valid = iou >= threshold - _EPS
        gt_ignored = np.array(g.ignore, dtype=bool)
        track_ignored = np.zeros(len(r), dtype=bool)
        if preprocess:
            if len(distractors) and len(g) and len(r):
                rows, cols = _max_score_pairs(np.where(valid, iou, 0.0))
                on_distractor = np.isin(g.labels[rows], distractors)
                track_ignored[cols[on_distractor]] = True
            if targets is not None:
                known = g.labels != UNKNOWN
                gt_ignored |= known & ~np.isin(g.labels, targets)
        gt_rows = np.flatnonzero(~gt_ignored)
        tr_rows = np.flatnonzero(~track_ignored)
        pairs = np.zeros((0, 2), dtype=np.int64)
        if len(gt_rows) and len(tr_rows):
            sub_valid = valid[np.ix_(gt_rows, tr_rows)]
            ids = g.ids[gt_rows].tolist()
            prev = np.array([previous_frame.get(i, 0) for i in ids], dtype=np.int64)
            has_prev = np.array([i in previous_frame for i in ids], dtype=bool)
            cont = (r.ids[tr_rows][None, :] == prev[:, None]) & has_prev[:, None]
            score = np.where(
                sub_valid, CONTINUATION_BONUS * cont + iou[np.ix_(gt_rows, tr_rows)], 0.0
            )
            rows, cols = _max_score_pairs(score)
            pairs = np.stack([gt_rows[rows], tr_rows[cols]], axis=1).astype(np.int64)
            pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
        matched_gt_ids = g.ids[pairs[:, 0]]
        matched_track_ids = r.ids[pairs[:, 1]]
        previous = np.array(
            [last_match.get(int(i), -1) for i in matched_gt_ids], dtype=np.int64
        ).reshape(-1)
        had = np.array([int(i) in last_match for i in matched_gt_ids], dtype=bool).reshape(-1)
        switch = had & (previous != matched_track_ids)
        false_negative = ~gt_ignored
        false_negative[pairs[:, 0]] = False
        false_positive = ~track_ignored
        false_positive[pairs[:, 1]] = False
        for gid, tid in zip(matched_gt_ids.tolist(), matched_track_ids.tolist(), strict=True):
            last_match[gid] = tid
        if len(gt_rows) and len(tr_rows):  # TrackEval skips frames with either side empty
            previous_frame = dict(
                zip(matched_gt_ids.tolist(), matched_track_ids.tolist(), strict=True)
            )
        out.append(
            FrameErrors(
                frame=frame,
                gt_ids=g.ids,
                gt_boxes=g.boxes,
                gt_ignored=gt_ignored,
                track_ids=r.ids,
                track_boxes=r.boxes,
                track_ignored=track_ignored,
                matches=pairs,
                false_negative=false_negative,
                false_positive=false_positive,
                id_switch=switch,
                previous_track_id=np.where(had, previous, -1).astype(np.int64),
            )
        )
    return out
