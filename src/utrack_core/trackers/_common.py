"""Pieces shared by the trackers: input checks, class gating, the uncertainty kernels.

The kernels here are the trackers' trusted twins of public functions (which validate
their inputs on every call): :func:`ellipse_masks` of
:func:`utrack_core.ellipse.ellipse_filter`, :func:`relaxed` of
:func:`utrack_core.ellipse.relax_boxes`, :func:`entropy` of
:func:`utrack_core.ellipse.gaussian_entropy` and :func:`det_noise` of
:func:`utrack_core.kalman.detection_measurement_noise`. A ``Detections`` has been
validated once, at construction (finite, xyxy-ordered boxes; exactly symmetric PSD
covariances), so the trackers skip the repeated checks. ``tests/trackers/test_kernels.py``
checks each twin against its public function.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Literal

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..config import UncertaintyConfig
from ..detections import Detections
from ..ellipse import ENTROPY_JITTER, chi2_2dof_quantile
from ..errors import UtrackError
from ..kalman import MEASUREMENT_NOISE_RTOL, RELEASED_ASPECT_VARIANCE
from ._assign import iou_pairs, solve_full

if TYPE_CHECKING:
    from ._backend import Kernels

__all__ = [
    "check_frame",
    "class_gate",
    "det_noise",
    "ellipse_masks",
    "entropy",
    "giou_dense",
    "giou_pairs",
    "greedy_in_order",
    "positive_size",
    "relaxation_match",
    "relaxed",
]

#: Above this many (track, detection) cells the relaxation stage uses overlapping pairs.
RELAXATION_SPARSE_MIN_CELLS = 6400
_EMPTY_PAIRS = np.zeros((0, 2), dtype=np.int64)
_TINY = float(np.finfo(np.float64).tiny)
#: Jacobian rows of the box centre, d(cx, cy) / d(x1, y1, x2, y2), over a zero 4x4.
_JAC_CENTRE = np.array([[0.5, 0.0, 0.5, 0.0], [0.0, 0.5, 0.0, 0.5], [0.0] * 4, [0.0] * 4])
#: Flat (4x4) positions of the corner blocks' entries: top-left then bottom-right.
_CORNER_A, _CORNER_B, _CORNER_D = np.array([0, 10]), np.array([1, 11]), np.array([5, 15])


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


def positive_size(boxes: FloatArray) -> BoolArray:
    """Boxes with positive width and height (the motion models need an aspect ratio)."""
    return (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])


def class_gate(cost: FloatArray, track_labels: IntArray, det_labels: IntArray) -> FloatArray:
    """Forbid (+inf) pairs of different classes."""
    if cost.size == 0:
        return cost
    return np.where(track_labels[:, None] == det_labels[None, :], cost, np.inf)


# --------------------------------------------------------------------------- kernels
def ellipse_masks(
    dets: Detections, unc: UncertaintyConfig
) -> tuple[BoolArray | None, BoolArray | None]:
    """Return the ellipse filter of every detection at ``tau1`` and ``tau2`` (None when off).

    Same rules as :func:`utrack_core.ellipse.ellipse_filter` without ``image_size``
    (the trackers never clip), computed once per frame for both thresholds.
    """
    covs = dets.covariances
    if not unc.ellipse_filter or covs is None:
        return None, None
    boxes = dets.boxes
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    r2 = chi2_2dof_quantile(unc.ellipse_prob)
    flat = covs.reshape(len(covs), 16)
    if unc.ellipse_rule == "axis_aligned":
        ext = np.sqrt(r2 * flat[:, ::5])
        major = np.maximum(ext[:, 0], ext[:, 2])
        minor = np.maximum(ext[:, 1], ext[:, 3])
    else:
        # Both corner blocks at once, with the arithmetic of ellipse._semi_axes_2x2; laid
        # out (2, K) so that every operation runs along the K detections.
        flat_t = flat.T
        a, b, d = flat_t[_CORNER_A], flat_t[_CORNER_B], flat_t[_CORNER_D]
        mid = 0.5 * (a + d)
        lam_max = mid + np.hypot(0.5 * (a - d), b)
        det = a * d - b * b
        pos = lam_max > 0
        lam_min = np.where(pos, det / np.where(pos, lam_max, 1.0), 0.0)
        np.maximum(lam_max, 0.0, out=lam_max)
        np.maximum(lam_min, 0.0, out=lam_min)
        major = np.sqrt(r2 * np.maximum(lam_max[0], lam_max[1]))
        minor = np.sqrt(r2 * np.maximum(lam_min[0], lam_min[1]))
    if unc.ellipse_rule == "released":
        major = np.trunc(2.0 * major) / 2.0
        minor = np.trunc(2.0 * minor) / 2.0
        return (
            (major < unc.tau1 * w) & (minor < unc.tau1 * h),
            (major < unc.tau2 * w) & (minor < unc.tau2 * h),
        )
    return (
        (major <= unc.tau1 * w) & (minor <= unc.tau1 * h),
        (major <= unc.tau2 * w) & (minor <= unc.tau2 * h),
    )


def relaxed(boxes: FloatArray, covs: FloatArray | None, prob: float) -> FloatArray:
    """Boxes (K, 4) enlarged to their corner-ellipse extremities (copies; None = as is)."""
    out = boxes.copy()
    if covs is None:
        return out
    ext = np.sqrt(chi2_2dof_quantile(prob) * np.diagonal(covs, axis1=1, axis2=2))
    out[:, :2] -= ext[:, :2]
    out[:, 2:] += ext[:, 2:]
    return out


def entropy(covs: FloatArray | None, n: int) -> FloatArray:
    """Differential entropy (K,) of 4-D box Gaussians, jittered where singular; zeros if None."""
    if covs is None:
        return np.zeros(n)
    sign, logdet = np.linalg.slogdet(covs)
    singular = sign <= 0
    if singular.any():
        _, logdet_j = np.linalg.slogdet(covs[singular] + ENTROPY_JITTER * np.eye(4))
        logdet = logdet.copy()
        logdet[singular] = logdet_j
    out: FloatArray = 0.5 * logdet + 2.0 * (1.0 + np.log(2.0 * np.pi))
    return out


def det_noise(
    boxes: FloatArray,
    covs: FloatArray,
    fmt: Literal["cxcyah", "cxcysr"],
    mode: Literal["jacobian", "released"],
) -> FloatArray:
    """Detector covariances mapped to the filter's measurement noise R (K, 4, 4).

    The arithmetic of :func:`utrack_core.kalman.detection_measurement_noise`, relative
    floor included, for trusted inputs.
    """
    k = len(boxes)
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    J = np.empty((k, 4, 4))
    J[:] = _JAC_CENTRE  # rows cx, cy; the size rows are filled below
    # a = w / h (cxcyah row 2, cxcysr row 3): d/d(x1, y1, x2, y2) = (-1/h, w/h^2, 1/h, -w/h^2)
    aspect = 2 if fmt == "cxcyah" else 3
    inv_h, w_h2 = -1 / h, w / h**2
    J[:, aspect, 0], J[:, aspect, 1] = inv_h, w_h2
    J[:, aspect, 2], J[:, aspect, 3] = -inv_h, -w_h2
    if fmt == "cxcyah":  # h: (0, -1, 0, 1)
        J[:, 3] = (0.0, -1.0, 0.0, 1.0)
    else:  # s = w h: (-h, -w, h, w)
        J[:, 2, 0], J[:, 2, 1], J[:, 2, 2], J[:, 2, 3] = -h, -w, h, w
    if mode == "released":
        J[:, aspect, :] = 0.0
    R = J @ covs @ J.swapaxes(-1, -2)
    if mode == "released":
        R[:, aspect, aspect] = RELEASED_ASPECT_VARIANCE
        if fmt == "cxcyah":
            keep = R[:, 3, 3].copy()
            R[:, 3, :] = 0.0
            R[:, :, 3] = 0.0
            R[:, 3, 3] = keep
    # The relative floor of detection_measurement_noise: |z| per coordinate, cx and cy by h.
    scale = np.empty((k, 4))
    scale[:, 0] = scale[:, 1] = h
    if fmt == "cxcyah":
        scale[:, 2], scale[:, 3] = np.abs(w / h), np.abs(h)
    else:
        scale[:, 2], scale[:, 3] = np.abs(w * h), np.abs(w / h)
    R.reshape(k, 16)[:, ::5] += (MEASUREMENT_NOISE_RTOL * scale) ** 2 + _TINY
    out: FloatArray = 0.5 * (R + R.swapaxes(-1, -2))
    return out


def greedy_in_order(
    rows: IntArray,
    cols: IntArray,
    cost: FloatArray,
    n_rows: int,
    n_cols: int,
    key: Callable[[IntArray], FloatArray] | None = None,
) -> IntArray:
    """Greedy matching visiting columns in a given order, over allowed edges.

    Each visited column takes its cheapest still-free row (ties: lowest row), as
    :func:`utrack_core.matching.greedy_ordered`. A column none of whose rows is wanted
    by another column cannot be disturbed and takes its cheapest row directly; only the
    columns that share a row are visited one by one, so only they need a sort key.

    Parameters
    ----------
    rows, cols : ndarray of int64, shape (E,)
        Allowed (row, column) pairs, each at most once.
    cost : ndarray of float64, shape (E,)
        Their costs.
    n_rows, n_cols : int
        Problem size.
    key : callable, optional
        Maps sorted column indices (C,) to their sort keys (C,); columns are visited by
        ascending key, ties by index. None visits them by index.

    Returns
    -------
    ndarray of int64, shape (K, 2)
        (row, col) pairs sorted by row.
    """
    if len(rows) == 0:
        return _EMPTY_PAIRS
    shared_row = np.bincount(rows, minlength=n_rows) > 1
    contested_col = np.zeros(n_cols, dtype=bool)
    contested_col[cols[shared_row[rows]]] = True
    easy = ~contested_col[cols]
    chunks = []
    if easy.any():
        r, c, w = rows[easy], cols[easy], cost[easy]
        o = np.lexsort((r, w, c))  # by column, then cost, then row
        r, c = r[o], c[o]
        first = np.ones(len(c), dtype=bool)
        first[1:] = c[1:] != c[:-1]
        chunks.append(np.column_stack([r[first], c[first]]))
    hard = ~easy
    if hard.any():
        r, c, w = rows[hard], cols[hard], cost[hard]
        contested = np.flatnonzero(contested_col)
        rank = np.zeros(n_cols, dtype=np.int64)
        if key is None:
            rank[contested] = np.arange(len(contested))
        else:
            rank[contested[np.argsort(key(contested), kind="stable")]] = np.arange(len(contested))
        o = np.lexsort((r, w, rank[c]))  # by visiting order, then cost, then row
        taken: set[int] = set()
        done_col = -1
        picked = []
        for ri, ci in zip(r[o].tolist(), c[o].tolist(), strict=True):
            if ci == done_col or ri in taken:
                continue
            taken.add(ri)
            done_col = ci
            picked.append((ri, ci))
        chunks.append(np.array(picked, dtype=np.int64).reshape(-1, 2))
    pairs = np.concatenate(chunks).astype(np.int64, copy=False)
    return pairs[np.argsort(pairs[:, 0], kind="stable")]


def giou_dense(a: FloatArray, b: FloatArray) -> FloatArray:
    """GIoU (T, D) of xyxy boxes with the arithmetic of ``box_giou``."""
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    bt = b.T
    iw = np.minimum(a[:, 2:3], bt[2]) - np.maximum(a[:, 0:1], bt[0])
    ih = np.minimum(a[:, 3:4], bt[3]) - np.maximum(a[:, 1:2], bt[1])
    inter = np.where((iw > 0) & (ih > 0), iw * ih, 0.0)
    union = (area_a[:, None] + area_b[None, :]) - inter
    enclose = (np.maximum(a[:, 2:3], bt[2]) - np.minimum(a[:, 0:1], bt[0])) * (
        np.maximum(a[:, 3:4], bt[3]) - np.minimum(a[:, 1:2], bt[1])
    )
    if union.size and union.min() > 0 and enclose.min() > 0:
        # The usual case, with the same values as the masked expressions below.
        penalty = np.maximum(enclose - union, 0.0)
        penalty /= enclose
        fast: FloatArray = inter / union
        fast -= penalty
        return fast
    iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    penalty = np.maximum(enclose - union, 0.0)
    out: FloatArray = iou - np.where(
        enclose > 0, penalty / np.where(enclose > 0, enclose, 1.0), 0.0
    )
    return out


def giou_pairs(a: FloatArray, b: FloatArray) -> FloatArray:
    """GIoU (E,) of box pairs ``a[i], b[i]`` with the arithmetic of ``box_giou``."""
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    iw = np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
    ih = np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
    inter = np.where((iw > 0) & (ih > 0), iw * ih, 0.0)
    union = (area_a + area_b) - inter
    enclose = (np.maximum(a[:, 2], b[:, 2]) - np.minimum(a[:, 0], b[:, 0])) * (
        np.maximum(a[:, 3], b[:, 3]) - np.minimum(a[:, 1], b[:, 1])
    )
    iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    penalty = np.maximum(enclose - union, 0.0)
    out: FloatArray = iou - np.where(
        enclose > 0, penalty / np.where(enclose > 0, enclose, 1.0), 0.0
    )
    return out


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
    `solver` is a resolved solver name (:func:`._assign.best_solver`); `kern` the
    kernels to use (None: the NumPy ones of this module).
    """
    relax, giou_d, ent = (relaxed, giou_dense, entropy) if kern is None else (
        kern.relaxed, kern.giou_dense, kern.entropy
    )
    covs = None if dets.covariances is None else dets.covariances[det_idx]
    t_boxes = relax(track_obs_boxes, track_obs_covs, unc.ellipse_prob)
    d_boxes = relax(dets.boxes[det_idx], covs, unc.ellipse_prob)
    n_t, n_d = len(t_boxes), len(d_boxes)
    det_scores = dets.scores[det_idx]
    # GIoU >= min_giou > 0 needs a positive intersection, so the overlapping pairs suffice.
    if unc.relaxation_min_giou > 0 and n_t * n_d > RELAXATION_SPARSE_MIN_CELLS:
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
        return greedy_in_order(rows, cols, cost, n_t, n_d, key)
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


