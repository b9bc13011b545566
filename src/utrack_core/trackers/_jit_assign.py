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
relaxation stage's greedy matching), in one compiled pass over the sorted pairs.

The module imports :mod:`numba`; import it only when numba is installed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from .._typing import FloatArray, IntArray
from ._assign import solve_augment

__all__ = ["greedy_edges", "round_pairs"]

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
