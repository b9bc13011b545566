"""Association kernels of the trackers: box overlaps, dense or sparse, and assignment.

Two representations of the track-detection overlap of a frame:

dense
    The full ``(T, D)`` IoU matrix, cheapest for small frames.
sparse
    Only the pairs whose boxes overlap, found by a sort-and-sweep over ``x1``
    (``O((T + D) log D + pairs)``), with their IoU. Pairs that do not overlap have IoU 0,
    so every stage whose gate rejects IoU 0 (all ByteTrack rounds, OC-SORT's OCR and BYTE
    rounds, the relaxation stage) sees exactly the same allowed pairs.

Assignments solve the same problems as :func:`utrack_core.matching.hungarian`. With the
NumPy and SciPy solvers, most association rounds of a tracking frame need no solver at all:
when the rows with an allowed pair all have different cheapest columns (or the columns
different cheapest rows), those cheapest pairs are the optimum (:func:`_own_best`, a
handful of NumPy calls; for SciPy only when that optimum is unique, so its answers stay the
same). Otherwise the problem is split along the allowed-pair graph (:func:`_stars`): a
pair whose row and column have no other allowed pair is matched directly, a row or column
whose allowed pairs share nothing with another takes its cheapest one, and what is left is
solved as one dense problem. The optimum of the whole problem is the union of the optima
of its components, so the result is the same optimal assignment (ties aside: equal-cost
optima may be broken differently, as between solvers, and so may near-ties, costs a
rounding apart).

Solvers, by name: ``"lap"`` (``lap.lapjv``, as the reference trackers), ``"lapx"``
(``lap.lapjvr`` of the ``lapx`` distribution), ``"scipy"`` (``linear_sum_assignment``)
and ``"numpy"`` (:func:`utrack_core.matching.linear_sum_assignment_numpy`); ``"auto"``
takes the fastest one installed. Inputs are trusted; nothing here validates.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _iou_trusted as iou_dense  # IoU's one home (cython_bbox arithmetic)
from ..matching import linear_sum_assignment_numpy

__all__ = [
    "SPARSE_MIN_CELLS",
    "Pairs",
    "assign_augment",
    "assign_max_weight",
    "best_solver",
    "iou_dense",
    "iou_pairs",
    "round_cost",
    "round_pairs",
    "solve_augment",
    "solve_full",
]

#: Frames whose ``T * D`` exceeds this use the sparse overlap representation.
SPARSE_MIN_CELLS = 12000
#: Extra pixels of the sweep window (the window only has to contain every overlap).
SWEEP_MARGIN = 1.0
_EMPTY_PAIRS = np.zeros((0, 2), dtype=np.int64)

class Pairs(NamedTuple):
    """Overlapping (row, column) pairs and their IoU; rows ascending."""

    rows: IntArray
    cols: IntArray
    iou: FloatArray


# --------------------------------------------------------------------------- solvers
@functools.cache
def _installed() -> tuple[bool, bool, bool]:
    """Whether (lapx's ``lap.lapjvr``, classic ``lap.lapjv``, SciPy) can be imported."""
    try:
        import lap

        has_lap, has_lapx = True, hasattr(lap, "lapjvr")
    except ImportError:
        has_lap = has_lapx = False
    try:
        from scipy.optimize import linear_sum_assignment  # noqa: F401

        has_scipy = True
    except ImportError:
        has_scipy = False
    return has_lapx, has_lap, has_scipy


def best_solver(solver: str) -> str:
    """Resolve ``"auto"`` to the fastest installed solver; check that a named one is installed.

    ``lapx``'s ``lapjvr`` is the fastest at every size we measured, SciPy next (and far
    faster than classic ``lap.lapjv`` on large matrices, which it pads to square).
    """
    if solver == "numpy":
        return solver  # needs nothing: no optional package is imported to check
    has_lapx, has_lap, has_scipy = _installed()
    if solver != "auto":
        if (solver == "lap" and not has_lap) or (solver == "scipy" and not has_scipy) or (
            solver == "lapx" and not has_lapx
        ):
            package = {"lap": "lap", "scipy": "scipy", "lapx": "lapx"}[solver]
            raise ImportError(
                f"solver={solver!r} needs the optional package {package!r} "
                f"(pip install {package}); solver='numpy' or 'auto' works without it"
            )
        return solver
    if has_lapx:
        return "lapx"
    if has_scipy:
        return "scipy"
    return "lap" if has_lap else "numpy"


_ARANGE = np.arange(1024, dtype=np.int64)


def _arange(n: int) -> IntArray:
    """``np.arange(n)`` (int64), a view of a cached one for the usual sizes."""
    return _ARANGE[:n] if n <= len(_ARANGE) else np.arange(n, dtype=np.int64)


def _pairs_from(rows: IntArray, cols: IntArray) -> IntArray:
    out = np.empty((len(rows), 2), dtype=np.int64)
    out[:, 0] = rows
    out[:, 1] = cols
    return out


def solve_augment(cost: FloatArray, max_cost: float, solver: str) -> IntArray:
    """Pairs (K, 2), sorted by row, of the "augment" problem on a dense cost (T, D).

    Leaving a row or a column unmatched costs ``max_cost / 2``; ``+inf`` is forbidden;
    only pairs with ``cost < max_cost`` are returned. `solver` is a resolved name; costs
    are finite or ``+inf`` (trusted: SciPy rejects ``-inf``). With the NumPy and SciPy
    solvers, a problem where every row (or column) has its own cheapest partner is
    answered from the minima alone (:func:`_own_best`); for SciPy only when that optimum is
    unique in what SciPy would be handed, so its answer is unchanged. lap and lapx always
    solve the whole problem (lapx is handed costs, not gains, and resolves one-ulp
    near-ties its own way). The rest of the NumPy solver's problems are split into their
    components first (:func:`assign_augment`).
    """
    if solver == "numpy":
        if cost.size:
            pairs = _own_best(cost, max_cost)
            if pairs is not None:
                return pairs
        rows, cols = (cost < max_cost).nonzero()
        n_rows, n_cols = cost.shape
        return assign_augment(rows, cols, cost[rows, cols], n_rows, n_cols, max_cost, solver)
    if solver == "scipy" and cost.size:
        # What SciPy is handed (_dense_augment): pairs change the total by cost - max_cost.
        gain = cost - max_cost
        pairs = _own_best(gain, 0.0, strict=True)
        if pairs is not None:
            return pairs
        return _dense_gain(np.fmin(gain, 0.0, out=gain), solver)
    return _dense_augment(cost, max_cost, solver)


def _own_best(cost: FloatArray, max_cost: float, strict: bool = False) -> IntArray | None:
    """Return the optimum of :func:`solve_augment` if each row has its own cheapest column.

    If the rows that have an allowed pair all have different cheapest columns, giving each
    its cheapest is optimal: no assignment can give any row less (matching a pair changes
    the total by ``cost - max_cost < 0``, so every row with a pair is matched), and this
    one gives each row its least. The same holds with rows and columns swapped; the side
    with fewer cheapest choices to collide (columns when there are more rows) is tried
    first. Returns None when neither side certifies, or when a NaN makes the minima
    unreliable. Most association rounds of a tracking frame end here: each track's best
    detection is nobody else's best, or each detection's best track is nobody else's.

    `strict`: also None when some row's least cost is tied, so that the pairs are the unique
    optimum, what an exact dense solver returns on its own (SciPy is handed the gains
    ``cost - max_cost`` it would see, where costs a rounding apart may tie). SciPy's own
    rounding could only differ at dynamic ranges no IoU cost has (finite costs near 1e16
    beside units), and there the pairs here are the exact optimum. Otherwise a tie goes to
    the lowest index, as the NumPy solver's stars.

    `cost` (T, D) with T, D > 0; returns (K, 2) pairs sorted by row, or None.
    """
    n_rows, n_cols = cost.shape
    for axis in ((0, 1) if n_rows > n_cols else (1, 0)):
        # Per row (axis 1) or per column (axis 0): the first least entry and its value (a
        # gather costs less than a second reduction; a NaN counts as least in argmin).
        best = cost.argmin(axis=axis)
        low = cost[_arange(n_rows), best] if axis == 1 else cost[best, _arange(n_cols)]
        has = low < max_cost
        own = has.nonzero()[0]
        best = best[own]
        if len(best) > 1 and np.maximum.reduce(np.bincount(best)) > 1:
            continue  # two of them share their cheapest: not certified on this side
        top = np.maximum.reduce(low)
        if top != top:  # a NaN (maximum propagates it): the gate forbids it, argmin took it
            return None
        if strict:
            ref = np.where(has, low, np.nan)
            if np.count_nonzero(cost == (ref[:, None] if axis == 1 else ref)) != len(own):
                return None
        if axis == 1:
            return _pairs_from(own, best)
        order = best.argsort()  # distinct rows
        return _pairs_from(best[order], own[order])
    return None


def _dense_augment(cost: FloatArray, max_cost: float, solver: str) -> IntArray:
    """:func:`solve_augment` solved whole by `solver` (no splitting)."""
    if solver in ("scipy", "numpy"):
        # Pairing (r, k) changes the total by cost - max_cost < 0; other pairs by 0 (fmin:
        # +inf - max_cost is +inf, and a NaN cost is not allowed either).
        return _dense_gain(np.fmin(cost - max_cost, 0.0), solver)
    allowed = cost < max_cost
    if solver == "lapx":
        import lap

        big = max_cost + abs(max_cost) + 1.0
        rows, cols = lap.lapjvr(np.where(allowed, cost, big), cost_limit=max_cost,
                                return_cost=False)
        pairs = _pairs_from(rows, cols)
    elif solver == "lap":
        import lap

        c_lap = np.where(np.isinf(cost), max_cost + abs(max_cost) + 1.0, cost)
        _, x, _ = lap.lapjv(c_lap, extend_cost=True, cost_limit=max_cost)
        rows = np.flatnonzero(x >= 0)
        pairs = _pairs_from(rows, x[rows])
    return pairs[allowed[pairs[:, 0], pairs[:, 1]]]


def _dense_gain(gain: FloatArray, solver: str) -> IntArray:
    """Pairs of the assignment of `gain` (T, D), all entries <= 0, that take a negative one."""
    r, k = _solve_rect_rk(gain, solver)
    ok = gain[r, k] < 0.0
    return _pairs_from(r[ok], k[ok])


def round_pairs(
    rel: FloatArray,
    rows: IntArray,
    cols: IntArray,
    scores: FloatArray | None,
    max_cost: float,
    solver: str,
) -> IntArray:
    """Local (row, col) pairs, sorted by row, of one ByteTrack association round.

    Parameters
    ----------
    rel : ndarray of float64, shape (T_all, D_all)
        This frame's track x detection IoU (dense).
    rows, cols : ndarray of int64, shapes (R,) and (C,)
        The round's tracks and detections; ``len(rows) == T_all`` means every row in
        order.
    scores : ndarray of float64, shape (C,), or None
        Detection scores fused into the cost, ``1 - (1 - (1 - IoU)) * score`` (the
        reference's order of operations), or None for ``1 - IoU``.
    max_cost : float
        Gate of the "augment" problem (:func:`solve_augment`).
    solver : str
        Resolved solver name.

    Returns
    -------
    ndarray of int64, shape (K, 2)
        Indices into `rows` and `cols`.
    """
    if len(rows) == 0 or len(cols) == 0:
        return _EMPTY_PAIRS
    return solve_augment(round_cost(rel, rows, cols, scores), max_cost, solver)


def round_cost(
    rel: FloatArray, rows: IntArray, cols: IntArray, scores: FloatArray | None
) -> FloatArray:
    """Return the (R, C) cost of a ByteTrack round, a new array.

    ``1 - IoU``, or with `scores` (C,) fused in the reference's order of operations,
    ``1 - (1 - (1 - IoU)) * score``, one in-place step at a time. `rel` (T_all, D_all) is
    the frame's IoU; ``len(rows) == T_all`` means every row in order.
    """
    cost = rel[:, cols] if len(rows) == len(rel) else rel.take(rows, 0).take(cols, 1)
    np.subtract(1.0, cost, out=cost)
    if scores is not None:
        np.subtract(1.0, cost, out=cost)
        cost *= scores
        np.subtract(1.0, cost, out=cost)
    return cost


def _solve_rect(cost: FloatArray, solver: str) -> IntArray:
    """min(T, D) pairs of the optimal assignment of a finite rectangular cost."""
    return _pairs_from(*_solve_rect_rk(cost, solver))


def _solve_rect_rk(cost: FloatArray, solver: str) -> tuple[IntArray, IntArray]:
    """:func:`_solve_rect` as its (rows, columns) arrays."""
    if solver == "scipy":
        from scipy.optimize import linear_sum_assignment

        r, k = linear_sum_assignment(cost)
    elif solver == "lapx":
        import lap

        r, k = lap.lapjvr(cost, extend_cost=True, return_cost=False)
    elif solver == "lap":
        import lap

        _, x, _ = lap.lapjv(cost, extend_cost=True)
        r = np.flatnonzero(x >= 0)
        k = x[r]
    else:
        r, k = linear_sum_assignment_numpy(cost)
    return r, k


def solve_full(cost: FloatArray, solver: str) -> IntArray:
    """min(T, D) pairs (K, 2), sorted by row, of the optimal assignment of a finite cost."""
    if cost.size == 0:
        return _EMPTY_PAIRS
    pairs = _solve_rect(cost, solver)
    if len(pairs) > 1 and (pairs[1:, 0] < pairs[:-1, 0]).any():
        pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
    return pairs


# --------------------------------------------------------------------------- overlaps
def _sweep(a: FloatArray, b: FloatArray, offset: float) -> tuple[IntArray, IntArray]:
    """Candidate pairs whose x-intervals may overlap (a superset of the overlaps)."""
    order = np.argsort(b[:, 0], kind="stable")
    bx1 = b[order, 0]
    reach = float((b[:, 2] - b[:, 0]).max()) + offset + SWEEP_MARGIN
    lo = np.searchsorted(bx1, a[:, 0] - reach, "left")
    hi = np.searchsorted(bx1, a[:, 2] + (offset + SWEEP_MARGIN), "right")
    counts = hi - lo
    np.maximum(counts, 0, out=counts)
    total = int(counts.sum())
    rows = np.repeat(np.arange(len(a), dtype=np.int64), counts)
    starts = np.cumsum(counts) - counts
    pos = np.arange(total, dtype=np.int64) - np.repeat(starts - lo, counts)
    return rows, order[pos]


def iou_pairs(a: FloatArray, b: FloatArray, offset: float) -> Pairs:
    """Pairs of xyxy boxes with a positive intersection (``offset`` as in `iou_dense`).

    Returns the same IoU values as `iou_dense` at those pairs; every other pair has IoU 0.
    """
    if len(a) == 0 or len(b) == 0:
        return Pairs(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    rows, cols = _sweep(a, b, offset)
    ar, bc = a[rows], b[cols]
    iw = np.minimum(ar[:, 2], bc[:, 2]) - np.maximum(ar[:, 0], bc[:, 0]) + offset
    ih = np.minimum(ar[:, 3], bc[:, 3]) - np.maximum(ar[:, 1], bc[:, 1]) + offset
    keep = (iw > 0) & (ih > 0)
    rows, cols, ar, bc = rows[keep], cols[keep], ar[keep], bc[keep]
    inter = iw[keep] * ih[keep]
    area_a = (ar[:, 2] - ar[:, 0] + offset) * (ar[:, 3] - ar[:, 1] + offset)
    area_b = (bc[:, 2] - bc[:, 0] + offset) * (bc[:, 3] - bc[:, 1] + offset)
    union = (area_a + area_b) - inter
    iou = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
    return Pairs(rows, cols, iou)


# --------------------------------------------------------------------------- sparse assignment
def _stars(
    rows: IntArray, cols: IntArray, cost: FloatArray, deg_r: IntArray, deg_c: IntArray
) -> tuple[IntArray, BoolArray]:
    """Pairs decided locally, and the mask of edges left for the dense residual.

    An edge whose row and column have degree 1 is its own component. A row all of whose
    columns have degree 1 is the centre of a star: it takes its cheapest column (and
    symmetrically for columns). Returns the decided pairs and the undecided edges.
    """
    dr, dc = deg_r[rows], deg_c[cols]
    # Row-centred stars (isolated edges included): every column of the row has degree 1.
    col_single = dc == 1
    row_all_single = np.bincount(rows[~col_single], minlength=len(deg_r)) == 0
    row_star = row_all_single[rows]
    # Column-centred stars: every row of the column has degree 1 (and not a row star).
    row_single = dr == 1
    col_all_single = np.bincount(cols[~row_single], minlength=len(deg_c)) == 0
    col_star = col_all_single[cols] & ~row_star
    decided: list[IntArray] = []
    for centre, other, sel in ((rows, cols, row_star), (cols, rows, col_star)):
        if not sel.any():
            continue
        c, o, w = centre[sel], other[sel], cost[sel]
        order = np.lexsort((o, w, c))  # by centre, then cost, then the other index
        c, o = c[order], o[order]
        first = np.ones(len(c), dtype=bool)
        first[1:] = c[1:] != c[:-1]
        pair = (c[first], o[first]) if centre is rows else (o[first], c[first])
        decided.append(_pairs_from(*pair))
    pairs = np.concatenate(decided) if decided else _EMPTY_PAIRS
    return pairs, ~(row_star | col_star)


def _compress(
    rows: IntArray, cols: IntArray
) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """Return the unique rows and columns of the edges and the edges' positions in them."""
    ur, ri = np.unique(rows, return_inverse=True)
    uc, ci = np.unique(cols, return_inverse=True)
    return ur, uc, ri.reshape(-1), ci.reshape(-1)


def _sorted_by_row(pairs: IntArray) -> IntArray:
    return pairs[np.argsort(pairs[:, 0], kind="stable")] if len(pairs) > 1 else pairs


def assign_augment(
    rows: IntArray, cols: IntArray, cost: FloatArray, n_rows: int, n_cols: int,
    max_cost: float, solver: str,
) -> IntArray:
    """Solve the "augment" assignment over allowed edges (every ``cost < max_cost``).

    Parameters
    ----------
    rows, cols : ndarray of int64, shape (E,)
        Allowed (row, column) pairs, each at most once, rows ascending (as
        ``np.nonzero`` gives them).
    cost : ndarray of float64, shape (E,)
        Their costs, all ``< max_cost``; every other pair is forbidden.
    n_rows, n_cols : int
        Problem size.
    max_cost : float
        Gate; an unmatched row or column costs ``max_cost / 2``.
    solver : str
        A resolved solver name.

    Returns
    -------
    ndarray of int64, shape (K, 2)
        Matched pairs sorted by row: the optimum of the dense problem whose other
        entries are ``+inf``.
    """
    if len(rows) == 0:
        return _EMPTY_PAIRS
    deg_r = np.bincount(rows, minlength=n_rows)
    deg_c = np.bincount(cols, minlength=n_cols)
    if deg_r.max() == 1 and deg_c.max() == 1:  # every edge is its own component
        return _pairs_from(rows, cols)
    pairs, rest = _stars(rows, cols, cost, deg_r, deg_c)
    if rest.any():
        ur, uc, ri, ci = _compress(rows[rest], cols[rest])
        sub = np.full((len(ur), len(uc)), np.inf)
        sub[ri, ci] = cost[rest]
        p = _dense_augment(sub, max_cost, solver)
        pairs = np.concatenate([pairs, _pairs_from(ur[p[:, 0]], uc[p[:, 1]])])
    return _sorted_by_row(pairs)


def assign_max_weight(
    rows: IntArray, cols: IntArray, weight: FloatArray, n_rows: int, n_cols: int, solver: str
) -> IntArray:
    """Maximum-weight matching over positive-weight edges, as a full assignment would give.

    The optimal full assignment of ``-W`` (``W >= 0``, zero off the edges) pairs the same
    edges as the maximum-weight matching of the edges, plus zero-weight fillers; this
    returns the edges only (pairs sorted by row).
    """
    if solver == "numpy":  # zero-weight edges never change the optimum
        pos = weight > 0
        rows, cols, weight = rows[pos], cols[pos], weight[pos]
    if len(rows) == 0:
        return _EMPTY_PAIRS
    deg_r = np.bincount(rows, minlength=n_rows)
    deg_c = np.bincount(cols, minlength=n_cols)
    pairs, rest = _stars(rows, cols, -weight, deg_r, deg_c)
    if rest.any():
        ur, uc, ri, ci = _compress(rows[rest], cols[rest])
        sub = np.zeros((len(ur), len(uc)))
        sub[ri, ci] = -weight[rest]
        p = solve_full(sub, solver)
        edge = sub[p[:, 0], p[:, 1]] < 0.0
        p = p[edge]
        pairs = np.concatenate([pairs, _pairs_from(ur[p[:, 0]], uc[p[:, 1]])])
    return _sorted_by_row(pairs)
