"""Rank statistics for how informative a predicted uncertainty is (pure NumPy).

:func:`auroc` is the probability that a random positive scores above a random negative (ties
count one half), computed from mid-ranks in O(n log n); :func:`stratified_auroc` restricts the
pairs to the same stratum (e.g. a score bin), so it measures what a value says *beyond* the
stratifying variable; :func:`partial_spearman` is the rank correlation of two variables after
removing the (rank-)linear effect of a third. Used by ``benchmarks/covariance_informativeness.py``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray
from ..errors import UtrackError

__all__ = ["auroc", "midranks", "partial_spearman", "stratified_auroc"]


def midranks(values: npt.ArrayLike) -> FloatArray:
    """1-based ranks of `values` (shape (N,)), ties sharing the mean of their ranks."""
    x = np.asarray(values, dtype=np.float64)
    _, inverse, counts = np.unique(x, return_inverse=True, return_counts=True)
    ends = np.cumsum(counts)
    mid = ends - (counts - 1) / 2.0  # mean of ranks ends - counts + 1 .. ends
    return np.asarray(mid[inverse.reshape(-1)], dtype=np.float64)


BoolArray = npt.NDArray[np.bool_]


def _check(values: npt.ArrayLike, labels: npt.ArrayLike) -> tuple[FloatArray, BoolArray]:
    x = np.asarray(values, dtype=np.float64)
    y = np.asarray(labels)
    if x.ndim != 1 or y.shape != x.shape:
        raise UtrackError(
            f"values and labels must be 1-D of the same length, got {x.shape}, {y.shape}"
        )
    if not np.isfinite(x).all():
        raise UtrackError("values must be finite")
    if y.dtype != np.bool_:
        if not np.isin(y, (0, 1)).all():
            raise UtrackError("labels must be boolean or 0/1")
        y = y.astype(bool)
    return x, y


def _pairs_won(x: FloatArray, y: BoolArray) -> tuple[float, int]:
    """(positive-above-negative pairs, ties counting 1/2; number of pairs)."""
    pos = int(y.sum())
    neg = len(y) - pos
    if pos == 0 or neg == 0:
        return 0.0, 0
    r = midranks(x)
    return float(r[y].sum() - pos * (pos + 1) / 2.0), pos * neg


def auroc(values: npt.ArrayLike, labels: npt.ArrayLike) -> float:
    """Area under the ROC curve of `values` for separating ``labels == True`` from the rest.

    Parameters
    ----------
    values : array_like of float, shape (N,)
        Finite scores; higher should mean positive.
    labels : array_like of bool or {0, 1}, shape (N,)
        The classes.

    Returns
    -------
    float
        ``P(value_pos > value_neg) + P(value_pos == value_neg) / 2`` over all
        positive-negative pairs (the Mann-Whitney U statistic over the pair count); NaN when
        one class is empty.

    Raises
    ------
    UtrackError
        On shapes that differ, non-finite values or labels that are not binary.
    """
    won, pairs = _pairs_won(*_check(values, labels))
    return won / pairs if pairs else float("nan")


def stratified_auroc(
    values: npt.ArrayLike, labels: npt.ArrayLike, strata: npt.ArrayLike
) -> tuple[float, int]:
    """AUROC over the positive-negative pairs that share a stratum.

    Parameters
    ----------
    values, labels : array_like, shape (N,)
        As in :func:`auroc`.
    strata : array_like of int, shape (N,)
        Stratum of each sample (e.g. a score-bin index).

    Returns
    -------
    auroc : float
        Pooled over strata, each weighted by its number of positive-negative pairs (NaN when
        no stratum has both classes).
    pairs : int
        Number of within-stratum pairs.
    """
    x, y = _check(values, labels)
    s = np.asarray(strata)
    if s.shape != x.shape:
        raise UtrackError(f"strata must have shape {x.shape}, got {s.shape}")
    won = 0.0
    pairs = 0
    for k in np.unique(s):  # a loop over strata (few), not over samples
        m = s == k
        w, p = _pairs_won(x[m], y[m])
        won += w
        pairs += p
    return (won / pairs if pairs else float("nan")), pairs


def partial_spearman(x: npt.ArrayLike, y: npt.ArrayLike, z: npt.ArrayLike) -> float:
    """Spearman correlation of `x` and `y` with the rank-linear effect of `z` removed.

    The partial correlation of the mid-ranks: ``(r_xy - r_xz r_yz) /
    sqrt((1 - r_xz^2) (1 - r_yz^2))``. All inputs finite, shape (N,), N >= 3; NaN when a
    variable is constant or `z` determines `x` or `y`.
    """
    ranks = []
    for v in (x, y, z):
        a = np.asarray(v, dtype=np.float64)
        if a.ndim != 1 or not np.isfinite(a).all():
            raise UtrackError("partial_spearman needs finite 1-D inputs")
        ranks.append(midranks(a))
    if not len(ranks[0]) == len(ranks[1]) == len(ranks[2]) or len(ranks[0]) < 3:
        raise UtrackError("partial_spearman needs three inputs of the same length >= 3")
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.asarray(np.corrcoef(np.stack(ranks)), dtype=np.float64).reshape(3, 3)
        den = np.sqrt((1 - c[0, 2] ** 2) * (1 - c[1, 2] ** 2))
        return float((c[0, 1] - c[0, 2] * c[1, 2]) / den) if den > 0 else float("nan")
