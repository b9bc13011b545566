"""Kalman predict and update specialised to the trackers' motion models.

Both motion models (:class:`~utrack_core.kalman.XYAHMotionModel` for ByteTrack and
:class:`~utrack_core.kalman.SORTMotionModel` for OC-SORT) are one-frame constant-velocity
models whose measurement matrix is ``H = [I_4 0]`` and whose transition adds velocity
``k`` to position ``k`` for the first ``n_vel`` coordinates. Exploiting that structure
turns the batched matrix products of :func:`utrack_core.kalman.predict` and
:func:`utrack_core.kalman.update` into slices and small products, with the same numerics
(float64, a linear solve for the gain, the Joseph-form covariance update, symmetrisation
after each step). ``tests/trackers/test_fastkf.py`` checks both against the generic filter.

Inputs are trusted (the trackers build them); nothing here validates.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Literal

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ._np_geom import det_noise
from ._np_track import det_xyah

__all__ = [
    "predict_cv",
    "predict_masked",
    "predict_sort",
    "predict_xyah",
    "q_diag_xyah",
    "q_weights",
    "replay_sort",
    "solve_spd4",
    "update_h",
    "update_rows",
    "update_xyah_dets",
]

def _symmetrise_(cov: FloatArray) -> None:
    """``cov <- (cov + cov^T) / 2`` in place.

    The sum goes to a new array and is copied back: an in-place add of an overlapping
    transposed operand costs NumPy about 1.6x as much on (60, 8, 8) (same values).
    """
    cov[...] = cov + cov.swapaxes(-1, -2)
    cov *= 0.5


def q_diag_xyah(
    mean: FloatArray, weight_position: float, weight_velocity: float, aspect_std: float,
    aspect_velocity_std: float,
) -> FloatArray:
    """ByteTrack's height-proportional process-noise variances (K, 8) for states (K, 8)."""
    weights, offsets = q_weights(weight_position, weight_velocity, aspect_std, aspect_velocity_std)
    # std = w_i * h (+ the constant aspect stds, where w_i = 0): same products as the
    # reference's w * h, and h * 0 + c == c exactly.
    std = mean[:, 3:4] * weights
    std += offsets
    out: FloatArray = std**2
    return out


@functools.lru_cache(maxsize=16)
def q_weights(
    wp: float, wv: float, aspect_std: float, aspect_velocity_std: float
) -> tuple[FloatArray, FloatArray]:
    """Return the height weights and constant stds (8,) of :func:`q_diag_xyah` (read-only).

    ``std_i = weights_i * h + offsets_i``; cached per parameter set (ByteTrack's are fixed).
    """
    weights = np.array([wp, wp, 0.0, wp, wv, wv, 0.0, wv])
    offsets = np.array([0.0, 0.0, aspect_std, 0.0, 0.0, 0.0, aspect_velocity_std, 0.0])
    weights.flags.writeable = offsets.flags.writeable = False
    return weights, offsets


def predict_cv(mean: FloatArray, cov: FloatArray, n_vel: int, q_diag: FloatArray) -> None:
    """One-frame constant-velocity prediction, in place.

    Parameters
    ----------
    mean : ndarray of float64, shape (K, d)
        States; coordinate ``k < n_vel`` has its velocity at index ``4 + k`` (both models
        put the velocities right after the four measured coordinates).
    cov : ndarray of float64, shape (K, d, d)
        Covariances, symmetric.
    n_vel : int
        Number of coordinates with a velocity (4 for ``xyah``, 3 for ``xysr``).
    q_diag : ndarray of float64, shape (K, d) or (d,)
        Diagonal of the process noise ``Q``.

    Notes
    -----
    ``x <- F x`` and ``P <- F P F^T + Q`` with ``F = I + E`` where ``E`` copies velocity
    ``4 + k`` onto position ``k``: ``F P`` adds rows, ``(F P) F^T`` adds columns. The sums
    are those of the dense product (its other terms are exact zeros).
    """
    pos, vel = slice(0, n_vel), slice(4, 4 + n_vel)
    mean[:, pos] += mean[:, vel]
    cov[:, pos, :] += cov[:, vel, :]
    cov[:, :, pos] += cov[:, :, vel]
    d = cov.shape[-1]
    flat = cov.reshape(len(cov), d * d)
    flat[:, :: d + 1] += q_diag
    _symmetrise_(cov)


def solve_spd4(S: FloatArray, B: FloatArray) -> FloatArray:
    """Solve ``S X = B`` for symmetric positive-definite 4x4 blocks.

    Parameters
    ----------
    S : ndarray of float64, shape (K, 4, 4)
        Innovation covariances.
    B : ndarray of float64, shape (K, 4, m)
        Right-hand sides.

    Returns
    -------
    ndarray of float64, shape (K, 4, m)

    Notes
    -----
    When every ``S`` is diagonal (the baselines: diagonal ``R`` and a block-diagonal
    state covariance) the solve is a division, else a batched LU solve
    (``numpy.linalg.solve``).
    """
    K = len(S)
    flat = S.reshape(K, 16)
    diag = flat[:, ::5]
    # Off-diagonal all zero <=> as many nonzeros in all entries as on the diagonal (two
    # counts: cheaper than gathering the 12 off-diagonal columns).
    if np.count_nonzero(flat) == np.count_nonzero(diag):
        out: FloatArray = B / diag[:, :, None]
        return out
    solved: FloatArray = np.linalg.solve(S, B).astype(np.float64, copy=False)
    return solved


def update_h(
    mean: FloatArray, cov: FloatArray, z: FloatArray, R: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Measurement update with ``H = [I_4 0]`` and a per-measurement noise (Joseph form).

    Parameters
    ----------
    mean : ndarray of float64, shape (K, d)
        Priors.
    cov : ndarray of float64, shape (K, d, d)
        Prior covariances.
    z : ndarray of float64, shape (K, 4)
        Measurements (the first four state coordinates).
    R : ndarray of float64, shape (K, 4, 4)
        Measurement noises.

    Returns
    -------
    mean, cov : ndarray of float64, shapes (K, d) and (K, d, d)
        Posteriors (new arrays). ``S = P[:4, :4] + R``, ``K = P[:, :4] S^-1`` (solved),
        ``P' = (I - K H) P (I - K H)^T + K R K^T``, symmetrised.
    """
    S = cov[:, :4, :4] + R  # exactly symmetric: both terms are
    gain_t = solve_spd4(S, cov[:, :4, :])  # (K, 4, d) = S^-1 H P = (P H^T S^-1)^T
    gain = gain_t.swapaxes(1, 2)  # (K, d, 4)
    innovation = z - mean[:, :4]
    new_mean = mean + (gain @ innovation[:, :, None])[:, :, 0]
    # (I - K H) P (I - K H)^T: (I - K H) P = P - K (H P); then the same on the right.
    left = cov - gain @ cov[:, :4, :]
    joseph = left - left[:, :, :4] @ gain_t
    new_cov = joseph + gain @ R @ gain_t
    new_cov = new_cov + new_cov.swapaxes(1, 2)  # symmetrised (a fresh array: no copy back)
    new_cov *= 0.5
    return new_mean, new_cov


def predict_masked(
    mean: FloatArray,
    cov: FloatArray,
    gap: int,
    mask: BoolArray | None,
    step: Callable[[FloatArray, FloatArray], None],
) -> None:
    """Run `gap` frames of `step` on the rows in `mask` (None = all), in place.

    `step(mean, cov)` predicts every row it is given by one frame, in place. Rows are
    independent, so when most rows predict, every row is predicted and the others
    restored (one pass over contiguous arrays instead of a gather and a scatter).
    """
    if mask is None:
        for _ in range(gap):
            step(mean, cov)
        return
    pool = mask.nonzero()[0]
    if 2 * len(pool) >= len(mean):
        skip = (~mask).nonzero()[0]
        sm, sc = mean.take(skip, 0), cov.take(skip, 0)
        for _ in range(gap):
            step(mean, cov)
        mean[skip] = sm
        cov[skip] = sc
    elif len(pool):
        pm, pc = mean.take(pool, 0), cov.take(pool, 0)
        for _ in range(gap):
            step(pm, pc)
        mean[pool] = pm
        cov[pool] = pc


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
    """ByteTrack's prediction of the rows in `mask` (None = all), `gap` frames, in place.

    Each frame uses :func:`q_diag_xyah` of the current state, then :func:`predict_cv`
    (through :func:`predict_masked`).
    """
    args = (weight_position, weight_velocity, aspect_std, aspect_velocity_std)

    def step(m: FloatArray, c: FloatArray) -> None:
        predict_cv(m, c, 4, q_diag_xyah(m, *args))

    predict_masked(mean, cov, gap, mask, step)


def predict_sort(mean: FloatArray, cov: FloatArray, q_diag: FloatArray, gap: int) -> None:
    """OC-SORT's prediction of every row, `gap` frames, in place.

    Each frame first zeroes the area velocity where it would make the area non-positive
    (the reference's clamp), then applies :func:`predict_cv` with the constant `q_diag` (7,).
    """
    for _ in range(gap):
        mean[(mean[:, 6] + mean[:, 2]) <= 0, 6] = 0.0
        predict_cv(mean, cov, 3, q_diag)


def update_rows(
    mean: FloatArray, cov: FloatArray, rows: IntArray, z: FloatArray, R: FloatArray
) -> None:
    """:func:`update_h` of the distinct rows `rows` of `mean` (T, d) / `cov` (T, d, d), in place."""
    m, c = update_h(mean.take(rows, 0), cov.take(rows, 0), z, R)
    mean[rows] = m
    cov[rows] = c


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
    """ByteTrack's update of the distinct rows `rows` by detections `det_idx`, in place.

    The measurements are ``[cx, cy, a, h]`` of ``boxes[det_idx]`` and their noise the
    detector covariances ``covs[det_idx]`` mapped by :func:`._np_geom.det_noise`
    (``"cxcyah"``, `mode`) times `scale`; then :func:`update_rows`, and the covariances
    are kept as the rows' last observation (``obs_cov[rows] = covs[det_idx]``). One
    call for what the numba back-end fuses (:func:`._numba._jit_kf.update_xyah_dets`).
    """
    b, c = boxes.take(det_idx, 0), covs.take(det_idx, 0)
    R = det_noise(b, c, "cxcyah", mode)
    update_rows(mean, cov, rows, det_xyah(b), R if scale == 1.0 else R * scale)
    obs_cov[rows] = c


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
    """OC-SORT's observation-centric re-update (ORU) along a virtual path, in place.

    Parameters
    ----------
    mean : ndarray of float64, shape (K, 7)
        Each row's saved prior (the state predicted into the first missed frame).
    cov : ndarray of float64, shape (K, 7, 7)
        Its covariance.
    z1, z2 : ndarray of float64, shape (K, 4)
        Last observation before the gap and the new one, ``[cx, cy, s, r]``.
    gaps : ndarray of int64, shape (K,)
        Frames from `z1` to `z2`.
    offset : ndarray of int64, shape (K,)
        Frames from `z1` to the saved prior.
    r_diag : ndarray of float64, shape (4,)
        Diagonal of the (fixed) measurement noise of the virtual observations.
    q_diag : ndarray of float64, shape (7,)
        Diagonal of the process noise.

    Notes
    -----
    Width and height move linearly from `z1` to `z2`; step ``i`` (``offset - 1 <= i <
    gaps``) updates with the virtual box of frame ``i + 1`` and, unless it is the last
    step, predicts one frame. Rows are independent; all rows at a step run as one batch.
    """
    k = len(mean)
    if k == 0:
        return
    R = np.zeros((k, 4, 4))
    R.reshape(k, 16)[:, ::5] = r_diag
    gaps_f = gaps.astype(np.float64)
    w1, h1 = np.sqrt(z1[:, 2] * z1[:, 3]), np.sqrt(z1[:, 2] / z1[:, 3])
    w2, h2 = np.sqrt(z2[:, 2] * z2[:, 3]), np.sqrt(z2[:, 2] / z2[:, 3])
    d = np.stack(
        [
            (z2[:, 0] - z1[:, 0]) / gaps_f,
            (z2[:, 1] - z1[:, 1]) / gaps_f,
            (w2 - w1) / gaps_f,
            (h2 - h1) / gaps_f,
        ],
        axis=1,
    )
    max_gap = int(gaps.max())
    if (offset == offset[0]).all():
        # Rows sorted by gap: the rows still replaying at step i are a suffix, so each
        # step works on slices of the sorted arrays (views; no gathering).
        order = np.argsort(gaps, kind="stable")
        g, zs, ds, ws, hs = gaps[order], z1[order], d[order], w1[order], h1[order]
        ms, cs, Rs = mean[order], cov[order], R[order]
        # Every step's virtual observations at once (the same elementwise arithmetic as
        # step by step), and the first row still replaying at each step.
        first = int(offset[0]) - 1
        steps_i = np.arange(first, max_gap)
        starts = np.searchsorted(g, np.arange(first, max_gap + 1), "right").tolist()
        step = (steps_i + 1).astype(np.float64)[:, None]
        w = ws[None, :] + step * ds[None, :, 2]
        h = hs[None, :] + step * ds[None, :, 3]
        zv = np.empty((len(steps_i), k, 4))
        zv[:, :, 0] = zs[None, :, 0] + step * ds[None, :, 0]
        zv[:, :, 1] = zs[None, :, 1] + step * ds[None, :, 1]
        zv[:, :, 2] = w * h
        with np.errstate(divide="ignore", invalid="ignore"):  # rows past their gap
            np.divide(w, h, out=zv[:, :, 3])
        for j in range(len(steps_i)):
            a = starts[j]  # first row with gap > i
            ms[a:], cs[a:] = update_h(ms[a:], cs[a:], zv[j, a:], Rs[a:])
            b = starts[j + 1]  # rows that go on predicting
            if b < k:
                predict_cv(ms[b:], cs[b:], 3, q_diag)
        mean[order] = ms
        cov[order] = cs
        return
    for i in range(int(offset.min()) - 1, max_gap):
        active = (i >= offset - 1) & (i < gaps)
        if not active.any():
            continue
        a_idx = np.flatnonzero(active)
        x = z1[a_idx, 0] + (i + 1) * d[a_idx, 0]
        y = z1[a_idx, 1] + (i + 1) * d[a_idx, 1]
        w_i = w1[a_idx] + (i + 1) * d[a_idx, 2]
        h_i = h1[a_idx] + (i + 1) * d[a_idx, 3]
        zi = np.stack([x, y, w_i * h_i, w_i / h_i], axis=1)
        mean[a_idx], cov[a_idx] = update_h(mean[a_idx], cov[a_idx], zi, R[a_idx])
        more = a_idx[i < gaps[a_idx] - 1]
        if len(more):
            pm, pc = mean[more], cov[more]
            predict_cv(pm, pc, 3, q_diag)
            mean[more], cov[more] = pm, pc
