"""Numba twins of :mod:`utrack_core.kalman`'s batched steps (and ``update_xyah_dets``).

The prediction does the twin's additions in the twin's order: bit identical. The update
forms the products of :func:`utrack_core.kalman.update_h` in index order (where NumPy hands
them to BLAS) and solves each innovation covariance on its own: a division where it is
diagonal, else LU with partial pivoting (LAPACK's method); results agree to rounding (about
1e-15 relative times the condition number of ``S``). An exactly singular ``S``, for which
LAPACK raises, gives inf or NaN here.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ..._typing import BoolArray, FloatArray, IntArray
from ...kalman import MEASUREMENT_NOISE_RTOL, RELEASED_ASPECT_VARIANCE
from ._jit_cache import jit as _jit
from ._jit_geom import _MODE_CODES, _TINY, _det_noise_nb
from ._jit_track import _det_xyah_nb

__all__ = [
    "predict_cv",
    "predict_sort",
    "predict_xyah",
    "replay_sort",
    "update_h",
    "update_rows",
    "update_xyah_dets",
]


#: Stand-in for ``mask=None`` (the kernel then ignores it).
_NO_MASK = np.zeros(0, dtype=np.bool_)


# --------------------------------------------------------------------------- one-row steps
def _symmetrise_impl(P: FloatArray) -> None:
    """``P <- (P + P^T) / 2`` in place, for one (d, d) block."""
    d = P.shape[0]
    for i in range(d):
        for j in range(i + 1, d):
            v = (P[i, j] + P[j, i]) * 0.5
            P[i, j] = v
            P[j, i] = v


_symmetrise = _jit(_symmetrise_impl)


def _cv_transition_impl(m: FloatArray, P: FloatArray, n_vel: int) -> None:
    """``m <- F m``, ``P <- F P F^T`` for one row (the additions of ``predict_cv``)."""
    d = P.shape[0]
    for k in range(n_vel):
        m[k] += m[4 + k]
    for k in range(n_vel):  # F P: add the velocity rows onto the position rows
        for j in range(d):
            P[k, j] += P[4 + k, j]
    for i in range(d):  # (F P) F^T: the same on the columns
        for k in range(n_vel):
            P[i, k] += P[i, 4 + k]


_cv_transition = _jit(_cv_transition_impl)


def _cv_step_impl(m: FloatArray, P: FloatArray, n_vel: int, q: FloatArray) -> None:
    """One frame of ``predict_cv`` for one row with the process-noise diagonal `q` (d,)."""
    _cv_transition(m, P, n_vel)
    for i in range(P.shape[0]):
        P[i, i] += q[i]
    _symmetrise(P)


_cv_step = _jit(_cv_step_impl)


def _solve4_impl(work: FloatArray, d: int) -> None:
    """``X = S^-1 B`` for one 4x4 block and `d` columns of B.

    ``work`` rows 0-3 hold S (columns 0-3), rows 8-11 hold B and rows 4-7 receive X.

    A division when S is diagonal (bit identical to the twin's division path), else LU
    with partial pivoting, as the twin's ``numpy.linalg.solve`` (to rounding; rows 0-3 are
    overwritten by the factors).
    """
    s00, s11, s22, s33 = work[0, 0], work[1, 1], work[2, 2], work[3, 3]
    diagonal = True
    for i in range(4):
        for j in range(4):
            if i != j and work[i, j] != 0.0:
                diagonal = False
    if diagonal:
        for j in range(d):
            work[4, j] = work[8, j] / s00
            work[5, j] = work[9, j] / s11
            work[6, j] = work[10, j] / s22
            work[7, j] = work[11, j] / s33
        return
    # LU with partial pivoting, the method of the twin (LAPACK's gesv).
    for k in range(4):
        for j in range(d):
            work[4 + k, j] = work[8 + k, j]
    for k in range(4):
        p = k
        big = abs(work[k, k])
        for i in range(k + 1, 4):
            if abs(work[i, k]) > big:
                big = abs(work[i, k])
                p = i
        if p != k:
            for j in range(4):
                t = work[k, j]
                work[k, j] = work[p, j]
                work[p, j] = t
            for j in range(d):
                t = work[4 + k, j]
                work[4 + k, j] = work[4 + p, j]
                work[4 + p, j] = t
        for i in range(k + 1, 4):
            f = work[i, k] / work[k, k]
            for j in range(k + 1, 4):
                work[i, j] -= f * work[k, j]
            for j in range(d):
                work[4 + i, j] -= f * work[4 + k, j]
    for k in range(3, -1, -1):
        for j in range(d):
            acc = work[4 + k, j]
            for m in range(k + 1, 4):
                acc -= work[k, m] * work[4 + m, j]
            work[4 + k, j] = acc / work[k, k]


_solve4 = _jit(_solve4_impl)


def _update_one_impl(
    mi: FloatArray, Pi: FloatArray, z: FloatArray, R: FloatArray, mo: FloatArray,
    Po: FloatArray, work: FloatArray,
) -> None:
    """``update_h`` of one row: prior (`mi`, `Pi`) to posterior (`mo`, `Po`).

    The outputs may be the inputs (in place). `work` (15, W >= max(d, 4)) is scratch whose
    columns ``d:`` of rows 8-11 are zero: the loops over columns run over all W (a fixed
    trip count of 8 lets the compiler vectorise them, where 7 would not).
    """
    d = Pi.shape[0]
    W = work.shape[1]
    for i in range(4):
        for j in range(4):
            work[i, j] = Pi[i, j] + R[i, j]
    for k in range(4):  # H P, kept: the rows of Pi may be overwritten below
        for j in range(d):
            work[8 + k, j] = Pi[k, j]
    _solve4(work, W)  # rows 4-7: gain^T = S^-1 H P (4, d), zeros beyond
    e0, e1, e2, e3 = z[0] - mi[0], z[1] - mi[1], z[2] - mi[2], z[3] - mi[3]
    for i in range(d):
        acc = 0.0
        acc += work[4, i] * e0
        acc += work[5, i] * e1
        acc += work[6, i] * e2
        acc += work[7, i] * e3
        mo[i] = mi[i] + acc
    for i in range(d):  # row i of the Joseph form
        g0, g1, g2, g3 = work[4, i], work[5, i], work[6, i], work[7, i]  # gain[i, :]
        # left = P - gain (H P): the first four entries of its row i.
        l0 = Pi[i, 0] - (((0.0 + g0 * work[8, 0]) + g1 * work[9, 0]) + g2 * work[10, 0]
                         + g3 * work[11, 0])
        l1 = Pi[i, 1] - (((0.0 + g0 * work[8, 1]) + g1 * work[9, 1]) + g2 * work[10, 1]
                         + g3 * work[11, 1])
        l2 = Pi[i, 2] - (((0.0 + g0 * work[8, 2]) + g1 * work[9, 2]) + g2 * work[10, 2]
                         + g3 * work[11, 2])
        l3 = Pi[i, 3] - (((0.0 + g0 * work[8, 3]) + g1 * work[9, 3]) + g2 * work[10, 3]
                         + g3 * work[11, 3])
        gr0 = g0 * R[0, 0] + g1 * R[1, 0] + g2 * R[2, 0] + g3 * R[3, 0]  # (gain R)[i, :]
        gr1 = g0 * R[0, 1] + g1 * R[1, 1] + g2 * R[2, 1] + g3 * R[3, 1]
        gr2 = g0 * R[0, 2] + g1 * R[1, 2] + g2 * R[2, 2] + g3 * R[3, 2]
        gr3 = g0 * R[0, 3] + g1 * R[1, 3] + g2 * R[2, 3] + g3 * R[3, 3]
        for j in range(W):  # (gain H P)[i, j], (left H^T gain^T)[i, j], (gain R gain^T)[i, j]
            x0, x1, x2, x3 = work[4, j], work[5, j], work[6, j], work[7, j]
            work[12, j] = (((0.0 + g0 * work[8, j]) + g1 * work[9, j]) + g2 * work[10, j]
                           + g3 * work[11, j])
            work[13, j] = ((0.0 + l0 * x0) + l1 * x1) + l2 * x2 + l3 * x3
            work[14, j] = ((0.0 + gr0 * x0) + gr1 * x1) + gr2 * x2 + gr3 * x3
        for j in range(d):  # joseph = left - left H^T gain^T, plus gain R gain^T
            Po[i, j] = ((Pi[i, j] - work[12, j]) - work[13, j]) + work[14, j]
    _symmetrise(Po)


_update_one = _jit(_update_one_impl)


# --------------------------------------------------------------------------- batch kernels
def _predict_cv_impl(
    mean: FloatArray, cov: FloatArray, n_vel: int, q: FloatArray, q_stride: int
) -> None:
    for r in range(mean.shape[0]):
        _cv_step(mean[r], cov[r], n_vel, q[r * q_stride])


def _predict_xyah_impl(
    mean: FloatArray, cov: FloatArray, wp: float, wv: float, aspect_std: float,
    aspect_velocity_std: float, gap: int, mask: BoolArray, use_mask: bool,
) -> None:
    for r in range(mean.shape[0]):
        if use_mask and not mask[r]:
            continue
        m, P = mean[r], cov[r]
        for _ in range(gap):
            h = m[3]
            # q_diag_xyah: std = h * w_i + c_i, squared (h * 0 + c as in the twin).
            s0, s4 = h * wp + 0.0, h * wv + 0.0
            s2, s6 = h * 0.0 + aspect_std, h * 0.0 + aspect_velocity_std
            _cv_transition(m, P, 4)
            P[0, 0] += s0 * s0
            P[1, 1] += s0 * s0
            P[2, 2] += s2 * s2
            P[3, 3] += s0 * s0
            P[4, 4] += s4 * s4
            P[5, 5] += s4 * s4
            P[6, 6] += s6 * s6
            P[7, 7] += s4 * s4
            _symmetrise(P)


def _predict_sort_impl(mean: FloatArray, cov: FloatArray, q: FloatArray, gap: int) -> None:
    for r in range(mean.shape[0]):
        m, P = mean[r], cov[r]
        for _ in range(gap):
            if m[6] + m[2] <= 0:
                m[6] = 0.0
            _cv_step(m, P, 3, q)


def _update_h_impl(
    mean: FloatArray, cov: FloatArray, z: FloatArray, R: FloatArray, out_mean: FloatArray,
    out_cov: FloatArray,
) -> None:
    work = np.zeros((15, max(cov.shape[2], 8)))
    for r in range(mean.shape[0]):
        _update_one(mean[r], cov[r], z[r], R[r], out_mean[r], out_cov[r], work)


def _update_rows_impl(
    mean: FloatArray, cov: FloatArray, rows: IntArray, z: FloatArray, R: FloatArray
) -> None:
    work = np.zeros((15, max(cov.shape[2], 8)))
    for n in range(rows.shape[0]):
        r = rows[n]
        m, P = mean[r], cov[r]
        _update_one(m, P, z[n], R[n], m, P, work)


def _replay_sort_impl(
    mean: FloatArray, cov: FloatArray, z1: FloatArray, z2: FloatArray, gaps: IntArray,
    offset: IntArray, r_diag: FloatArray, q: FloatArray,
) -> None:
    work = np.zeros((15, max(cov.shape[2], 8)))
    R = np.zeros((4, 4))
    for k in range(4):
        R[k, k] = r_diag[k]
    zi = np.empty(4)
    for r in range(mean.shape[0]):
        m, P = mean[r], cov[r]
        a0, a1, a2, a3 = z1[r, 0], z1[r, 1], z1[r, 2], z1[r, 3]
        b0, b1, b2, b3 = z2[r, 0], z2[r, 1], z2[r, 2], z2[r, 3]
        w1, h1 = math.sqrt(a2 * a3), math.sqrt(a2 / a3)
        w2, h2 = math.sqrt(b2 * b3), math.sqrt(b2 / b3)
        n_gap = gaps[r]
        g = float(n_gap)
        d0, d1, d2, d3 = (b0 - a0) / g, (b1 - a1) / g, (w2 - w1) / g, (h2 - h1) / g
        for i in range(offset[r] - 1, n_gap):
            step = float(i + 1)
            w = w1 + step * d2
            h = h1 + step * d3
            zi[0] = a0 + step * d0
            zi[1] = a1 + step * d1
            zi[2] = w * h
            zi[3] = w / h
            _update_one(m, P, zi, R, m, P, work)
            if i < n_gap - 1:
                _cv_step(m, P, 3, q)


_predict_cv_nb = _jit(_predict_cv_impl)
_predict_xyah_nb = _jit(_predict_xyah_impl)
_predict_sort_nb = _jit(_predict_sort_impl)
_update_h_nb = _jit(_update_h_impl)
_update_rows_nb = _jit(_update_rows_impl)


def _update_xyah_dets_impl(
    mean: FloatArray, cov: FloatArray, rows: IntArray, boxes: FloatArray, covs: FloatArray,
    det_idx: IntArray, mode: int, rtol: float, tiny: float, aspect_var: float, scale: float,
    obs_cov: FloatArray,
) -> None:
    """:func:`_update_rows_impl` with z and R of detections `det_idx` (see the wrapper)."""
    z = _det_xyah_nb(boxes[det_idx])
    R = _det_noise_nb(boxes, covs, det_idx, True, 0, mode, rtol, tiny, aspect_var)
    if scale != 1.0:
        R *= scale
    _update_rows_nb(mean, cov, rows, z, R)
    for o in range(rows.shape[0]):
        obs_cov[rows[o]] = covs[det_idx[o]]


_update_xyah_dets_nb = _jit(_update_xyah_dets_impl)
_replay_sort_nb = _jit(_replay_sort_impl)


# --------------------------------------------------------------------------- public API
def predict_cv(mean: FloatArray, cov: FloatArray, n_vel: int, q_diag: FloatArray) -> None:
    """One-frame constant-velocity prediction, in place (:func:`utrack_core.kalman.predict_cv`)."""
    if q_diag.ndim == 1:
        _predict_cv_nb(mean, cov, n_vel, q_diag.reshape(1, -1), 0)
    else:
        _predict_cv_nb(mean, cov, n_vel, q_diag, 1)


def predict_xyah(
    mean: FloatArray,
    cov: FloatArray,
    weight_position: float,
    weight_velocity: float,
    aspect_std: float,
    aspect_velocity_std: float,
    gap: int,
    mask: BoolArray | None,
) -> None:
    """Twin of ``kalman.predict_xyah`` (same contract, results to rounding)."""
    if mask is None:
        _predict_xyah_nb(mean, cov, weight_position, weight_velocity, aspect_std,
                         aspect_velocity_std, gap, _NO_MASK, False)
    else:
        _predict_xyah_nb(mean, cov, weight_position, weight_velocity, aspect_std,
                         aspect_velocity_std, gap, mask, True)


def predict_sort(mean: FloatArray, cov: FloatArray, q_diag: FloatArray, gap: int) -> None:
    """Twin of ``kalman.predict_sort`` (same contract, results to rounding)."""
    _predict_sort_nb(mean, cov, q_diag, gap)


def update_h(
    mean: FloatArray, cov: FloatArray, z: FloatArray, R: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Twin of ``kalman.update_h`` (same contract, results to rounding)."""
    new_mean = np.empty(mean.shape)
    new_cov = np.empty(cov.shape)
    _update_h_nb(mean, cov, z, R, new_mean, new_cov)
    return new_mean, new_cov


def update_rows(
    mean: FloatArray, cov: FloatArray, rows: IntArray, z: FloatArray, R: FloatArray
) -> None:
    """Twin of ``kalman.update_rows`` (same contract, results to rounding)."""
    _update_rows_nb(mean, cov, rows, z, R)


def update_xyah_dets(
    mean: FloatArray,
    cov: FloatArray,
    rows: IntArray,
    boxes: FloatArray,
    covs: FloatArray,
    det_idx: IntArray,
    mode: Literal["jacobian", "released"],
    scale: float,
    obs_cov: FloatArray,
) -> None:
    """ByteTrack's update of rows `rows` by detections `det_idx`, with their own noise.

    Twin of :func:`.._np_track.update_xyah_dets`: the measurements ``det_xyah(boxes[det_idx])``
    (:mod:`._jit_track`), their noise ``det_noise(boxes[det_idx], covs[det_idx], "cxcyah",
    mode)`` (:mod:`._jit_geom`) times `scale`, :func:`update_rows`, and the covariances
    kept as the rows' last observation (``obs_cov[rows] = covs[det_idx]``), in one
    compiled call; the same kernels, so the same bits as composing them.
    """
    # C order: a strided array (Detections.trusted) would compile another specialisation.
    _update_xyah_dets_nb(
        mean, cov, rows, np.ascontiguousarray(boxes), np.ascontiguousarray(covs), det_idx,
        _MODE_CODES[mode], MEASUREMENT_NOISE_RTOL,
        _TINY, RELEASED_ASPECT_VARIANCE, float(scale), obs_cov,
    )


def replay_sort(
    mean: FloatArray,
    cov: FloatArray,
    z1: FloatArray,
    z2: FloatArray,
    gaps: IntArray,
    offset: IntArray,
    r_diag: FloatArray,
    q_diag: FloatArray,
) -> None:
    """Twin of ``kalman.replay_sort`` (same contract, results to rounding)."""
    _replay_sort_nb(mean, cov, z1, z2, gaps, offset, r_diag, q_diag)
