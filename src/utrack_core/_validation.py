"""Validation of array inputs at the public boundary.

The input policy (documented in ``docs/input_policy.md``):

* **Rejected** with :class:`~utrack_core.errors.UtrackError` naming the argument and the
  first offending row: wrong shape, non-numeric or complex dtype, NaN/inf, ``x2 < x1`` or
  ``y2 < y1``, scores outside [0, 1], non-integral labels, covariances that are not
  symmetric or not positive semi-definite beyond the tolerances below.
* **Repaired** with :class:`~utrack_core.errors.UtrackNumericalWarning`: covariances whose
  relative asymmetry is at most :data:`SYMMETRY_RTOL` are symmetrised (silently when it is
  below :data:`SILENT_SYMMETRY_RTOL`, i.e. round-off); eigenvalues in
  ``[-PSD_RTOL * lambda_max, -SILENT_PSD_RTOL * lambda_max)`` are clipped to zero.
* **Accepted unchanged**: eigenvalues in ``[-SILENT_PSD_RTOL * lambda_max, 0)``. They are
  the round-off of ``eigvalsh`` on an exactly PSD but singular matrix (about half of all
  rank-deficient covariances built as ``A @ A.T`` show one), not a defect of the input.

Internal helpers trust their inputs; only these functions check.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import numpy.typing as npt

from ._typing import FloatArray, IntArray
from .errors import UtrackError, UtrackNumericalWarning

__all__ = [
    "PSD_RTOL",
    "SILENT_PSD_RTOL",
    "SILENT_SYMMETRY_RTOL",
    "SYMMETRY_RTOL",
    "as_boxes",
    "as_covariances",
    "as_labels",
    "as_scores",
]

#: Largest relative asymmetry ``max|C - C^T| / max|C|`` that is repaired by symmetrising.
SYMMETRY_RTOL = 1e-6
#: Asymmetry below this is float round-off and is symmetrised without a warning.
SILENT_SYMMETRY_RTOL = 1e-10
#: Most negative eigenvalue, relative to the largest, that is clipped to zero.
PSD_RTOL = 1e-8
#: Negative eigenvalues down to ``-SILENT_PSD_RTOL * lambda_max`` are eigensolver round-off
#: (``eigvalsh``'s backward error is a few ``eps * lambda_max`` for 4x4): accepted as PSD.
SILENT_PSD_RTOL = 1e-12


#: dtype kinds accepted as real numbers: floating, signed and unsigned integer, bool.
_REAL_KINDS = frozenset("fiub")


_F8 = np.dtype(np.float64)
_U8 = np.dtype(np.uint64)
_count = np.count_nonzero
_min = np.minimum.reduce
_max = np.maximum.reduce
#: Bit patterns of float64 read as uint64: the non-negative floats (+0.0 up) sort as their
#: bits do, and every negative float (-0.0 included) and NaN lies above +inf's. So one
#: integer maximum tests "all in [0, 1]" (<= _ONE_BITS) or "all in [0, inf)"
#: (< _INF_BITS); -0.0 fails it and takes the detailed checks, which accept it.
_ONE_BITS = int(np.array(1.0).view(np.uint64))
_INF_BITS = int(np.array(np.inf).view(np.uint64))


def _as_float(value: npt.ArrayLike, name: str) -> FloatArray:
    if type(value) is np.ndarray and value.dtype == _F8:
        return value  # the common case, without the conversions below
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise UtrackError(f"{name} must be a rectangular numeric array: {exc}") from None
    # dtype.kind instead of np.issubdtype: the same classes, a tenth of the cost per call
    if arr.dtype.kind not in _REAL_KINDS:
        raise UtrackError(f"{name} must be a real numeric array, got dtype {arr.dtype}")
    return np.asarray(arr, dtype=np.float64)


def _first_bad_row(bad: npt.NDArray[np.bool_]) -> int:
    return int(np.flatnonzero(bad.reshape(bad.shape[0], -1).any(axis=1))[0])


def as_boxes(value: npt.ArrayLike, name: str = "boxes") -> FloatArray:
    """Check and convert xyxy boxes.

    Parameters
    ----------
    value : array_like, shape (N, 4)
        ``[x1, y1, x2, y2]`` in pixels with ``x1 <= x2`` and ``y1 <= y2``.
    name : str
        Argument name used in error messages.

    Returns
    -------
    ndarray of float64, shape (N, 4)
        A float64 array (a new one unless `value` already was float64).

    Raises
    ------
    UtrackError
        On a wrong shape or dtype, NaN/inf, or broken xyxy order (the message names the row).
    """
    boxes = _as_float(value, name)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise UtrackError(f"{name} must have shape (N, 4), got {boxes.shape}")
    # Good input passes two whole-array tests; the detailed checks below name the row.
    # (count_nonzero and ufunc reductions: direct C calls, no Python-level wrapper)
    size = boxes.size
    if _count(np.isfinite(boxes)) == size and 2 * _count(boxes[:, 2:] >= boxes[:, :2]) == size:
        return boxes
    finite = np.isfinite(boxes)
    if not finite.all():
        row = _first_bad_row(~finite)
        raise UtrackError(f"{name} contains NaN or inf (row {row}: {boxes[row].tolist()})")
    bad = boxes[:, 2:] < boxes[:, :2]
    if bad.any():
        row = _first_bad_row(bad)
        raise UtrackError(
            f"{name} must be xyxy with x1 <= x2 and y1 <= y2 (row {row}: {boxes[row].tolist()}); "
            "for xywh input call convert_boxes(b, 'xywh', 'xyxy')"
        )
    return boxes


def as_scores(value: npt.ArrayLike, n: int, name: str = "scores") -> FloatArray:
    """Check and convert detection scores.

    Parameters
    ----------
    value : array_like, shape (N,)
        Confidence in [0, 1].
    n : int
        Expected length N.
    name : str
        Argument name used in error messages.

    Returns
    -------
    ndarray of float64, shape (N,)

    Raises
    ------
    UtrackError
        On a wrong shape, NaN, or a value outside [0, 1].
    """
    scores = _as_float(value, name)
    if scores.shape != (n,):
        raise UtrackError(f"{name} must have shape ({n},), got {scores.shape}")
    if n == 0 or _max(scores.view(_U8)) <= _ONE_BITS:  # all in [0, 1], see _ONE_BITS
        return scores
    bad = ~((scores >= 0.0) & (scores <= 1.0))  # NaN fails both comparisons
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise UtrackError(f"{name} must lie in [0, 1] (row {row}: {float(scores[row])!r})")
    return scores


def as_labels(value: npt.ArrayLike | None, n: int, name: str = "labels") -> IntArray:
    """Check and convert integer class labels.

    Parameters
    ----------
    value : array_like of int, shape (N,), or None
        Class ids; ``None`` means every row has class 0. Floats are accepted when
        they hold integral values (as in MOTChallenge text files).
    n : int
        Expected length N.
    name : str
        Argument name used in error messages.

    Returns
    -------
    ndarray of int64, shape (N,)

    Raises
    ------
    UtrackError
        On a wrong shape or a non-integral value.
    """
    if value is None:
        return np.zeros(n, dtype=np.int64)
    arr = np.asarray(value)
    if np.issubdtype(arr.dtype, np.integer) or arr.dtype == np.bool_:
        labels = arr.astype(np.int64)
    else:
        flt = _as_float(arr, name)
        ok = np.isfinite(flt) & (flt == np.round(flt)) & (np.abs(flt) < 2.0**62)
        if not ok.all():
            row = int(np.flatnonzero(~ok.reshape(-1))[0])
            bad = float(flt.reshape(-1)[row])
            raise UtrackError(f"{name} must be integers (row {row}: {bad!r})")
        labels = flt.astype(np.int64)
    if labels.shape != (n,):
        raise UtrackError(f"{name} must have shape ({n},), got {labels.shape}")
    return labels


def as_covariances(value: npt.ArrayLike, n: int, name: str = "covariances") -> FloatArray:
    """Check, convert and (within tolerance) repair box covariances.

    Parameters
    ----------
    value : array_like, shape (N, 4, 4) or (N, 4)
        Covariances over ``(x1, y1, x2, y2)`` in pixels squared, or per-coordinate
        variances (taken as diagonal covariances).
    n : int
        Expected number of rows N.
    name : str
        Argument name used in error messages.

    Returns
    -------
    ndarray of float64, shape (N, 4, 4)
        Exactly symmetric covariances whose smallest eigenvalue is at least
        ``-SILENT_PSD_RTOL * lambda_max`` (positive semi-definite to working precision).
        May share memory with `value` when nothing had to be converted or repaired.

    Raises
    ------
    UtrackError
        On a wrong shape, NaN/inf, negative variances, asymmetry above
        :data:`SYMMETRY_RTOL` or an eigenvalue below ``-PSD_RTOL * lambda_max``.

    Warns
    -----
    UtrackNumericalWarning
        When a covariance was symmetrised (relative asymmetry above
        :data:`SILENT_SYMMETRY_RTOL`) or had negative eigenvalues in
        ``[-PSD_RTOL * lambda_max, -SILENT_PSD_RTOL * lambda_max)`` clipped to zero.
    """
    cov = _as_float(value, name)
    if cov.ndim == 2 and cov.shape == (n, 4):
        if not np.isfinite(cov).all():
            row = _first_bad_row(~np.isfinite(cov))
            raise UtrackError(f"{name} (variances) contain NaN or inf (row {row})")
        if (cov < 0).any():
            row = _first_bad_row(cov < 0)
            raise UtrackError(f"{name} (variances) must be >= 0 (row {row}: {cov[row].tolist()})")
        out = np.zeros((n, 4, 4))
        idx = np.arange(4)
        out[:, idx, idx] = cov
        return out
    if cov.shape != (n, 4, 4):
        raise UtrackError(f"{name} must have shape ({n}, 4, 4) or ({n}, 4), got {cov.shape}")
    if n == 0:
        return cov.copy()
    if _plainly_valid(cov):
        return cov
    finite = np.isfinite(cov)
    if not finite.all():
        row = _first_bad_row(~finite)
        raise UtrackError(f"{name} contain NaN or inf (row {row})")
    return _repair_covariances(cov, name)


def _plainly_valid(cov: FloatArray) -> bool:
    """Whether every covariance passes :func:`_repair_covariances` unchanged (a fast test).

    True only for matrices with finite, non-negative variances that are diagonal, or are
    finite, exactly symmetric and pass a Cholesky factorisation of ``C + delta I`` with
    ``delta = 0.5 * SILENT_PSD_RTOL * max_i C_ii``. A successful factorisation (backward
    error a few ``eps * |C|``) means ``lambda_min(C) > -delta - O(eps) lambda_max``; for
    a PSD ``C``, ``max_i C_ii <= lambda_max``, so the smallest eigenvalue is above
    ``-SILENT_PSD_RTOL * lambda_max`` and the eigenvalue test accepts it unchanged too.
    False sends the batch through the full checks (which give the detailed error, the
    warning and the repair): the two paths decide identically, this one in a few array
    calls instead of a batched eigendecomposition.
    """
    n = len(cov)
    flat = cov.reshape(n, 16)
    diag = flat[:, ::5]
    if not _max(diag.view(_U8), axis=None) < _INF_BITS:  # all in [0, inf), see _INF_BITS
        return False  # NaN, inf, a negative variance (or -0.0: the full checks take it)
    if _count(flat) == _count(diag):
        return True  # diagonal (NaN and inf count as nonzero: the off-diagonals are zeros)
    if _count(np.isfinite(flat)) != flat.size or _count(cov != cov.swapaxes(1, 2)):
        return False  # not finite, or not exactly symmetric
    shifted = cov.copy()
    shifted.reshape(n, 16)[:, ::5] += (0.5 * SILENT_PSD_RTOL) * diag.max(axis=1)[:, None]
    try:
        np.linalg.cholesky(shifted)
    except np.linalg.LinAlgError:
        return False
    return True


def _repair_covariances(cov: FloatArray, name: str) -> FloatArray:
    scale = np.abs(cov).max(axis=(1, 2))
    safe_scale = np.where(scale > 0, scale, 1.0)
    asym = np.abs(cov - cov.swapaxes(1, 2)).max(axis=(1, 2)) / safe_scale
    if (asym > SYMMETRY_RTOL).any():
        row = int(np.flatnonzero(asym > SYMMETRY_RTOL)[0])
        raise UtrackError(
            f"{name} must be symmetric (row {row}: relative asymmetry {asym[row]:.3g} "
            f"> tolerance {SYMMETRY_RTOL:g})"
        )
    out = cov
    if (asym > 0).any():
        if (asym > SILENT_SYMMETRY_RTOL).any():
            warnings.warn(
                f"{name}: {int((asym > SILENT_SYMMETRY_RTOL).sum())} covariance(s) symmetrised "
                f"(relative asymmetry up to {asym.max():.3g})",
                UtrackNumericalWarning,
                stacklevel=3,
            )
        out = 0.5 * (cov + cov.swapaxes(1, 2))
    diag = np.diagonal(out, axis1=1, axis2=2)
    if (diag < 0).any():
        row = _first_bad_row(diag < 0)
        raise UtrackError(
            f"{name} must be positive semi-definite (row {row} has a negative variance: "
            f"{diag[row].tolist()})"
        )
    evals = np.linalg.eigvalsh(out)
    lam_min, lam_max = evals[:, 0], evals[:, -1]
    lam_scale = np.maximum(lam_max, 0.0)
    negative = lam_min < -SILENT_PSD_RTOL * lam_scale
    if negative.any():
        too_negative = lam_min < -PSD_RTOL * lam_scale
        if too_negative.any():
            row = int(np.flatnonzero(too_negative)[0])
            raise UtrackError(
                f"{name} must be positive semi-definite (row {row}: smallest eigenvalue "
                f"{lam_min[row]:.6g}, largest {lam_max[row]:.6g})"
            )
        warnings.warn(
            f"{name}: clipped tiny negative eigenvalues of {int(negative.sum())} covariance(s) "
            f"to zero (down to {lam_min[negative].min():.3g})",
            UtrackNumericalWarning,
            stacklevel=3,
        )
        out = out.copy()
        rows = np.flatnonzero(negative)
        w, v = np.linalg.eigh(out[rows])
        w = np.maximum(w, 0.0)
        fixed = (v * w[:, None, :]) @ v.swapaxes(1, 2)
        out[rows] = 0.5 * (fixed + fixed.swapaxes(1, 2))
    return out


def check_array_field(value: Any, n: int, name: str) -> npt.NDArray[Any]:
    """Check an extra per-row field: any array whose first dimension is N.

    Parameters
    ----------
    value : array_like, shape (N, ...)
        The field's values, one entry per row.
    n : int
        Expected number of rows N.
    name : str
        Field name used in error messages.

    Returns
    -------
    ndarray, shape (N, ...)
        ``np.asarray(value)`` (not copied).

    Raises
    ------
    UtrackError
        If the array is 0-d or its first dimension is not N.
    """
    arr = np.asarray(value)
    if arr.ndim == 0 or arr.shape[0] != n:
        raise UtrackError(
            f"extra field {name!r} must have a leading dimension {n}, got {arr.shape}"
        )
    return arr
