"""Pieces shared by the trackers: the input check of ``update`` and the relaxation stage.

The numeric kernels live in modules of their own (:mod:`._np_geom`, :mod:`._np_track`,
:mod:`utrack_core.kalman`, :mod:`utrack_core.matching` and their numba twins); the trackers
get them through their kernel set (:mod:`._backend`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._typing import FloatArray, IntArray
from ..config import UncertaintyConfig
from ..detections import Detections
from ..errors import UtrackError
from ..matching import _iou_pairs as iou_pairs
from ..matching import _solve_full as solve_full
from ..matching import greedy_edges
from ._np_geom import entropy, giou_dense, giou_pairs, relaxed

if TYPE_CHECKING:
    from ._backend import Kernels

__all__ = ["check_frame", "relaxation_match"]

#: Frames whose ``T * D`` exceeds this use the sparse overlaps (``matching._iou_pairs``)
#: in the trackers' IoU rounds (read at call time, so tests can lower it).
SPARSE_MIN_CELLS = 12000
#: Above this many (track, detection) cells the relaxation stage uses overlapping pairs.
RELAXATION_SPARSE_MIN_CELLS = 6400
_EMPTY_PAIRS = np.zeros((0, 2), dtype=np.int64)


def check_frame(detections: object, frame_gap: int) -> Detections:
    """Validate the arguments of ``update``."""
    if not isinstance(detections, Detections):
        raise UtrackError(
            f"update() takes a Detections, got {type(detections).__name__}; "
            "build one with Detections(boxes=..., scores=...) or Detections.from_array"
        )
    if isinstance(frame_gap, bool) or not isinstance(frame_gap, (int, np.integer)) or frame_gap < 1:
        raise UtrackError(f"frame_gap must be an integer >= 1, got {frame_gap!r}")
    return detections


def relaxation_match(
    track_obs_boxes: FloatArray,
    track_obs_covs: FloatArray,
    dets: Detections,
    det_idx: IntArray,
    unc: UncertaintyConfig,
    *,
    track_labels: IntArray | None = None,
    solver: str = "numpy",
    kern: Kernels | None = None,
) -> IntArray:
    """Run the relaxation stage (SPEC 3-4): GIoU of enlarged boxes, Hungarian or entropy-greedy.

    Rows are the candidate tracks (their last observed detection box and covariance),
    columns the candidate detections ``det_idx``. A pair is allowed iff
    ``GIoU >= relaxation_min_giou`` (times the detection score when
    ``relaxation_score_weighted``). Returns local (row, col) pairs sorted by row.
    `solver` is a resolved solver name (``matching._best_solver``); `kern` the
    kernels to use (None: the NumPy ones of this module).
    """
    # The entropies and the greedy pass stay NumPy on every back-end: their numba twins
    # bought nothing measurable (benchmarks/kernel_ablation.py, docs/speed.md).
    relax, giou_d = (relaxed, giou_dense) if kern is None else (kern.relaxed, kern.giou_dense)
    ent, greedy = entropy, greedy_edges
    n_t, n_d = len(track_obs_boxes), len(det_idx)
    dense_giou = not (unc.relaxation_min_giou > 0 and n_t * n_d > RELAXATION_SPARSE_MIN_CELLS)
    covs = None if dets.covariances is None else dets.covariances[det_idx]
    t_boxes = relax(track_obs_boxes, track_obs_covs, unc.ellipse_prob)
    d_boxes = relax(dets.boxes[det_idx], covs, unc.ellipse_prob)
    det_scores = dets.scores[det_idx]
    # GIoU >= min_giou > 0 needs a positive intersection, so the overlapping pairs suffice.
    if not dense_giou:
        rel = iou_pairs(t_boxes, d_boxes, 0.0)
        rows, cols = rel.rows, rel.cols
        giou = giou_pairs(t_boxes[rows], d_boxes[cols])
        score = giou * det_scores[cols] if unc.relaxation_score_weighted else giou
        keep = score >= unc.relaxation_min_giou
        rows, cols, giou = rows[keep], cols[keep], giou[keep]
    else:
        giou_m = giou_d(t_boxes, d_boxes)
        score_m = giou_m * det_scores[None, :] if unc.relaxation_score_weighted else giou_m
        rows, cols = np.nonzero(score_m >= unc.relaxation_min_giou)
        giou = giou_m[rows, cols]
    if track_labels is not None:
        same = track_labels[rows] == dets.labels[det_idx][cols]
        rows, cols, giou = rows[same], cols[same], giou[same]
    cost = 1.0 - giou
    if unc.greedy_matching:
        def entropy_of(c: IntArray) -> FloatArray:
            return ent(None if covs is None else covs[c], len(c))

        key = entropy_of if unc.greedy_order == "entropy" else None
        return greedy(rows, cols, cost, n_t, n_d, key)
    if len(rows) == 0:
        return _EMPTY_PAIRS
    # "filter" gating with forbidden pairs (as hungarian): forbidden pairs get a cost no
    # combination of allowed pairs reaches, and are dropped after solving.
    finite = np.zeros((n_t, n_d), dtype=bool)
    finite[rows, cols] = True
    big = (float(np.abs(cost).max()) + 1.0) * (min(n_t, n_d) + 1) * 2.0
    dense = np.full((n_t, n_d), big if not finite.all() else 0.0)
    dense[rows, cols] = cost
    pairs = solve_full(dense, solver)
    return pairs[finite[pairs[:, 0], pairs[:, 1]]]


