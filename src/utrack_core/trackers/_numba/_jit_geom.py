"""Numba twins of the geometry kernels of :mod:`.._np_geom` (and ``boxes._iou_trusted``).

The overlaps, the ellipse masks, the relaxed boxes and the relative uncertainty do the
twin's operations in the twin's order: bit identical. :func:`det_noise` forms the products
of ``J C J^T`` in index order with separate multiplications and additions, where NumPy
hands them to BLAS (fused multiply-adds on most x86-64 builds): agreement to rounding,
about 1e-13 relative to ``|J| |C| |J|^T``. The overlaps allocate one scratch, a (5, D)
column copy of ``b`` (contiguous columns let the cell loop vectorise).
"""

from __future__ import annotations

import functools
import math
from typing import Literal

import numpy as np

from ..._typing import BoolArray, FloatArray, IntArray
from ...config import UncertaintyConfig
from ...detections import Detections
from ...ellipse import chi2_2dof_quantile
from ...kalman import MEASUREMENT_NOISE_RTOL, RELEASED_ASPECT_VARIANCE
from ._jit_cache import jit as _jit

__all__ = [
    "det_noise", "ellipse_masks", "giou_dense", "iou_dense",
    "rel_uncertainty", "relaxed",
]

#: The `idx` of a kernel that can gather rows, when it takes every row.
_NO_ROWS = np.zeros(0, dtype=np.int64)

_TINY = float(np.finfo(np.float64).tiny)
_RULE_CODES = {"paper": 0, "released": 1, "axis_aligned": 2}
_FMT_CODES = {"cxcyah": 0, "cxcysr": 1}
_MODE_CODES = {"jacobian": 0, "released": 1}

_quantile = functools.lru_cache(maxsize=32)(chi2_2dof_quantile)


# --------------------------------------------------------------------------- overlaps
def _columns(b: FloatArray, offset: float) -> FloatArray:
    """``b``'s coordinates as rows (4, D), then its areas with ``offset`` (the scratch).

    Contiguous columns let the cell loops of the overlap kernels vectorise.
    """
    n_b = b.shape[0]
    cols = np.empty((5, n_b))
    for j in range(n_b):
        cols[0, j] = b[j, 0]
        cols[1, j] = b[j, 1]
        cols[2, j] = b[j, 2]
        cols[3, j] = b[j, 3]
        cols[4, j] = (b[j, 2] - b[j, 0] + offset) * (b[j, 3] - b[j, 1] + offset)
    return cols


_columns_nb = _jit(_columns)


def _iou_dense_impl(a: FloatArray, b: FloatArray, offset: float) -> FloatArray:
    """IoU (T, D) with the arithmetic of ``boxes._iou_trusted``."""
    n_a, n_b = a.shape[0], b.shape[0]
    out = np.empty((n_a, n_b))
    cols = _columns_nb(b, offset)
    bx1, by1, bx2, by2, area_b = cols[0], cols[1], cols[2], cols[3], cols[4]
    add = offset != 0.0
    for i in range(n_a):
        ax1, ay1, ax2, ay2 = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
        area_a = (ax2 - ax1 + offset) * (ay2 - ay1 + offset)
        row = out[i]
        for j in range(n_b):
            iw = (ax2 if ax2 < bx2[j] else bx2[j]) - (ax1 if ax1 > bx1[j] else bx1[j])
            ih = (ay2 if ay2 < by2[j] else by2[j]) - (ay1 if ay1 > by1[j] else by1[j])
            if add:
                iw += offset
                ih += offset
            iw = iw if iw > 0.0 else 0.0
            ih = ih if ih > 0.0 else 0.0
            inter = iw * ih
            union = (area_a + area_b[j]) - inter
            ratio = inter / union  # inf or NaN where union <= 0: not kept
            row[j] = ratio if union > 0.0 else 0.0
    return out


_iou_dense_nb = _jit(_iou_dense_impl)


def _giou_dense_impl(a: FloatArray, b: FloatArray) -> FloatArray:
    """GIoU (T, D) with the arithmetic of ``_np_geom.giou_dense`` (either branch)."""
    n_a, n_b = a.shape[0], b.shape[0]
    out = np.empty((n_a, n_b))
    cols = _columns_nb(b, 0.0)
    bx1, by1, bx2, by2, area_b = cols[0], cols[1], cols[2], cols[3], cols[4]
    for i in range(n_a):
        ax1, ay1, ax2, ay2 = a[i, 0], a[i, 1], a[i, 2], a[i, 3]
        area_a = (ax2 - ax1) * (ay2 - ay1)
        row = out[i]
        for j in range(n_b):
            iw = (ax2 if ax2 < bx2[j] else bx2[j]) - (ax1 if ax1 > bx1[j] else bx1[j])
            ih = (ay2 if ay2 < by2[j] else by2[j]) - (ay1 if ay1 > by1[j] else by1[j])
            inter = iw * ih if (iw > 0.0 and ih > 0.0) else 0.0
            union = (area_a + area_b[j]) - inter
            enclose = ((ax2 if ax2 > bx2[j] else bx2[j]) - (ax1 if ax1 < bx1[j] else bx1[j])) * (
                (ay2 if ay2 > by2[j] else by2[j]) - (ay1 if ay1 < by1[j] else by1[j])
            )
            ratio = inter / union  # inf or NaN where not positive: not kept
            iou = ratio if union > 0.0 else 0.0
            gap = enclose - union
            gap = gap if gap > 0.0 else 0.0
            penalty = gap / enclose
            row[j] = iou - (penalty if enclose > 0.0 else 0.0)
    return out


_giou_dense_nb = _jit(_giou_dense_impl)


# --------------------------------------------------------------------------- ellipses
def _max_nan(x: float, y: float) -> float:
    """``np.maximum`` of two floats (NaN propagates)."""
    return x if (x >= y or x != x) else y


_max_nan_nb = _jit(_max_nan)


def _block_eig(a: float, b: float, d: float) -> tuple[float, float]:
    """Clipped eigenvalues (max, min) of ``[[a, b], [b, d]]`` as ``_np_geom.ellipse_masks``."""
    lam_max = 0.5 * (a + d) + math.hypot(0.5 * (a - d), b)
    det = a * d - b * b
    lam_min = det / lam_max if lam_max > 0.0 else 0.0
    return _max_nan_nb(lam_max, 0.0), _max_nan_nb(lam_min, 0.0)


_block_eig_nb = _jit(_block_eig)


def _ellipse_masks_impl(
    boxes: FloatArray, covs: FloatArray, r2: float, rule: int, tau1: float, tau2: float
) -> BoolArray:
    """Return both ellipse-filter masks, the rows of one (2, K) array.

    `rule` 0 paper, 1 released, 2 axis-aligned.
    """
    k = boxes.shape[0]
    both = np.empty((2, k), dtype=np.bool_)
    keep1 = both[0]
    keep2 = both[1]
    for n in range(k):
        w = boxes[n, 2] - boxes[n, 0]
        h = boxes[n, 3] - boxes[n, 1]
        if rule == 2:
            major = _max_nan_nb(math.sqrt(r2 * covs[n, 0, 0]), math.sqrt(r2 * covs[n, 2, 2]))
            minor = _max_nan_nb(math.sqrt(r2 * covs[n, 1, 1]), math.sqrt(r2 * covs[n, 3, 3]))
        else:
            max_a, min_a = _block_eig_nb(covs[n, 0, 0], covs[n, 0, 1], covs[n, 1, 1])
            max_b, min_b = _block_eig_nb(covs[n, 2, 2], covs[n, 2, 3], covs[n, 3, 3])
            major = math.sqrt(r2 * _max_nan_nb(max_a, max_b))
            minor = math.sqrt(r2 * _max_nan_nb(min_a, min_b))
        if rule == 1:
            major = np.trunc(2.0 * major) / 2.0
            minor = np.trunc(2.0 * minor) / 2.0
            keep1[n] = (major < tau1 * w) and (minor < tau1 * h)
            keep2[n] = (major < tau2 * w) and (minor < tau2 * h)
        else:
            keep1[n] = (major <= tau1 * w) and (minor <= tau1 * h)
            keep2[n] = (major <= tau2 * w) and (minor <= tau2 * h)
    return both


_ellipse_masks_nb = _jit(_ellipse_masks_impl)
#: ellipse_masks' kernel arguments per configuration, by identity (configurations are
#: frozen, and one changed in place would keep its old arguments; the entry holds the
#: configuration, so its id cannot be reused; converting them on every frame is a
#: measurable part of the call).
_MASK_PARAMS: dict[int, tuple[UncertaintyConfig, float, int, float, float]] = {}


def _relaxed_impl(
    boxes: FloatArray, covs: FloatArray, idx: IntArray, gather: bool, q: float
) -> FloatArray:
    """Boxes (K, 4) enlarged by ``sqrt(q * var)`` of each corner coordinate.

    Of every row, or with `gather` of rows `idx` (K = len(idx)).
    """
    k = idx.shape[0] if gather else boxes.shape[0]
    out = np.empty((k, 4))
    for o in range(k):
        n = idx[o] if gather else o
        out[o, 0] = boxes[n, 0] - math.sqrt(q * covs[n, 0, 0])
        out[o, 1] = boxes[n, 1] - math.sqrt(q * covs[n, 1, 1])
        out[o, 2] = boxes[n, 2] + math.sqrt(q * covs[n, 2, 2])
        out[o, 3] = boxes[n, 3] + math.sqrt(q * covs[n, 3, 3])
    return out


_relaxed_nb = _jit(_relaxed_impl)


# --------------------------------------------------------------------------- noise
def _jrow_dot(kind: int, p: float, q: float, v0: float, v1: float, v2: float,
              v3: float) -> float:
    """Dot product of a Jacobian row with ``v``, in index order, zero entries skipped.

    Row kinds: centre x ``(1/2, 0, 1/2, 0)``, centre y ``(0, 1/2, 0, 1/2)``, ``(p, q, -p,
    -q)`` (aspect ``p = -1/h, q = w/h^2``; area ``p = -h, q = -w``), height ``(0, -1, 0,
    1)`` and zero.
    """
    if kind == 0:
        return 0.5 * v0 + 0.5 * v2
    if kind == 1:
        return 0.5 * v1 + 0.5 * v3
    if kind == 2:
        return ((p * v0 + q * v1) + (-p) * v2) + (-q) * v3
    if kind == 3:
        return -v1 + v3
    return 0.0


_jrow_dot_nb = _jit(_jrow_dot)


def _det_noise_impl(
    boxes: FloatArray, covs: FloatArray, idx: IntArray, gather: bool, fmt: int, mode: int,
    rtol: float, tiny: float, aspect_var: float,
) -> FloatArray:
    """``sym(J C J^T + floor)`` (K, 4, 4); `fmt` 0 cxcyah, 1 cxcysr; `mode` 0 jacobian.

    Of every row of `boxes` and `covs`, or with `gather` of rows `idx` (K = len(idx)).
    """
    k = idx.shape[0] if gather else boxes.shape[0]
    out = np.empty((k, 4, 4))
    aspect = 2 if fmt == 0 else 3
    for o in range(k):
        n = idx[o] if gather else o
        w = boxes[n, 2] - boxes[n, 0]
        h = boxes[n, 3] - boxes[n, 1]
        inv_h = -1 / h
        w_h2 = w / (h * h)
        # Row kinds and (p, q) of J's rows 2 and 3 (rows 0 and 1 are the centre).
        if fmt == 0:
            k2, p2, q2, k3, p3, q3 = 2, inv_h, w_h2, 3, 0.0, 0.0
        else:
            k2, p2, q2, k3, p3, q3 = 2, -h, -w, 2, inv_h, w_h2
        if mode == 1:
            if aspect == 2:
                k2 = 4
            else:
                k3 = 4
        R = out[o]
        for i in range(4):
            if i == 0:
                ki, pi, qi = 0, 0.0, 0.0
            elif i == 1:
                ki, pi, qi = 1, 0.0, 0.0
            elif i == 2:
                ki, pi, qi = k2, p2, q2
            else:
                ki, pi, qi = k3, p3, q3
            # Row i of M = J C (column c of C), then row i of R = M J^T.
            m0 = _jrow_dot_nb(ki, pi, qi, covs[n, 0, 0], covs[n, 1, 0], covs[n, 2, 0],
                              covs[n, 3, 0])
            m1 = _jrow_dot_nb(ki, pi, qi, covs[n, 0, 1], covs[n, 1, 1], covs[n, 2, 1],
                              covs[n, 3, 1])
            m2 = _jrow_dot_nb(ki, pi, qi, covs[n, 0, 2], covs[n, 1, 2], covs[n, 2, 2],
                              covs[n, 3, 2])
            m3 = _jrow_dot_nb(ki, pi, qi, covs[n, 0, 3], covs[n, 1, 3], covs[n, 2, 3],
                              covs[n, 3, 3])
            R[i, 0] = _jrow_dot_nb(0, 0.0, 0.0, m0, m1, m2, m3)
            R[i, 1] = _jrow_dot_nb(1, 0.0, 0.0, m0, m1, m2, m3)
            R[i, 2] = _jrow_dot_nb(k2, p2, q2, m0, m1, m2, m3)
            R[i, 3] = _jrow_dot_nb(k3, p3, q3, m0, m1, m2, m3)
        if mode == 1:
            R[aspect, aspect] = aspect_var
            if fmt == 0:
                for c in range(3):
                    R[3, c] = 0.0
                    R[c, 3] = 0.0
        # The relative floor: |z| per coordinate, cx and cy by h.
        if fmt == 0:
            s2, s3 = abs(w / h), abs(h)
        else:
            s2, s3 = abs(w * h), abs(w / h)
        t = rtol * h
        R[0, 0] += t * t + tiny
        R[1, 1] += t * t + tiny
        t = rtol * s2
        R[2, 2] += t * t + tiny
        t = rtol * s3
        R[3, 3] += t * t + tiny
        for i in range(4):
            for j in range(i + 1, 4):
                v = 0.5 * (R[i, j] + R[j, i])
                R[i, j] = v
                R[j, i] = v
    return out


_det_noise_nb = _jit(_det_noise_impl)


# --------------------------------------------------------------------------- public
def iou_dense(a: FloatArray, b: FloatArray, offset: float) -> FloatArray:
    """Twin of ``boxes._iou_trusted`` (same contract, results to rounding)."""
    # C order always: ByteTrack's reference boxes come per coordinate (Fortran order), and
    # another layout would be another compiled specialisation, compiled on its own first use.
    out: FloatArray = _iou_dense_nb(
        np.ascontiguousarray(a), np.ascontiguousarray(b), float(offset)
    )
    return out


def giou_dense(a: FloatArray, b: FloatArray) -> FloatArray:
    """Twin of :func:`._np_geom.giou_dense` (same contract, results to rounding)."""
    out: FloatArray = _giou_dense_nb(a, b)
    return out


def ellipse_masks(
    dets: Detections, unc: UncertaintyConfig
) -> tuple[BoolArray | None, BoolArray | None]:
    """Twin of :func:`._np_geom.ellipse_masks` (same contract, results to rounding)."""
    covs = dets.covariances
    if not unc.ellipse_filter or covs is None:
        return None, None
    hit = _MASK_PARAMS.get(id(unc))
    if hit is None or hit[0] is not unc:
        if len(_MASK_PARAMS) >= 64:
            _MASK_PARAMS.clear()
        hit = _MASK_PARAMS[id(unc)] = (
            unc, _quantile(unc.ellipse_prob), _RULE_CODES[unc.ellipse_rule], float(unc.tau1),
            float(unc.tau2),
        )
    both: BoolArray = _ellipse_masks_nb(dets.boxes, covs, hit[1], hit[2], hit[3], hit[4])
    return both[0], both[1]


def relaxed(boxes: FloatArray, covs: FloatArray | None, prob: float) -> FloatArray:
    """Twin of :func:`._np_geom.relaxed` (same contract, results to rounding)."""
    if covs is None:
        return boxes.copy()
    out: FloatArray = _relaxed_nb(boxes, covs, _NO_ROWS, False, _quantile(prob))
    return out


def det_noise(
    boxes: FloatArray,
    covs: FloatArray,
    fmt: Literal["cxcyah", "cxcysr"],
    mode: Literal["jacobian", "released"],
) -> FloatArray:
    """Twin of :func:`._np_geom.det_noise` (same contract, results to rounding)."""
    out: FloatArray = _det_noise_nb(
        boxes, covs, _NO_ROWS, False, _FMT_CODES[fmt], _MODE_CODES[mode],
        MEASUREMENT_NOISE_RTOL, _TINY, RELEASED_ASPECT_VARIANCE,
    )
    return out


# --------------------------------------------------------------------------- relative uncertainty
def _rel_uncertainty_impl(
    boxes: FloatArray, covs: FloatArray, valid: BoolArray, ref_mask: BoolArray
) -> tuple[FloatArray, FloatArray]:
    """``u`` (K,) and its reference values, with the arithmetic of the twin."""
    k = boxes.shape[0]
    u = np.zeros(k)
    ref = np.empty(k)
    m = 0
    for n in range(k):
        if valid[n]:
            w = boxes[n, 2] - boxes[n, 0]
            h = boxes[n, 3] - boxes[n, 1]
            rel = (covs[n, 0, 0] + covs[n, 2, 2]) / (w * w) + (covs[n, 1, 1] + covs[n, 3, 3]) / (
                h * h
            )
            u[n] = math.sqrt(0.25 * rel)
        if ref_mask[n] and math.isfinite(u[n]) and u[n] > 0.0:
            ref[m] = u[n]
            m += 1
    return u, ref[:m].copy()


_rel_uncertainty_nb = _jit(_rel_uncertainty_impl)


def rel_uncertainty(
    boxes: FloatArray, covs: FloatArray, valid: BoolArray, ref_mask: BoolArray
) -> tuple[FloatArray, FloatArray]:
    """Relative uncertainty of the `valid` rows and its reference values, in one pass.

    As :func:`._np_geom.rel_uncertainty` (bit identical): ``u`` (K,) is
    :func:`._relative.relative_uncertainty` on the valid rows and 0 elsewhere, the second
    array ``u[ref_mask]`` without non-finite and non-positive values, in row order.
    """
    u, ref = _rel_uncertainty_nb(boxes, covs, valid, ref_mask)
    return u, ref
