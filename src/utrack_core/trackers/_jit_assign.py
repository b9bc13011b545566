"""Numba kernel of ByteTrack's association rounds on a dense overlap matrix (accelerator).

:func:`round_pairs` computes what :func:`._assign.round_pairs` computes (the optimal
"augment" assignment of one round) but builds the round's cost matrix and splits the
problem into its components in one compiled pass: a row whose allowed columns have no
other allowed row is the centre of a star and takes its cheapest column (an isolated
pair is the smallest star), symmetrically for columns, and only the rest goes to the
assignment solver, as a smaller dense problem. The optimum of a problem is the union of
the optima of its components, so the pairs are the same optimal assignment; among
equal-cost optima the choice may differ from the dense solver's (as between solvers).
Most rounds of a frame have no residual at all, and then no solver is called.

:func:`greedy_edges` is the twin of :func:`utrack_core.matching.greedy_edges` (the
relaxation stage's greedy matching), in one compiled pass over the sorted pairs;
:func:`relax_greedy` runs the whole greedy relaxation stage (relaxed boxes, GIoU, gate,
entropy order, greedy matching) in one call with the same compiled pieces.

The module imports :mod:`numba`; import it only when numba is installed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import numba
import numpy as np
import numpy.typing as npt

from .._typing import BoolArray, FloatArray, IntArray
from ..config import UncertaintyConfig
from ..detections import Detections
from ..ellipse import ENTROPY_JITTER
from ._assign import solve_augment
from ._jit_geom import _ENTROPY_CONST, _entropy_nb, _giou_dense_nb, _quantile, _relaxed_nb

__all__ = ["greedy_edges", "relax_greedy", "relax_stage", "round_pairs"]

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")


def _round_impl(
    rel: FloatArray,
    rows: IntArray,
    cols: IntArray,
    scores: FloatArray,
    fuse: bool,
    max_cost: float,
) -> tuple[IntArray, IntArray, IntArray, FloatArray]:
    n_r, n_c = len(rows), len(cols)
    cost = np.empty((n_r, n_c))
    deg_r = np.zeros(n_r, dtype=np.int64)
    deg_c = np.zeros(n_c, dtype=np.int64)
    for i in range(n_r):
        r = rows[i]
        for j in range(n_c):
            c = 1.0 - rel[r, cols[j]]
            if fuse:
                c = 1.0 - (1.0 - c) * scores[j]
            cost[i, j] = c
            if c < max_cost:
                deg_r[i] += 1
                deg_c[j] += 1
    # Star centres: every allowed partner has no other allowed pair.
    row_star = np.zeros(n_r, dtype=np.bool_)
    for i in range(n_r):
        if deg_r[i] == 0:
            continue
        ok = True
        for j in range(n_c):
            if cost[i, j] < max_cost and deg_c[j] != 1:
                ok = False
                break
        row_star[i] = ok
    col_star = np.zeros(n_c, dtype=np.bool_)
    for j in range(n_c):
        if deg_c[j] == 0:
            continue
        ok = True
        for i in range(n_r):
            if cost[i, j] < max_cost and (deg_r[i] != 1 or row_star[i]):
                ok = False
                break
        col_star[j] = ok
    pairs = np.empty((min(n_r, n_c), 2), dtype=np.int64)
    k = 0
    in_star_r = row_star.copy()
    in_star_c = np.zeros(n_c, dtype=np.bool_)
    for i in range(n_r):  # row stars: the cheapest column, ties to the lowest index
        if row_star[i]:
            best = -1
            for j in range(n_c):
                if cost[i, j] < max_cost:
                    in_star_c[j] = True
                    if best < 0 or cost[i, j] < cost[i, best]:
                        best = j
            pairs[k, 0] = i
            pairs[k, 1] = best
            k += 1
    for j in range(n_c):  # column stars: the cheapest row
        if col_star[j]:
            in_star_c[j] = True
            best = -1
            for i in range(n_r):
                if cost[i, j] < max_cost:
                    in_star_r[i] = True
                    if best < 0 or cost[i, j] < cost[best, j]:
                        best = i
            pairs[k, 0] = best
            pairs[k, 1] = j
            k += 1
    # The residual: rows and columns with allowed pairs outside every star.
    res_r = np.empty(n_r, dtype=np.int64)
    nr = 0
    for i in range(n_r):
        if deg_r[i] > 0 and not in_star_r[i]:
            res_r[nr] = i
            nr += 1
    res_c = np.empty(n_c, dtype=np.int64)
    nc = 0
    for j in range(n_c):
        if deg_c[j] > 0 and not in_star_c[j]:
            res_c[nc] = j
            nc += 1
    sub = np.empty((nr, nc))
    for a in range(nr):
        for b in range(nc):
            c = cost[res_r[a], res_c[b]]
            sub[a, b] = c if c < max_cost else np.inf
    return pairs[:k], res_r[:nr], res_c[:nc], sub


_round_nb = _jit(_round_impl)
_NO_SCORES = np.zeros(0)


def round_pairs(
    rel: FloatArray,
    rows: IntArray,
    cols: IntArray,
    scores: FloatArray | None,
    max_cost: float,
    solver: str,
) -> IntArray:
    """Local (row, col) pairs, sorted by row, of one association round.

    Parameters
    ----------
    rel : ndarray of float64, shape (T_all, D_all)
        This frame's track x detection IoU.
    rows, cols : ndarray of int64, shapes (R,) and (C,)
        The round's tracks (rows of `rel`) and detections (columns of `rel`).
    scores : ndarray of float64, shape (C,), or None
        Detection scores fused into the cost (``1 - IoU * score``), or None for
        ``1 - IoU``.
    max_cost : float
        Gate: pairs with ``cost >= max_cost`` are forbidden; unmatched rows and columns
        cost ``max_cost / 2`` (the "augment" problem).
    solver : str
        Resolved assignment solver for the residual problem.

    Returns
    -------
    ndarray of int64, shape (K, 2)
        Indices into `rows` and `cols`.
    """
    if len(rows) == 0 or len(cols) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    fuse = scores is not None
    pairs, res_r, res_c, sub = _round_nb(
        rel, rows, cols, scores if scores is not None else _NO_SCORES, fuse, float(max_cost)
    )
    if len(res_r):
        p = solve_augment(sub, max_cost, solver)
        extra = np.empty((len(p), 2), dtype=np.int64)
        extra[:, 0] = res_r[p[:, 0]]
        extra[:, 1] = res_c[p[:, 1]]
        pairs = np.concatenate([pairs, extra])
    if len(pairs) > 1:
        pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
    return pairs


def _greedy_impl(
    rows: IntArray, cols: IntArray, cost: FloatArray, n_rows: int, n_cols: int,
    rank: IntArray,
) -> tuple[IntArray, bool]:
    """Pairs (K, 2) by row: columns by `rank`, each its cheapest free row (ties: lowest).

    An empty `rank` visits the columns by index. Also returns whether some row is allowed
    for two columns or more: only then can the visiting order change the pairs.
    """
    e = len(rows)
    count = np.zeros(n_rows, dtype=np.int64)
    for i in range(e):
        count[rows[i]] += 1
    contested = False
    for r in range(n_rows):
        if count[r] > 1:
            contested = True
    # Edges by (column rank, cost, row): three stable sorts, least significant key first.
    order = np.argsort(rows, kind="mergesort")
    order = order[np.argsort(cost[order], kind="mergesort")]
    crank = np.empty(e, dtype=np.int64)
    for i in range(e):
        c = cols[order[i]]
        crank[i] = rank[c] if len(rank) else c
    order = order[np.argsort(crank, kind="mergesort")]
    taken = np.zeros(n_rows, dtype=np.bool_)
    done = np.zeros(n_cols, dtype=np.bool_)
    col_of = np.full(n_rows, -1, dtype=np.int64)
    k = 0
    for i in range(e):
        r, c = rows[order[i]], cols[order[i]]
        if done[c] or taken[r]:
            continue
        taken[r] = True
        done[c] = True
        col_of[r] = c
        k += 1
    out = np.empty((k, 2), dtype=np.int64)
    j = 0
    for r in range(n_rows):  # by row
        if col_of[r] >= 0:
            out[j, 0] = r
            out[j, 1] = col_of[r]
            j += 1
    return out, contested


_greedy_nb = _jit(_greedy_impl)
_BY_INDEX = np.zeros(0, dtype=np.int64)


def greedy_edges(
    rows: IntArray,
    cols: IntArray,
    cost: FloatArray,
    n_rows: int,
    n_cols: int,
    key: Callable[[IntArray], npt.NDArray[Any]] | None = None,
) -> IntArray:
    """Twin of :func:`utrack_core.matching.greedy_edges` (same arguments, same pairs).

    Each column visited in ascending `key` order (ties by index; None: by index) takes
    its cheapest still-free row (ties: lowest row). The columns are first visited by
    index; only if some row is allowed for two columns (so that the order matters) is the
    key asked for, for every column at once, and the matching redone in its order (the
    twin asks for the contested columns only; visiting the others in any order gives the
    same pairs).
    """
    if len(rows) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    r64 = rows.astype(np.int64, copy=False)
    c64 = cols.astype(np.int64, copy=False)
    out: IntArray
    out, contested = _greedy_nb(r64, c64, cost, int(n_rows), int(n_cols), _BY_INDEX)
    if contested and key is not None:
        rank = np.empty(n_cols, dtype=np.int64)
        rank[np.argsort(key(np.arange(n_cols)), kind="stable")] = np.arange(n_cols)
        out, _ = _greedy_nb(r64, c64, cost, int(n_rows), int(n_cols), rank)
    return out


# --------------------------------------------------------------------------- relaxation
def _relax_greedy_impl(
    t_box: FloatArray, t_cov: FloatArray, boxes: FloatArray, covs: FloatArray,
    scores: FloatArray, det_idx: IntArray, q: float, min_giou: float, weighted: bool,
    t_lab: IntArray, d_lab: IntArray, by_entropy: bool, jitter: float, const: float,
) -> IntArray:
    """Run the greedy relaxation stage on a dense GIoU matrix, in one pass (see the wrapper)."""
    n_t, n_d = t_box.shape[0], det_idx.shape[0]
    d_box = np.empty((n_d, 4))
    d_cov = np.empty((n_d, 4, 4))
    d_score = np.empty(n_d)
    for j in range(n_d):
        k = det_idx[j]
        d_box[j] = boxes[k]
        d_cov[j] = covs[k]
        d_score[j] = scores[k]
    giou = _giou_dense_nb(_relaxed_nb(t_box, t_cov, q), _relaxed_nb(d_box, d_cov, q))
    use_lab = t_lab.shape[0] > 0
    allowed = np.zeros((n_t, n_d), dtype=np.bool_)
    e = 0
    for i in range(n_t):
        for j in range(n_d):
            g = giou[i, j]
            s = g * d_score[j] if weighted else g
            if s >= min_giou and (not use_lab or t_lab[i] == d_lab[det_idx[j]]):
                allowed[i, j] = True
                e += 1
    if e == 0:
        return np.zeros((0, 2), dtype=np.int64)
    rows = np.empty(e, dtype=np.int64)
    cols = np.empty(e, dtype=np.int64)
    cost = np.empty(e)
    m = 0
    for i in range(n_t):  # row-major, as np.nonzero
        for j in range(n_d):
            if allowed[i, j]:
                rows[m] = i
                cols[m] = j
                cost[m] = 1.0 - giou[i, j]
                m += 1
    out, contested = _greedy_nb(rows, cols, cost, n_t, n_d, np.zeros(0, dtype=np.int64))
    if contested and by_entropy:
        order = np.argsort(_entropy_nb(d_cov, jitter, const), kind="mergesort")
        rank = np.empty(n_d, dtype=np.int64)
        for r in range(n_d):
            rank[order[r]] = r
        out, _ = _greedy_nb(rows, cols, cost, n_t, n_d, rank)
    return out


_relax_greedy_nb = _jit(_relax_greedy_impl)
_NO_LABELS = np.zeros(0, dtype=np.int64)


def relax_greedy(
    track_boxes: FloatArray,
    track_covs: FloatArray,
    dets: Detections,
    det_idx: IntArray,
    unc: UncertaintyConfig,
    track_labels: IntArray | None,
) -> IntArray:
    """Run the greedy relaxation stage of :func:`._common.relaxation_match` in one call.

    For detections with covariances and the dense GIoU matrix (the caller checks both,
    :func:`._common.relaxation_match`):
    relaxes the track and detection boxes (:func:`._jit_geom.relaxed`), takes their GIoU
    (:func:`._jit_geom.giou_dense`), allows the pairs with ``GIoU >= relaxation_min_giou``
    (times the detection score when ``relaxation_score_weighted``; same labels when
    `track_labels` is given) and matches them greedily (this module's twin of
    :func:`utrack_core.matching.greedy_edges`), in ascending entropy of the detections
    (:func:`._jit_geom.entropy`) when ``greedy_order="entropy"``. The same kernels in the
    same order as the composed path, so the same pairs; the composed NumPy path is the
    reference (``tests/trackers/test_jit_assign.py``). Local (row, col) pairs by row.
    """
    out: IntArray = _relax_greedy_nb(
        track_boxes, track_covs, dets.boxes, cast("FloatArray", dets.covariances), dets.scores,
        det_idx.astype(np.int64, copy=False), _quantile(unc.ellipse_prob),
        float(unc.relaxation_min_giou), bool(unc.relaxation_score_weighted),
        _NO_LABELS if track_labels is None else track_labels, dets.labels,
        unc.greedy_order == "entropy", ENTROPY_JITTER, _ENTROPY_CONST,
    )
    return out


def _keep_where(arr: IntArray, mask: BoolArray) -> IntArray:
    """``arr[mask[arr]]`` (order kept)."""
    out = np.empty(len(arr), dtype=np.int64)
    m = 0
    for i in range(len(arr)):
        if mask[arr[i]]:
            out[m] = arr[i]
            m += 1
    return out[:m]


_keep_where_nb = _jit(_keep_where)


def _relax_stage_impl(
    rem_high: IntArray, rem_low: IntArray, keep2: BoolArray, tau2_high: bool,
    newly_lost: IntArray, still_lost: IntArray, end_frame: IntArray, frame_id: int,
    max_age: int, all_dets: bool, obs_box: FloatArray, obs_cov: FloatArray,
    track_label: IntArray, boxes: FloatArray, covs: FloatArray, scores: FloatArray,
    labels: IntArray, n_old: int, n_tracked: int, q: float, min_giou: float,
    weighted: bool, by_entropy: bool, jitter: float, const: float, max_cells: int,
) -> tuple[bool, IntArray, IntArray, IntArray, IntArray, IntArray]:
    """ByteTrack's tau2 filter and relaxation stage (see :func:`relax_stage`)."""
    n_det = len(boxes)
    has_keep2 = len(keep2) > 0
    if has_keep2 and tau2_high:
        rem_high = _keep_where_nb(rem_high, keep2)
    if has_keep2:
        rem_low = _keep_where_nb(rem_low, keep2)
    n_cand = len(newly_lost) + len(still_lost)
    cand_tracks = np.empty(n_cand, dtype=np.int64)
    n_t = 0
    for i in range(n_cand):
        r = newly_lost[i] if i < len(newly_lost) else still_lost[i - len(newly_lost)]
        if max_age < 0 or frame_id - end_frame[r] <= max_age:
            cand_tracks[n_t] = r
            n_t += 1
    cand_tracks = cand_tracks[:n_t]
    n_d = len(rem_high) + (len(rem_low) if all_dets else 0)
    cand_dets = np.empty(n_d, dtype=np.int64)
    cand_dets[: len(rem_high)] = rem_high
    if all_dets:
        cand_dets[len(rem_high):] = rem_low
    empty = np.zeros(0, dtype=np.int64)
    if n_t == 0 or n_d == 0:
        return True, empty, empty, newly_lost, empty, rem_high
    if min_giou > 0.0 and n_t * n_d > max_cells:
        return False, empty, empty, newly_lost, empty, rem_high  # the sparse path: caller's
    t_box = np.empty((n_t, 4))
    t_cov = np.empty((n_t, 4, 4))
    use_lab = len(track_label) > 0
    t_lab = np.empty(n_t if use_lab else 0, dtype=np.int64)
    for i in range(n_t):
        r = cand_tracks[i]
        t_box[i] = obs_box[r]
        t_cov[i] = obs_cov[r]
        if use_lab:
            t_lab[i] = track_label[r]
    m4 = _relax_greedy_nb(t_box, t_cov, boxes, covs, scores, cand_dets, q, min_giou,
                          weighted, t_lab, labels, by_entropy, jitter, const)
    k = len(m4)
    rows = np.empty(k, dtype=np.int64)
    cols = np.empty(k, dtype=np.int64)
    rescued = np.zeros(n_old, dtype=np.bool_)
    taken = np.zeros(n_det, dtype=np.bool_)
    n_refind = 0
    for i in range(k):
        rows[i] = cand_tracks[m4[i, 0]]
        cols[i] = cand_dets[m4[i, 1]]
        rescued[rows[i]] = True
        taken[cols[i]] = True
        if rows[i] >= n_tracked:
            n_refind += 1
    refind = np.empty(n_refind, dtype=np.int64)
    m = 0
    for i in range(k):
        if rows[i] >= n_tracked:
            refind[m] = rows[i]
            m += 1
    return (True, rows, cols, _keep_where_nb(newly_lost, ~rescued), refind,
            _keep_where_nb(rem_high, ~taken))


_relax_stage_nb = _jit(_relax_stage_impl)
_NO_MASK = np.zeros(0, dtype=np.bool_)


def relax_stage(
    rem_high: IntArray,
    rem_low: IntArray,
    keep2: BoolArray | None,
    newly_lost: IntArray,
    still_lost: IntArray,
    n_old: int,
    n_tracked: int,
    frame_id: int,
    end_frame: IntArray,
    obs_box: FloatArray,
    obs_cov: FloatArray,
    track_label: IntArray | None,
    dets: Detections,
    unc: UncertaintyConfig,
    max_cells: int,
) -> tuple[IntArray, IntArray, IntArray, IntArray, IntArray] | None:
    """ByteTrack's tau2 filter and relaxation stage after its three rounds, in one call.

    The fused twin of the block of :meth:`ByteTrack.update
    <utrack_core.trackers.ByteTrack.update>` that follows the third round, for
    ``relaxation=True``, ``greedy_matching=True``, ``relaxation_track_box="observation"``
    and detections with covariances (the caller checks these): the ``tau2`` filter of the
    remaining high (when the tracker had tracks, `n_old` > 0) and low detections, the
    candidate tracks (newly lost, then still lost; within ``relaxation_max_age``) and
    detections (high, then low unless ``relaxation_detections="high"``), their last
    observed boxes and covariances (`obs_box`, `obs_cov` over the tracker's rows), the
    greedy relaxation match (:func:`relax_greedy`'s kernel) and what it changes.
    `track_label` is the tracks' labels for class-aware matching, else None.
    `max_cells` is the size above which the relaxation stage takes overlapping pairs
    (``_common.RELAXATION_SPARSE_MIN_CELLS``).

    Returns
    -------
    (rows, cols, newly_lost, refind, rem_high) or None
        Matched track rows and detection rows, the newly lost tracks that stay lost, the
        lost tracks found again, the high detections left; None when the candidates
        make a problem for the sparse path (``n_t * n_d > max_cells`` with
        ``relaxation_min_giou > 0``): the caller then runs its own block. That block is
        the reference (``tests/trackers/test_jit_assign.py`` runs the tracker with and
        without this kernel).
    """
    covs = cast("FloatArray", dets.covariances)  # the caller checked: not None
    ok, rows, cols, lost, refind, high = _relax_stage_nb(
        rem_high, rem_low, _NO_MASK if keep2 is None else keep2, n_old > 0,
        newly_lost, still_lost, end_frame, int(frame_id),
        -1 if unc.relaxation_max_age is None else int(unc.relaxation_max_age),
        unc.relaxation_detections != "high", obs_box, obs_cov,
        _NO_LABELS if track_label is None else track_label,
        dets.boxes, covs, dets.scores, dets.labels, int(n_old), int(n_tracked),
        _quantile(unc.ellipse_prob), float(unc.relaxation_min_giou),
        bool(unc.relaxation_score_weighted), unc.greedy_order == "entropy",
        ENTROPY_JITTER, _ENTROPY_CONST, int(max_cells),
    )
    if not ok:
        return None
    return rows, cols, lost, refind, high
