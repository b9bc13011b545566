"""Numba twin of the relaxation stage's greedy matching (accelerator).

:func:`greedy_edges` is the twin of :func:`utrack_core.matching.greedy_edges`, in one
compiled pass over the pairs instead of a sort of every edge.

The module imports :mod:`numba`; import it only when numba is installed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from ..._typing import FloatArray, IntArray
from ._jit_cache import jit as _jit

__all__ = ["greedy_edges"]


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
