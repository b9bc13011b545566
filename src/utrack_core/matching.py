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
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from ._typing import FloatArray, IntArray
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


def available_solvers() -> list[str]:
    """Names of the assignment back-ends importable here, fastest first."""
    out = []
    try:
        import lap  # noqa: F401

        out.append("lap")
    except ImportError:
        pass
    try:
        from scipy.optimize import linear_sum_assignment  # noqa: F401

        out.append("scipy")
    except ImportError:
        pass
    out.append("numpy")
    return out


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


def _pick_solver(solver: Solver) -> str:
    if solver != "auto":
        if solver not in ("lap", "scipy", "numpy"):
            raise UtrackError(f"solver must be 'auto', 'lap', 'scipy' or 'numpy', got {solver!r}")
        if solver != "numpy" and solver not in available_solvers():
            package = "lap" if solver == "lap" else "scipy"
            raise ImportError(
                f"solver={solver!r} needs the optional package {package!r} "
                f"(pip install {package}); solver='numpy' or 'auto' works without it"
            )
        return solver
    return available_solvers()[0]


def _check_max_cost(max_cost: float) -> float:
    try:
        value = float(max_cost)
    except (TypeError, ValueError):
        raise UtrackError(f"max_cost must be a number, got {max_cost!r}") from None
    if np.isnan(value):
        raise UtrackError("max_cost must not be NaN")
    return value


def _solve_full(c: FloatArray, solver: str) -> IntArray:
    """Optimal assignment of min(N, M) pairs of a finite matrix, as (K, 2) pairs."""
    if solver == "lap":
        import lap

        _, x, _ = lap.lapjv(c, extend_cost=True)
        rows = np.flatnonzero(x >= 0)
        return np.column_stack([rows, x[rows]]).astype(np.int64)
    if solver == "scipy":
        from scipy.optimize import linear_sum_assignment

        r, k = linear_sum_assignment(c)
    else:
        r, k = linear_sum_assignment_numpy(c)
    return np.column_stack([r, k]).astype(np.int64)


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
        allowed = c < max_cost
        if not allowed.any():
            return _empty_matches(n_rows, n_cols)
        if name == "lap":
            import lap

            # Any entry >= max_cost is never worth taking; for max_cost > 0 this is the
            # reference's 2 * max_cost + 1, and it stays above max_cost when max_cost < 0.
            c_lap = np.where(np.isinf(c), max_cost + abs(max_cost) + 1.0, c)
            _, x, _ = lap.lapjv(c_lap, extend_cost=True, cost_limit=max_cost)
            rows = np.flatnonzero(x >= 0)
            pairs = np.column_stack([rows, x[rows]]).astype(np.int64)
        else:
            # pairing (r, k) changes the total by cost - max_cost; pad to a square zero matrix
            gain = np.where(allowed, c - max_cost, 0.0)
            size = max(n_rows, n_cols)
            padded = np.zeros((size, size))
            padded[:n_rows, :n_cols] = gain
            pairs = _solve_full(padded, name)
            pairs = pairs[(pairs[:, 0] < n_rows) & (pairs[:, 1] < n_cols)]
        keep = allowed[pairs[:, 0], pairs[:, 1]]
        return _matches_from_pairs(pairs[keep], n_rows, n_cols)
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
    pairs = _solve_full(work, name)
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
