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
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import numpy.typing as npt

from .._typing import BoolArray, FloatArray, IntArray
from ..config import UncertaintyConfig
from ..detections import Detections
from ..ellipse import ENTROPY_JITTER
from ._assign import solve_augment
from ._jit_cache import jit as _jit
from ._jit_geom import _ENTROPY_CONST, _entropy_nb, _giou_dense_nb, _quantile, _relaxed_nb

if TYPE_CHECKING:
    from ._store import TrackStore

__all__ = ["greedy_edges", "relax_greedy", "relax_stage", "round_pairs"]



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
    order: IntArray,
) -> tuple[IntArray, bool]:
    """Pairs (K, 2) by row: columns in `order`, each its cheapest free row (ties: lowest).

    An empty `order` visits the columns by index. Also returns whether some row is allowed
    for two columns or more: only then can the visiting order change the pairs.

    The edges of each column are scanned for the least ``(cost, row)`` among the free
    rows, NaN costs last as NumPy sorts them: the pairs of the reference
    (:func:`utrack_core.matching.greedy_edges`), which sorts every edge by (column rank,
    cost, row) and takes an edge whose row and column are both free, without the sorts.
    """
    e = len(rows)
    col_of = np.zeros(n_rows, dtype=np.int64)  # first the rows' edge counts
    for i in range(e):
        col_of[rows[i]] += 1
    contested = False
    for r in range(n_rows):
        if col_of[r] > 1:
            contested = True
        col_of[r] = -1  # from here: the column each row took, -1 while free
    # The edges grouped by column, in input order (a counting sort): after the fill,
    # column c's edges are by_col[end[c - 1]:end[c]] (end[-1] taken as 0).
    end = np.zeros(n_cols, dtype=np.int64)
    for i in range(e):
        end[cols[i]] += 1
    total = 0
    for c in range(n_cols):
        total += end[c]
        end[c] = total - end[c]  # the column's start, advanced to its end by the fill
    by_col = np.empty(e, dtype=np.int64)
    for i in range(e):
        c = cols[i]
        by_col[end[c]] = i
        end[c] += 1
    by_index = len(order) == 0
    k = 0
    for t in range(n_cols):
        c = t if by_index else order[t]
        best = -1
        best_r = -1
        best_cost = 0.0
        for p in range(end[c - 1] if c > 0 else 0, end[c]):
            i = by_col[p]
            r = rows[i]
            if col_of[r] >= 0:
                continue
            ci = cost[i]
            if best >= 0:
                if ci != ci:  # NaN: after every number, then by row
                    if best_cost == best_cost or r >= best_r:
                        continue
                elif best_cost == best_cost and (ci > best_cost or (ci == best_cost
                                                                    and r >= best_r)):
                    continue
            best, best_r, best_cost = i, r, ci
        if best >= 0:
            col_of[best_r] = c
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
        order = np.argsort(key(np.arange(n_cols)), kind="stable").astype(np.int64, copy=False)
        out, _ = _greedy_nb(r64, c64, cost, int(n_rows), int(n_cols), order)
    return out


# --------------------------------------------------------------------------- relaxation
def _relax_greedy_core(
    t_rel: FloatArray, boxes: FloatArray, covs: FloatArray, scores: FloatArray,
    det_idx: IntArray, q: float, min_giou: float, weighted: bool, t_lab: IntArray,
    d_lab: IntArray, by_entropy: bool, jitter: float, const: float,
) -> IntArray:
    """Match relaxed track boxes `t_rel` and detections `det_idx` greedily (dense GIoU)."""
    n_t, n_d = t_rel.shape[0], det_idx.shape[0]
    giou = _giou_dense_nb(t_rel, _relaxed_nb(boxes, covs, det_idx, True, q))
    use_lab = t_lab.shape[0] > 0
    e = 0
    for i in range(n_t):
        for j in range(n_d):
            g = giou[i, j]
            s = g * scores[det_idx[j]] if weighted else g
            if s >= min_giou and (not use_lab or t_lab[i] == d_lab[det_idx[j]]):
                e += 1
    if e == 0:
        return np.zeros((0, 2), dtype=np.int64)
    rows = np.empty(e, dtype=np.int64)
    cols = np.empty(e, dtype=np.int64)
    cost = np.empty(e)
    m = 0
    for i in range(n_t):  # the allowed pairs row-major, as np.nonzero (the same test)
        for j in range(n_d):
            g = giou[i, j]
            s = g * scores[det_idx[j]] if weighted else g
            if s >= min_giou and (not use_lab or t_lab[i] == d_lab[det_idx[j]]):
                rows[m] = i
                cols[m] = j
                cost[m] = 1.0 - g
                m += 1
    out, contested = _greedy_nb(rows, cols, cost, n_t, n_d, _BY_INDEX)
    if contested and by_entropy:
        d_cov = np.empty((n_d, 4, 4))
        for j in range(n_d):
            d_cov[j] = covs[det_idx[j]]
        order = np.argsort(_entropy_nb(d_cov, jitter, const), kind="mergesort")
        out, _ = _greedy_nb(rows, cols, cost, n_t, n_d, order)
    return out


_relax_greedy_core_nb = _jit(_relax_greedy_core)


def _relax_greedy_impl(
    t_box: FloatArray, t_cov: FloatArray, boxes: FloatArray, covs: FloatArray,
    scores: FloatArray, det_idx: IntArray, q: float, min_giou: float, weighted: bool,
    t_lab: IntArray, d_lab: IntArray, by_entropy: bool, jitter: float, const: float,
) -> IntArray:
    """Run the greedy relaxation stage on a dense GIoU matrix, in one pass (see the wrapper)."""
    t_rel = _relaxed_nb(t_box, t_cov, _BY_INDEX, False, q)
    return _relax_greedy_core_nb(t_rel, boxes, covs, scores, det_idx, q, min_giou, weighted,
                                 t_lab, d_lab, by_entropy, jitter, const)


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

# Slots of relax_stage's parameter vector (one float64 array per configuration: one
# argument instead of nine for the compiled call, whose cost grows with its arguments).
_P_Q, _P_MIN_GIOU, _P_WEIGHTED, _P_BY_ENTROPY, _P_JITTER, _P_CONST = 0, 1, 2, 3, 4, 5
_P_MAX_AGE, _P_ALL_DETS, _P_MAX_CELLS = 6, 7, 8


def _relax_stage_impl(
    rem_high: IntArray, rem_low: IntArray, keep2: BoolArray, newly_lost: IntArray,
    still_lost: IntArray, end_frame: IntArray, obs_box: FloatArray, obs_cov: FloatArray,
    track_label: IntArray, boxes: FloatArray, covs: FloatArray, scores: FloatArray,
    labels: IntArray, n_old: int, n_tracked: int, frame_id: int, params: FloatArray,
) -> tuple[IntArray, int, int, int, int]:
    """ByteTrack's tau2 filter and relaxation stage (see :func:`relax_stage`).

    Returns one buffer and four lengths: the buffer holds rows (k), cols (k), the newly
    lost tracks that stay lost, the refound ones and the high detections left, in this
    order; k = -1 hands the problem to the caller (the sparse path).
    """
    max_age = int(params[_P_MAX_AGE])
    all_dets = params[_P_ALL_DETS] != 0.0
    min_giou = params[_P_MIN_GIOU]
    n_det = len(boxes)
    has_keep2 = len(keep2) > 0
    # tau2 filters the high detections only when the tracker had tracks (SPEC 2).
    if has_keep2 and n_old > 0:
        rem_high = _keep_where_nb(rem_high, keep2)
    if has_keep2:
        rem_low = _keep_where_nb(rem_low, keep2)
    n_nl, n_hi = len(newly_lost), len(rem_high)
    n_cand = n_nl + len(still_lost)
    cand_tracks = np.empty(n_cand, dtype=np.int64)
    n_t = 0
    for i in range(n_cand):
        r = newly_lost[i] if i < n_nl else still_lost[i - n_nl]
        if max_age < 0 or frame_id - end_frame[r] <= max_age:
            cand_tracks[n_t] = r
            n_t += 1
    n_d = n_hi + (len(rem_low) if all_dets else 0)
    if n_t == 0 or n_d == 0 or (min_giou > 0.0 and n_t * n_d > params[_P_MAX_CELLS]):
        out = np.empty(n_nl + n_hi, dtype=np.int64)
        out[:n_nl] = newly_lost
        out[n_nl:] = rem_high
        k = -1 if (n_t > 0 and n_d > 0) else 0  # -1: the sparse path, the caller's
        return out, k, n_nl, 0, n_hi
    cand_dets = np.empty(n_d, dtype=np.int64)
    cand_dets[:n_hi] = rem_high
    if all_dets:
        cand_dets[n_hi:] = rem_low
    q = params[_P_Q]
    t_rel = _relaxed_nb(obs_box, obs_cov, cand_tracks[:n_t], True, q)
    t_lab = track_label  # empty: no labels
    if len(track_label) > 0:
        t_lab = np.empty(n_t, dtype=np.int64)
        for i in range(n_t):
            t_lab[i] = track_label[cand_tracks[i]]
    m4 = _relax_greedy_core_nb(t_rel, boxes, covs, scores, cand_dets, q, min_giou,
                               params[_P_WEIGHTED] != 0.0, t_lab, labels,
                               params[_P_BY_ENTROPY] != 0.0, params[_P_JITTER],
                               params[_P_CONST])
    k = len(m4)
    rescued = np.zeros(n_old, dtype=np.bool_)
    taken = np.zeros(n_det, dtype=np.bool_)
    out = np.empty(2 * k + n_nl + k + n_hi, dtype=np.int64)  # refound <= k
    n_refind = 0
    for i in range(k):
        r = cand_tracks[m4[i, 0]]
        c = cand_dets[m4[i, 1]]
        out[i] = r
        out[k + i] = c
        rescued[r] = True
        taken[c] = True
        if r >= n_tracked:
            n_refind += 1
    m = 2 * k
    for i in range(n_nl):  # the newly lost that stay lost
        if not rescued[newly_lost[i]]:
            out[m] = newly_lost[i]
            m += 1
    n_lost = m - 2 * k
    for i in range(k):  # the lost tracks found again, in match order
        if out[i] >= n_tracked:
            out[m] = out[i]
            m += 1
    n_high = 0
    for i in range(n_hi):  # the high detections left
        if not taken[rem_high[i]]:
            out[m] = rem_high[i]
            m += 1
            n_high += 1
    return out, k, n_lost, n_refind, n_high


_relax_stage_nb = _jit(_relax_stage_impl)
_NO_MASK = np.zeros(0, dtype=np.bool_)
#: relax_stage's parameter vector per configuration, by identity; the entry holds the
#: configuration itself, so its id cannot be reused while cached. Configurations are
#: frozen: one changed in place (``object.__setattr__``) would keep its old vector.
_STAGE_PARAMS: dict[int, tuple[UncertaintyConfig, int, FloatArray]] = {}


def _stage_params(unc: UncertaintyConfig, max_cells: int) -> FloatArray:
    """Return the parameter vector of `unc` (cached by identity: configs are frozen)."""
    hit = _STAGE_PARAMS.get(id(unc))
    if hit is not None and hit[0] is unc and hit[1] == max_cells:
        return hit[2]
    params = np.empty(9)
    params[_P_Q] = _quantile(unc.ellipse_prob)
    params[_P_MIN_GIOU] = float(unc.relaxation_min_giou)
    params[_P_WEIGHTED] = float(bool(unc.relaxation_score_weighted))
    params[_P_BY_ENTROPY] = float(unc.greedy_order == "entropy")
    params[_P_JITTER] = ENTROPY_JITTER
    params[_P_CONST] = _ENTROPY_CONST
    params[_P_MAX_AGE] = -1.0 if unc.relaxation_max_age is None else float(unc.relaxation_max_age)
    params[_P_ALL_DETS] = float(unc.relaxation_detections != "high")
    params[_P_MAX_CELLS] = float(max_cells)
    params.flags.writeable = False
    if len(_STAGE_PARAMS) >= 64:
        _STAGE_PARAMS.clear()
    _STAGE_PARAMS[id(unc)] = (unc, max_cells, params)
    return params


def relax_stage(
    arrays: tuple[IntArray, IntArray, BoolArray | None, IntArray, IntArray],
    store: TrackStore,
    class_aware: bool,
    n_tracked: int,
    frame_id: int,
    dets: Detections,
    unc: UncertaintyConfig,
    max_cells: int,
) -> tuple[IntArray, IntArray, IntArray, IntArray, IntArray] | None:
    """ByteTrack's tau2 filter and relaxation stage after its three rounds, in one call.

    The fused twin of the block of :meth:`ByteTrack.update
    <utrack_core.trackers.ByteTrack.update>` that follows the third round, for
    ``relaxation=True``, ``greedy_matching=True``, ``relaxation_track_box="observation"``
    and detections with covariances (the caller, :func:`._common.fused_relaxation_stage`,
    checks these). `arrays` are (rem_high, rem_low, keep2, newly_lost, still_lost) after
    the third round, `store` the tracker's rows (``n_tracked`` of them tracked). The
    kernel applies the ``tau2`` filter (`keep2`) to the remaining high (when the tracker
    had tracks) and low detections, takes the candidate tracks (newly lost, then still
    lost; within ``relaxation_max_age``) and detections (high, then low unless
    ``relaxation_detections="high"``), the tracks' last observed boxes and covariances
    (``store.obs_box``, ``store.obs_cov``), runs the greedy relaxation match
    (:func:`relax_greedy`'s kernel; same labels only with `class_aware`) and applies what
    it changes. `max_cells` is the size above which the relaxation stage takes
    overlapping pairs (``_common.RELAXATION_SPARSE_MIN_CELLS``).

    Returns
    -------
    (rows, cols, newly_lost, refind, rem_high) or None
        Matched track rows and detection rows, the newly lost tracks that stay lost, the
        lost tracks found again, the high detections left (views of one buffer);
        None when the candidates make a problem for the sparse path
        (``n_t * n_d > max_cells`` with ``relaxation_min_giou > 0``): the caller then
        runs its own block. That block is the reference
        (``tests/trackers/test_jit_assign.py`` runs the tracker with and without this
        kernel).
    """
    rem_high, rem_low, keep2, newly_lost, still_lost = arrays
    end_frame = store.end_frame
    out, k, n_lost, n_refind, n_high = _relax_stage_nb(
        rem_high, rem_low, _NO_MASK if keep2 is None else keep2, newly_lost, still_lost,
        end_frame, store.obs_box, store.obs_cov, store.label if class_aware else _NO_LABELS,
        dets.boxes, cast("FloatArray", dets.covariances), dets.scores, dets.labels,
        len(end_frame), int(n_tracked), int(frame_id), _stage_params(unc, max_cells),
    )
    if k < 0:
        return None
    a = 2 * k
    b = a + n_lost
    c = b + n_refind
    return out[:k], out[k:a], out[a:b], out[b:c], out[c:c + n_high]
