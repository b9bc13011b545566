"""Assignment: Hungarian (with two gating semantics) and greedy matching.

Costs are ``(T, D)`` with **rows = tracks, columns = detections**; lower is better;
``+inf`` marks a forbidden pair and NaN is rejected. Every matcher returns
:class:`Matches`.

Gating semantics (they solve *different* problems):

``"filter"``
    Solve the minimum-cost assignment of ``min(T, D)`` pairs, then drop pairs whose cost
    exceeds `max_cost` (SORT and OC-SORT). Forbidden pairs are used only when unavoidable
    and are then dropped too.
``"augment"``
    Leaving a row or a column unmatched costs ``max_cost / 2``; the solver minimises the
    total, so a pair is taken only if it pays, and never when its cost is ``>= max_cost``
    (``lap.lapjv(extend_cost=True, cost_limit=max_cost)``, ByteTrack).

Solvers: ``lap`` when installed (bit-compatible with ByteTrack/OC-SORT), else SciPy's
``linear_sum_assignment``, else a pure-NumPy shortest-augmenting-path solver (the
Jonker-Volgenant/Crouse algorithm SciPy also uses) with the same optimal cost.

The trackers' association kernels live here too, as private functions (inputs trusted;
:func:`hungarian` and the greedy matchers are the checked entry points): the frame's IoU,
dense (``boxes._iou_trusted``) or sparse (:func:`_iou_pairs`: only overlapping pairs, by a
sort-and-sweep over ``x1``; every stage whose gate rejects IoU 0 sees the same allowed
pairs), and the assignments. Most rounds need no solver: when the rows with an allowed pair
all have different cheapest columns (or the columns different cheapest rows), those pairs
are the optimum (:func:`_own_best`; for SciPy only when unique, so its answers stay the
same). The NumPy solver's other problems are split along the allowed-pair graph
(:func:`_stars`) and the rest solved densely; the optimum of the whole is the union of the
components' optima (equal-cost ties may be broken differently, as between solvers).
The trackers' solvers (:func:`_best_solver`) are those of :data:`Solver` and ``"lapx"``
(``lap.lapjvr`` of the ``lapx`` distribution); their ``"auto"`` takes the fastest installed.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from ._typing import BoolArray, FloatArray, IntArray
from .boxes import _iou_pairs_trusted
from .errors import UtrackError

__all__ = [
    "Gating",
    "Matches",
    "Solver",
    "available_solvers",
    "greedy",
    "greedy_edges",
    "greedy_ordered",
    "hungarian",
    "linear_sum_assignment_numpy",
]

#: Gating semantics: solve then drop pairs above max_cost (SORT / OC-SORT), or treat
#: unmatched as costing max_cost (ByteTrack's lap ``cost_limit``).
Gating = Literal["filter", "augment"]
#: Assignment back-ends; ``auto`` takes the fastest installed.
Solver = Literal["auto", "lap", "scipy", "numpy"]


class Matches(NamedTuple):
    """Result of a matching.

    Attributes
    ----------
    pairs : ndarray of int64, shape (K, 2)
        ``(row, col)`` = (track, detection) pairs, sorted by row.
    unmatched_rows : ndarray of int64, shape (T - K,)
        Sorted rows without a partner.
    unmatched_cols : ndarray of int64, shape (D - K,)
        Sorted columns without a partner.
    """

    pairs: IntArray
    unmatched_rows: IntArray
    unmatched_cols: IntArray


_EMPTY_PAIRS = np.zeros((0, 2), dtype=np.int64)


class _Pairs(NamedTuple):
    """Overlapping (row, column) pairs and their IoU; rows ascending."""

    rows: IntArray
    cols: IntArray
    iou: FloatArray


def _check_cost(cost: npt.ArrayLike) -> FloatArray:
    c = np.asarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise UtrackError(f"cost must be a 2-D (tracks, detections) array, got shape {c.shape}")
    if np.isnan(c).any():
        r, k = np.argwhere(np.isnan(c))[0]
        raise UtrackError(f"cost contains NaN at ({r}, {k}); use +inf to forbid a pair")
    if (c == -np.inf).any():
        raise UtrackError("cost contains -inf; costs must be finite or +inf (forbidden)")
    return c


def _matches_from_pairs(pairs: IntArray, n_rows: int, n_cols: int) -> Matches:
    pairs = pairs[np.argsort(pairs[:, 0], kind="stable")] if len(pairs) else pairs
    row_used = np.zeros(n_rows, dtype=bool)
    col_used = np.zeros(n_cols, dtype=bool)
    row_used[pairs[:, 0]] = True
    col_used[pairs[:, 1]] = True
    return Matches(
        pairs.astype(np.int64, copy=False).reshape(-1, 2),
        np.flatnonzero(~row_used).astype(np.int64),
        np.flatnonzero(~col_used).astype(np.int64),
    )


def _empty_matches(n_rows: int, n_cols: int) -> Matches:
    return Matches(
        np.zeros((0, 2), dtype=np.int64),
        np.arange(n_rows, dtype=np.int64),
        np.arange(n_cols, dtype=np.int64),
    )


def _probe() -> tuple[bool, bool, bool]:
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


#: :func:`_probe`, once: a tracker resolves its solver at every construction, while
#: :func:`hungarian` probes at every call (so a package hidden later is seen as missing).
_installed = functools.cache(_probe)


def _require(solver: str, has_lapx: bool, has_lap: bool, has_scipy: bool) -> None:
    """Raise the ImportError that says what to install if `solver` is not importable."""
    if {"lap": has_lap, "scipy": has_scipy, "lapx": has_lapx}.get(solver, True):
        return
    raise ImportError(
        f"solver={solver!r} needs the optional package {solver!r} "
        f"(pip install {solver}); solver='numpy' or 'auto' works without it"
    )


def available_solvers() -> list[str]:
    """Names of the assignment back-ends importable here, fastest first."""
    _, has_lap, has_scipy = _probe()
    return [name for name, ok in (("lap", has_lap), ("scipy", has_scipy), ("numpy", True)) if ok]


def _pick_solver(solver: Solver) -> str:
    """Check :func:`hungarian`'s `solver`; ``"auto"`` prefers ``lap`` (the reference's)."""
    if solver not in ("auto", "lap", "scipy", "numpy"):
        raise UtrackError(f"solver must be 'auto', 'lap', 'scipy' or 'numpy', got {solver!r}")
    if solver == "auto":
        return available_solvers()[0]
    if solver != "numpy":
        _require(solver, *_probe())
    return solver


def _best_solver(solver: str) -> str:
    """Resolve a tracker's ``solver`` (trusted: a :data:`Solver` name or ``"lapx"``).

    ``"auto"`` takes the fastest installed: ``lapx``'s ``lapjvr`` is the fastest at every
    size we measured, SciPy next (and far faster than classic ``lap.lapjv`` on large
    matrices, which it pads to square). ``"numpy"`` needs no import to check.
    """
    if solver == "numpy":
        return solver
    has_lapx, has_lap, has_scipy = _installed()
    if solver != "auto":
        _require(solver, has_lapx, has_lap, has_scipy)
        return solver
    if has_lapx:
        return "lapx"
    if has_scipy:
        return "scipy"
    return "lap" if has_lap else "numpy"


def linear_sum_assignment_numpy(cost: npt.ArrayLike) -> tuple[IntArray, IntArray]:
    """Minimum-cost rectangular assignment in pure NumPy.

    Parameters
    ----------
    cost : array_like, shape (N, M)
        Finite costs.

    Returns
    -------
    rows, cols : ndarray of int64, shape (min(N, M),)
        The optimal pairs, sorted by row (the same contract as
        ``scipy.optimize.linear_sum_assignment``).

    Raises
    ------
    UtrackError
        If `cost` is not 2-D or not finite (use :func:`hungarian` for ``+inf``).

    Notes
    -----
    Shortest augmenting paths with dual variables (Jonker & Volgenant 1987, in the
    rectangular form of Crouse 2016). One augmentation per row; each Dijkstra step is a
    pass over the columns, so the cost is ``O(N^2 M)`` in the worst case and much less on
    the sparse-looking matrices of tracking. The pass is a plain loop on Python floats, where
    NumPy's per-call overhead would dominate at tracking sizes.

    Examples
    --------
    >>> linear_sum_assignment_numpy([[4., 1., 3.], [2., 0., 5.], [3., 2., 2.]])
    (array([0, 1, 2]), array([1, 0, 2]))
    """
    c = np.asarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise UtrackError(f"cost must be 2-D, got shape {c.shape}")
    if not np.isfinite(c).all():
        raise UtrackError("linear_sum_assignment_numpy needs finite costs")
    transposed = c.shape[0] > c.shape[1]
    if transposed:
        c = c.T
    n, m = c.shape
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    col4row = np.array(_augmenting_paths(c.tolist(), n, m), dtype=np.int64)
    rows = np.arange(n, dtype=np.int64)
    cols = col4row
    if transposed:
        order = np.argsort(cols)
        return cols[order].astype(np.int64), rows[order]
    return rows, cols


def _augmenting_paths(c: list[list[float]], n: int, m: int) -> list[int]:
    """Shortest augmenting paths on a finite (n, m) cost, n <= m: the column of each row.

    On Python lists: a Dijkstra step costs ~0.1 us per column, against the ~10 us of a
    dozen NumPy calls on the small matrices of tracking.
    """
    inf = float("inf")
    u = [0.0] * n
    v = [0.0] * m
    col4row = [-1] * n
    row4col = [-1] * m
    for cur_row in range(n):
        shortest = [inf] * m
        path = [-1] * m
        scanned_rows = [False] * n
        scanned_cols = [False] * m
        min_val = 0.0
        i = cur_row
        sink = -1
        while sink < 0:
            scanned_rows[i] = True
            ci, ui = c[i], u[i]
            best, j_best, free_best = inf, -1, False
            for j in range(m):
                if scanned_cols[j]:
                    continue
                reduced = min_val + ci[j] - ui - v[j]
                if reduced < shortest[j]:
                    path[j] = i
                    shortest[j] = reduced
                sj = shortest[j]
                # the lowest-index minimum, or the lowest-index free column among the minima
                if sj < best or j_best < 0:
                    best, j_best, free_best = sj, j, row4col[j] < 0
                elif sj == best and not free_best and row4col[j] < 0:
                    j_best, free_best = j, True
            min_val = best
            scanned_cols[j_best] = True
            if row4col[j_best] < 0:
                sink = j_best
            else:
                i = row4col[j_best]
        u[cur_row] += min_val
        for r in range(n):
            if scanned_rows[r] and r != cur_row:
                u[r] += min_val - shortest[col4row[r]]
        for j in range(m):
            if scanned_cols[j]:
                v[j] -= min_val - shortest[j]
        j = sink
        while True:
            i = path[j]
            row4col[j] = i
            col4row[i], j = j, col4row[i]
            if i == cur_row:
                break
    return col4row


def _check_max_cost(max_cost: float) -> float:
    try:
        value = float(max_cost)
    except (TypeError, ValueError):
        raise UtrackError(f"max_cost must be a number, got {max_cost!r}") from None
    if np.isnan(value):
        raise UtrackError("max_cost must not be NaN")
    return value


def hungarian(
    cost: npt.ArrayLike,
    *,
    max_cost: float = np.inf,
    gating: Gating = "filter",
    solver: Solver = "auto",
) -> Matches:
    """Optimal (minimum total cost) matching of tracks to detections.

    Parameters
    ----------
    cost : array_like, shape (T, D)
        Rows = tracks, columns = detections; lower is better; ``+inf`` forbids a pair.
    max_cost : float, keyword-only
        Gating threshold, interpreted according to `gating`.
    gating : {"filter", "augment"}, keyword-only
        ``"filter"``: solve, then drop pairs with ``cost > max_cost`` (SORT, OC-SORT).
        ``"augment"``: an unmatched row or column costs ``max_cost / 2``, so pairs with
        ``cost >= max_cost`` are never taken (ByteTrack's ``lap.lapjv(cost_limit=...)``);
        needs a finite `max_cost`.
    solver : {"auto", "lap", "scipy", "numpy"}, keyword-only
        Back-end; ``"auto"`` takes the fastest installed. All give the same optimal cost;
        ties may be broken differently (``lap`` reproduces the reference trackers).

    Returns
    -------
    Matches

    Raises
    ------
    UtrackError
        On a non-2-D cost, NaN or -inf entries, an unknown option, a NaN `max_cost`,
        ``gating="augment"`` with an infinite `max_cost`, or (``"filter"`` with ``+inf``
        entries) finite costs so large (~1e300) that no forbidding cost exceeds them.
    ImportError
        If `solver` names a back-end that is not installed.

    Examples
    --------
    >>> cost = np.array([[0.1, 0.9], [0.8, 0.95]])
    >>> hungarian(cost, max_cost=0.9, gating="augment").pairs.tolist()
    [[0, 0]]
    >>> hungarian(cost, max_cost=1.0).pairs.tolist()
    [[0, 0], [1, 1]]
    """
    c = _check_cost(cost)
    if gating not in ("filter", "augment"):
        raise UtrackError(f"gating must be 'filter' or 'augment', got {gating!r}")
    max_cost = _check_max_cost(max_cost)
    if gating == "augment" and not np.isfinite(max_cost):
        raise UtrackError(
            f"gating='augment' needs a finite max_cost (got {max_cost}): leaving a row or "
            "column unmatched costs max_cost / 2"
        )
    name = _pick_solver(solver)
    n_rows, n_cols = c.shape
    if c.size == 0:
        return _empty_matches(n_rows, n_cols)
    if gating == "augment":
        return _matches_from_pairs(_dense_augment(c, max_cost, name), n_rows, n_cols)
    finite = np.isfinite(c)
    if not finite.any():
        return _empty_matches(n_rows, n_cols)
    if finite.all():
        work = c
    else:
        # Forbidden pairs get a cost no combination of allowed pairs can reach.
        span = float(np.abs(c[finite]).max())
        big = (span + 1.0) * (min(n_rows, n_cols) + 1) * 2.0
        if not np.isfinite(big):
            raise UtrackError(
                f"finite costs up to {span:.3g} are too large to combine with +inf entries; "
                "rescale the costs"
            )
        work = np.where(finite, c, big)
    pairs = _solve_rect(work, name)
    keep = finite[pairs[:, 0], pairs[:, 1]] & (c[pairs[:, 0], pairs[:, 1]] <= max_cost)
    return _matches_from_pairs(pairs[keep], n_rows, n_cols)


def greedy(cost: npt.ArrayLike, *, max_cost: float = np.inf) -> Matches:
    """Globally greedy matching: repeatedly take the cheapest remaining allowed pair.

    Parameters
    ----------
    cost : array_like, shape (T, D)
        Rows = tracks, columns = detections; ``+inf`` forbids a pair.
    max_cost : float, keyword-only
        Pairs with ``cost > max_cost`` are never taken.

    Returns
    -------
    Matches
        Ties are broken by ``(cost, row, col)``, so the result is deterministic.

    Raises
    ------
    UtrackError
        On a non-2-D cost, NaN or -inf entries, or a NaN `max_cost`.

    Notes
    -----
    Not optimal in total cost (a cheap pair can block two slightly dearer ones), but
    stable and ``O(TD log TD)``; with distinct costs it equals the Hungarian result
    whenever every row's best column is also that column's best row.

    Examples
    --------
    >>> greedy([[0.1, 0.2], [0.15, 0.9]], max_cost=0.5).pairs.tolist()
    [[0, 0]]
    """
    c = _check_cost(cost)
    max_cost = _check_max_cost(max_cost)
    n_rows, n_cols = c.shape
    ok = np.isfinite(c) & (c <= max_cost)
    rr, kk = np.nonzero(ok)  # row-major, so (row, col) order within equal costs
    if len(rr) == 0:
        return _empty_matches(n_rows, n_cols)
    order = np.argsort(c[rr, kk], kind="stable")
    rr, kk = rr[order], kk[order]
    row_used = np.zeros(n_rows, dtype=bool)
    col_used = np.zeros(n_cols, dtype=bool)
    pairs = []
    # Loop over candidate pairs only until every row or column is used.
    for r, k in zip(rr.tolist(), kk.tolist(), strict=True):
        if row_used[r] or col_used[k]:
            continue
        row_used[r] = col_used[k] = True
        pairs.append((r, k))
        if len(pairs) == min(n_rows, n_cols):
            break
    return _matches_from_pairs(np.array(pairs, dtype=np.int64).reshape(-1, 2), n_rows, n_cols)


def greedy_ordered(
    cost: npt.ArrayLike, col_order: npt.ArrayLike, *, max_cost: float = np.inf
) -> Matches:
    """Greedy matching that visits detections (columns) in a given order.

    Each visited detection takes the cheapest still-free track whose cost is
    ``<= max_cost`` (ties by track index). With ``col_order`` = ascending entropy this is
    UncertaintyTrack's entropy-based greedy matching (SPEC section 4): the most certain
    detections choose first.

    Parameters
    ----------
    cost : array_like, shape (T, D)
        Rows = tracks, columns = detections; ``+inf`` forbids a pair.
    col_order : array_like of int, shape (D,)
        A permutation of ``range(D)``: the visiting order.
    max_cost : float, keyword-only
        Pairs with ``cost > max_cost`` are never taken.

    Returns
    -------
    Matches

    Raises
    ------
    UtrackError
        On a non-2-D cost, NaN or -inf entries, a NaN `max_cost`, or a `col_order` that
        is not an integer permutation of ``range(D)``.

    Examples
    --------
    >>> cost = np.array([[0.2, 0.1]])          # one track, two detections
    >>> greedy_ordered(cost, [0, 1]).pairs.tolist(), greedy_ordered(cost, [1, 0]).pairs.tolist()
    ([[0, 0]], [[0, 1]])
    """
    c = _check_cost(cost)
    max_cost = _check_max_cost(max_cost)
    n_rows, n_cols = c.shape
    order = np.asarray(col_order)
    if (
        order.shape != (n_cols,)
        or not np.issubdtype(order.dtype, np.integer)
        or not np.array_equal(np.sort(order), np.arange(n_cols))
    ):
        raise UtrackError(f"col_order must be a permutation of range({n_cols}), got {order!r}")
    rows, cols = np.nonzero(np.isfinite(c) & (c <= max_cost))
    rank = np.empty(n_cols, dtype=np.int64)
    rank[order] = np.arange(n_cols)
    pairs = greedy_edges(rows, cols, c[rows, cols], n_rows, n_cols, rank.__getitem__)
    return _matches_from_pairs(pairs, n_rows, n_cols)


def greedy_edges(
    rows: IntArray,
    cols: IntArray,
    cost: FloatArray,
    n_rows: int,
    n_cols: int,
    key: Callable[[IntArray], npt.NDArray[Any]] | None = None,
) -> IntArray:
    """Greedy matching visiting columns in a given order, over allowed edges (trusted).

    The kernel of :func:`greedy_ordered` (which validates a dense cost and calls this),
    used directly by the trackers' relaxation stage on the pairs it allows. Each visited
    column takes its cheapest still-free row (ties: lowest row). A column none of whose
    rows is wanted by another column cannot be disturbed and takes its cheapest row
    directly; only the columns that share a row are visited one by one, so only they need
    a sort key.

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
        return np.zeros((0, 2), dtype=np.int64)
    shared_row = np.bincount(rows, minlength=n_rows) > 1
    if not np.logical_or.reduce(shared_row):  # the usual case: every column is easy
        easy = None
    else:
        contested_col = np.zeros(n_cols, dtype=bool)
        contested_col[cols[shared_row[rows]]] = True
        easy = ~contested_col[cols]
    chunks = []
    if easy is None or np.logical_or.reduce(easy):
        r, c, w = (rows, cols, cost) if easy is None else (rows[easy], cols[easy], cost[easy])
        o = np.lexsort((r, w, c))  # by column, then cost, then row
        r, c = r[o], c[o]
        first = np.ones(len(c), dtype=bool)
        first[1:] = c[1:] != c[:-1]
        chunks.append(_pairs_from(r[first], c[first]))
    if easy is not None and not np.logical_and.reduce(easy):
        hard = ~easy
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
    pairs = chunks[0] if len(chunks) == 1 else np.concatenate(chunks)
    return pairs[np.argsort(pairs[:, 0], kind="stable")]


# ------------------------------------------------------------------ trackers' kernels: dense
_ARANGE = np.arange(1024, dtype=np.int64)


def _arange(n: int) -> IntArray:
    """``np.arange(n)`` (int64), a view of a cached one for the usual sizes."""
    return _ARANGE[:n] if n <= len(_ARANGE) else np.arange(n, dtype=np.int64)


def _pairs_from(rows: IntArray, cols: IntArray) -> IntArray:
    out = np.empty((len(rows), 2), dtype=np.int64)
    out[:, 0] = rows
    out[:, 1] = cols
    return out


def _solve_augment(cost: FloatArray, max_cost: float, solver: str) -> IntArray:
    """Pairs (K, 2), sorted by row, of the "augment" problem on a dense cost (T, D).

    Unmatched rows and columns cost ``max_cost / 2``; ``+inf`` is forbidden; only pairs with
    ``cost < max_cost`` are returned; `solver` is resolved. NumPy and SciPy first try
    :func:`_own_best` (SciPy: only a unique optimum of what SciPy would be handed); lap and
    lapx always solve the whole problem (lapx resolves one-ulp near-ties its own way).
    """
    if solver == "numpy":
        if cost.size:
            pairs = _own_best(cost, max_cost)
            if pairs is not None:
                return pairs
        rows, cols = (cost < max_cost).nonzero()
        n_rows, n_cols = cost.shape
        return _assign_augment(rows, cols, cost[rows, cols], n_rows, n_cols, max_cost, solver)
    if solver == "scipy" and cost.size:
        # What SciPy is handed (_dense_augment): pairs change the total by cost - max_cost.
        gain = cost - max_cost
        pairs = _own_best(gain, 0.0, strict=True)
        if pairs is not None:
            return pairs
        return _dense_gain(np.fmin(gain, 0.0, out=gain), solver)
    return _dense_augment(cost, max_cost, solver)


def _own_best(cost: FloatArray, max_cost: float, strict: bool = False) -> IntArray | None:
    """Return the optimum of :func:`_solve_augment` if each row has its own cheapest column.

    Then giving each row its cheapest is optimal (a pair changes the total by ``cost -
    max_cost < 0``, so every row with one is matched, and each gets its least); the same
    with rows and columns swapped, trying first the side with fewer collisions. None when
    neither side certifies or a NaN makes the minima unreliable. `strict`: None also when a
    least cost is tied, so that the pairs are the unique optimum an exact dense solver
    returns (SciPy); otherwise a tie goes to the lowest index, as in :func:`_stars`.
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
    """:func:`_solve_augment` solved whole by `solver` (no splitting)."""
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


def _round_pairs(
    rel: FloatArray,
    rows: IntArray,
    cols: IntArray,
    scores: FloatArray | None,
    max_cost: float,
    solver: str,
) -> IntArray:
    """Local (row, col) pairs (K, 2), sorted by row, of one ByteTrack association round.

    `rel` (T_all, D_all) is the frame's IoU; `rows` (R,) and `cols` (C,) the round's tracks
    and detections (``len(rows) == T_all``: every row in order); `scores` (C,) fused into
    the cost as :func:`_round_cost` does, or None; `max_cost` the "augment" gate.
    """
    if len(rows) == 0 or len(cols) == 0:
        return _EMPTY_PAIRS
    return _solve_augment(_round_cost(rel, rows, cols, scores), max_cost, solver)


def _round_cost(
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


def _solve_full(cost: FloatArray, solver: str) -> IntArray:
    """min(T, D) pairs (K, 2), sorted by row, of the optimal assignment of a finite cost."""
    if cost.size == 0:
        return _EMPTY_PAIRS
    pairs = _solve_rect(cost, solver)
    if len(pairs) > 1 and (pairs[1:, 0] < pairs[:-1, 0]).any():
        pairs = pairs[np.argsort(pairs[:, 0], kind="stable")]
    return pairs


# --------------------------------------------------------------------------- overlaps
#: Extra pixels of the sweep window (the window only has to contain every overlap).
_SWEEP_MARGIN = 1.0


def _sweep(a: FloatArray, b: FloatArray, offset: float) -> tuple[IntArray, IntArray]:
    """Candidate pairs whose x-intervals may overlap (a superset of the overlaps)."""
    order = np.argsort(b[:, 0], kind="stable")
    bx1 = b[order, 0]
    reach = float((b[:, 2] - b[:, 0]).max()) + offset + _SWEEP_MARGIN
    lo = np.searchsorted(bx1, a[:, 0] - reach, "left")
    hi = np.searchsorted(bx1, a[:, 2] + (offset + _SWEEP_MARGIN), "right")
    counts = hi - lo
    np.maximum(counts, 0, out=counts)
    total = int(counts.sum())
    rows = np.repeat(np.arange(len(a), dtype=np.int64), counts)
    starts = np.cumsum(counts) - counts
    pos = np.arange(total, dtype=np.int64) - np.repeat(starts - lo, counts)
    return rows, order[pos]


def _iou_pairs(a: FloatArray, b: FloatArray, offset: float) -> _Pairs:
    """Pairs of xyxy boxes with a positive IoU, and their IoU.

    `a` (T, 4), `b` (D, 4) and `offset` as in ``boxes._iou_trusted``, which gives the same
    IoU values at those pairs; every other pair has IoU 0.
    """
    if len(a) == 0 or len(b) == 0:
        return _Pairs(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0))
    rows, cols = _sweep(a, b, offset)
    iou = _iou_pairs_trusted(a[rows], b[cols], offset)
    keep = iou > 0
    return _Pairs(rows[keep], cols[keep], iou[keep])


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


def _assign_augment(
    rows: IntArray, cols: IntArray, cost: FloatArray, n_rows: int, n_cols: int,
    max_cost: float, solver: str,
) -> IntArray:
    """Solve the "augment" assignment over allowed edges (every ``cost < max_cost``).

    `rows`, `cols` (E,): the allowed pairs, each once, rows ascending (as ``np.nonzero``
    gives them); `cost` (E,) theirs. Returns the matched pairs (K, 2) sorted by row: the
    optimum of the dense problem whose other entries are ``+inf``.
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


def _assign_max_weight(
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
        p = _solve_full(sub, solver)
        edge = sub[p[:, 0], p[:, 1]] < 0.0
        p = p[edge]
        pairs = np.concatenate([pairs, _pairs_from(ur[p[:, 0]], uc[p[:, 1]])])
    return _sorted_by_row(pairs)
