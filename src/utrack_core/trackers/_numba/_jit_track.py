"""Numba twins of the trackers' small per-frame array kernels of :mod:`.._np_track`.

:func:`previous_obs` and the IoU of :func:`first_round_cost` are bit identical to their
twins; the covariance products (``J P J^T``, which NumPy hands to BLAS) and the ``arccos``
of the direction cost may differ in the last bits (well within 1e-12 relative); NaN where
the twin gives NaN. The box conversions have no twin: NumPy's take a few microseconds.
"""

from __future__ import annotations

import math

import numpy as np

from ..._typing import BoolArray, FloatArray, IntArray
from .._np_track import DIRECTION_EPS as _DIRECTION_EPS
from ._jit_cache import jit as _jit

__all__ = [
    "first_round_cost",
    "previous_obs",
    "sort_cov_to_xyxy",
    "xyah_cov_to_xyxy",
]


#: Floor of s and r in the Jacobian of OC-SORT's output covariances.
_SR_FLOOR = 1e-12
_EMPTY_ROWS = np.zeros(0, dtype=np.int64)


# --------------------------------------------------------------------------- scalar helpers
def _nan_max_impl(a: float, b: float) -> float:
    """``np.maximum`` of two floats (NaN propagates)."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a >= b else b


_nan_max = _jit(_nan_max_impl)


def _jpjt_sym_impl(J: FloatArray, P: FloatArray, out: FloatArray) -> None:
    """``C = (J @ P) @ J.T``, then ``out = (C + C.T) * 0.5``; 4 x 4 `J`, `P` >= 4 x 4.

    Every product is formed (zeros of `J` included) and summed in index order, as the
    matrix products, so NaN and inf propagate as there. `out` (4, 4) holds `C` before it
    is symmetrised in place.
    """
    for i in range(4):
        a0 = J[i, 0] * P[0, 0] + J[i, 1] * P[1, 0] + J[i, 2] * P[2, 0] + J[i, 3] * P[3, 0]
        a1 = J[i, 0] * P[0, 1] + J[i, 1] * P[1, 1] + J[i, 2] * P[2, 1] + J[i, 3] * P[3, 1]
        a2 = J[i, 0] * P[0, 2] + J[i, 1] * P[1, 2] + J[i, 2] * P[2, 2] + J[i, 3] * P[3, 2]
        a3 = J[i, 0] * P[0, 3] + J[i, 1] * P[1, 3] + J[i, 2] * P[2, 3] + J[i, 3] * P[3, 3]
        for m in range(4):
            out[i, m] = a0 * J[m, 0] + a1 * J[m, 1] + a2 * J[m, 2] + a3 * J[m, 3]
    for i in range(4):
        for m in range(i, 4):
            sym = (out[i, m] + out[m, i]) * 0.5
            out[i, m] = sym
            out[m, i] = sym


_jpjt_sym = _jit(_jpjt_sym_impl)


# `[cx, cy, a, h]` of xyxy boxes (``_np_track.det_xyah``), for the compiled Kalman update.
def _det_xyah_impl(boxes: FloatArray) -> FloatArray:
    n = boxes.shape[0]
    out = np.empty((n, 4))
    for i in range(n):
        w = boxes[i, 2] - boxes[i, 0]
        h = boxes[i, 3] - boxes[i, 1]
        out[i, 0] = boxes[i, 0] + w / 2
        out[i, 1] = boxes[i, 1] + h / 2
        out[i, 2] = w / h
        out[i, 3] = h
    return out


_det_xyah_nb = _jit(_det_xyah_impl)


# --------------------------------------------------------------------------- covariances
def _xyah_cov_impl(mean: FloatArray, cov: FloatArray, rows: IntArray) -> FloatArray:
    n = rows.shape[0]
    out = np.empty((n, 4, 4))
    J = np.zeros((4, 4))
    # d(x1, y1, x2, y2) / d(cx, cy, a, h): x = cx -+ a h / 2, y = cy -+ h / 2.
    J[0, 0] = J[2, 0] = 1.0
    J[1, 1] = J[3, 1] = 1.0
    J[1, 3] = -0.5
    J[3, 3] = 0.5
    for q in range(n):
        r = rows[q]
        half_h = 0.5 * mean[r, 3]
        half_a = 0.5 * mean[r, 2]
        J[0, 2] = -half_h
        J[0, 3] = -half_a
        J[2, 2] = half_h
        J[2, 3] = half_a
        _jpjt_sym(J, cov[r], out[q])
    return out


def _sort_cov_impl(mean: FloatArray, cov: FloatArray, rows: IntArray) -> FloatArray:
    n = rows.shape[0]
    out = np.empty((n, 4, 4))
    J = np.zeros((4, 4))
    J[0, 0] = J[2, 0] = 1.0
    J[1, 1] = J[3, 1] = 1.0
    for q in range(n):
        r = rows[q]
        u = _nan_max(mean[r, 2], _SR_FLOOR)  # s
        v = _nan_max(mean[r, 3], _SR_FLOOR)  # r
        # boxes._jac_to_xyxy "cxcysr": w = sqrt(s r), h = sqrt(s / r)
        w = np.sqrt(u * v)
        h = np.sqrt(u / v)
        dw_ds = v / (2 * w)
        dw_dr = u / (2 * w)
        dh_ds = 1 / (2 * v * h)
        dh_dr = -u / (2 * (v * v) * h)
        J[0, 2] = -dw_ds / 2
        J[0, 3] = -dw_dr / 2
        J[2, 2] = dw_ds / 2
        J[2, 3] = dw_dr / 2
        J[1, 2] = -dh_ds / 2
        J[1, 3] = -dh_dr / 2
        J[3, 2] = dh_ds / 2
        J[3, 3] = dh_dr / 2
        _jpjt_sym(J, cov[r], out[q])
    return out


_xyah_cov_nb = _jit(_xyah_cov_impl)
_sort_cov_nb = _jit(_sort_cov_impl)


# --------------------------------------------------------------------------- OC-SORT rounds
def _previous_obs_impl(
    last_obs: FloatArray,
    ring_obs: FloatArray,
    ring_age: IntArray,
    age: IntArray,
    rows: IntArray,
    all_rows: bool,
    delta_t: int,
) -> FloatArray:
    n = last_obs.shape[0] if all_rows else rows.shape[0]
    out = np.empty((n, 5))
    for q in range(n):
        r = q if all_rows else rows[q]
        a = age[r]
        found = -1
        # Ages a - delta_t, ..., a - 1, oldest first (the reference's search order).
        for k in range(delta_t, 0, -1):
            back = a - k
            slot = back % delta_t
            if ring_age[r, slot] == back:
                found = slot
                break
        if found >= 0:
            for c in range(5):
                out[q, c] = ring_obs[r, found, c]
        else:
            for c in range(5):
                out[q, c] = last_obs[r, c]
    return out


def _first_round_impl(
    prev_all: FloatArray,
    hits: IntArray,
    has_velocity: BoolArray,
    velocity: FloatArray,
    det_boxes: FloatArray,
    det_scores: FloatArray,
    trk_boxes: FloatArray,
    inertia: float,
) -> tuple[FloatArray, FloatArray]:
    """Compute the two (D, T) matrices of ``first_round_cost``, row by row of detections.

    The per-track terms are first gathered into one small contiguous (9, T) scratch block
    (the only allocation besides the outputs), so that the pair loop runs along
    contiguous rows without branches and compiles to SIMD; ``arccos`` (a scalar libm call)
    is applied in a second pass over each cost row.
    """
    n_det = det_boxes.shape[0]
    n_trk = prev_all.shape[0]
    cost = np.empty((n_det, n_trk))
    iou = np.empty((n_det, n_trk))
    tv = np.empty((9, n_trk))
    for t in range(n_trk):
        # Previous-observation centre (-1s if never updated), velocity (0 without one),
        # weight valid * inertia, predicted box.
        if hits[t] <= 0:
            p0 = p1 = p2 = p3 = p4 = -1.0
        else:
            p0 = prev_all[t, 0]
            p1 = prev_all[t, 1]
            p2 = prev_all[t, 2]
            p3 = prev_all[t, 3]
            p4 = prev_all[t, 4]
        tv[0, t] = (p0 + p2) / 2.0
        tv[1, t] = (p1 + p3) / 2.0
        if has_velocity[t]:
            tv[2, t] = velocity[t, 1]
            tv[3, t] = velocity[t, 0]
        else:
            tv[2, t] = 0.0
            tv[3, t] = 0.0
        tv[4, t] = (1.0 if p4 >= 0 else 0.0) * inertia
        for j in range(4):
            tv[5 + j, t] = trk_boxes[t, j]
    cx2, cy2, vx, vy, weight = tv[0], tv[1], tv[2], tv[3], tv[4]
    bx1, by1, bx2, by2 = tv[5], tv[6], tv[7], tv[8]
    half_pi = np.pi / 2.0
    for d in range(n_det):
        ax1, ay1, ax2, ay2 = det_boxes[d, 0], det_boxes[d, 1], det_boxes[d, 2], det_boxes[d, 3]
        cx1 = (ax1 + ax2) / 2.0
        cy1 = (ay1 + ay2) / 2.0
        area_a = (ax2 - ax1 + 0.0) * (ay2 - ay1 + 0.0)
        crow = cost[d]
        irow = iou[d]
        for t in range(n_trk):
            # Cosine between the velocity and the unit direction previous obs -> detection.
            dx = cx1 - cx2[t]
            dy = cy1 - cy2[t]
            norm = np.sqrt(dx * dx + dy * dy)
            norm += _DIRECTION_EPS
            dx /= norm
            dy /= norm
            c = vx[t] * dx
            c += vy[t] * dy
            c = -1.0 if c < -1.0 else c  # np.clip (NaN stays NaN)
            c = 1.0 if c > 1.0 else c
            crow[t] = c
            # iou_dense(det_boxes, trk_boxes, 0.0) in its order of operations. Plain
            # min / max instead of np.minimum / np.maximum: they differ only for NaN
            # coordinates, which make that box's area, hence the union, NaN, so the IoU
            # is 0 either way.
            area_b = (bx2[t] - bx1[t] + 0.0) * (by2[t] - by1[t] + 0.0)
            iw = min(ax2, bx2[t]) - max(ax1, bx1[t])
            ih = min(ay2, by2[t]) - max(ay1, by1[t])
            iw = max(iw, 0.0)
            ih = max(ih, 0.0)
            inter = iw * ih
            union = area_a + area_b
            union -= inter
            irow[t] = inter / union if union > 0 else 0.0
        score = det_scores[d]
        for t in range(n_trk):
            angle = (half_pi - math.acos(crow[t])) / np.pi
            angle *= weight[t]
            crow[t] = angle * score
    return cost, iou


_previous_obs_nb = _jit(_previous_obs_impl)
_first_round_nb = _jit(_first_round_impl)


# --------------------------------------------------------------------------- public wrappers


def xyah_cov_to_xyxy(mean: FloatArray, cov: FloatArray, rows: IntArray) -> FloatArray:
    """Twin of :func:`._np_track.xyah_cov_to_xyxy` (same contract, results to rounding)."""
    out: FloatArray = _xyah_cov_nb(mean, cov, rows)
    return out


def sort_cov_to_xyxy(mean: FloatArray, cov: FloatArray, rows: IntArray) -> FloatArray:
    """Twin of :func:`._np_track.sort_cov_to_xyxy` (same contract, results to rounding)."""
    out: FloatArray = _sort_cov_nb(mean, cov, rows)
    return out


def previous_obs(
    last_obs: FloatArray,
    ring_obs: FloatArray,
    ring_age: IntArray,
    age: IntArray,
    rows: IntArray | None,
    delta_t: int,
) -> FloatArray:
    """OC-SORT's ``k_previous_obs`` of store rows, from the store fields passed explicitly.

    Twin of ``_np_track.previous_obs``: the observation ``delta_t``
    frames back, else the closest newer one in the ring, else the last one (-1s for
    tracks never observed).
    """
    if rows is None:
        out: FloatArray = _previous_obs_nb(
            last_obs, ring_obs, ring_age, age, _EMPTY_ROWS, True, int(delta_t)
        )
    else:
        out = _previous_obs_nb(last_obs, ring_obs, ring_age, age, rows, False, int(delta_t))
    return out


def first_round_cost(
    prev_all: FloatArray,
    hits: IntArray,
    has_velocity: BoolArray,
    velocity: FloatArray,
    det_boxes: FloatArray,
    det_scores: FloatArray,
    trk_boxes: FloatArray,
    inertia: float,
) -> tuple[FloatArray, FloatArray]:
    """Direction-consistency cost and IoU of OC-SORT's first association, in one loop.

    The ``cost`` and ``iou`` of ``_np_track.first_round_cost``: ``cost[d, t] = inertia *
    valid_t * (pi / 2 - arccos(cos)) / pi * score_d`` with ``cos`` between track t's
    velocity and the unit direction from its previous observation to detection d
    (clipped to [-1, 1]), and ``iou = iou_dense(det_boxes, trk_boxes, 0.0)``.
    """
    cost, iou = _first_round_nb(
        prev_all,
        hits,
        has_velocity,
        velocity,
        det_boxes,
        det_scores,
        trk_boxes,
        float(inertia),
    )
    return cost, iou
