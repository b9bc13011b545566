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

import numpy as np

from .._typing import FloatArray

__all__ = ["predict_cv", "q_diag_sort", "q_diag_xyah", "solve_spd4", "update_h"]

#: Flat positions of the off-diagonal entries of a 4x4 matrix.
_OFF_DIAGONAL_4 = np.flatnonzero(~np.eye(4, dtype=bool))


def _symmetrise_(cov: FloatArray) -> None:
    """``cov <- (cov + cov^T) / 2`` in place (NumPy buffers the overlapping operand)."""
    np.add(cov, cov.swapaxes(-1, -2), out=cov)
    cov *= 0.5


def q_diag_xyah(
    mean: FloatArray, weight_position: float, weight_velocity: float, aspect_std: float,
    aspect_velocity_std: float,
) -> FloatArray:
    """ByteTrack's height-proportional process-noise variances (K, 8) for states (K, 8)."""
    h = mean[:, 3]
    std = np.empty((len(mean), 8))
    std[:, 0] = std[:, 1] = std[:, 3] = weight_position * h
    std[:, 4] = std[:, 5] = std[:, 7] = weight_velocity * h
    std[:, 2] = aspect_std
    std[:, 6] = aspect_velocity_std
    return std**2


def q_diag_sort(process_noise_diag: tuple[float, ...]) -> FloatArray:
    """SORT's constant process-noise variances (7,)."""
    return np.asarray(process_noise_diag, dtype=np.float64)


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
    state covariance) the solve is a division; otherwise a batched LU solve
    (``numpy.linalg.solve``).
    """
    K = len(S)
    if not S.reshape(K, 16)[:, _OFF_DIAGONAL_4].any():
        diag = S.reshape(K, 16)[:, ::5]
        out: FloatArray = B / diag[:, :, None]
        return out
    return np.linalg.solve(S, B)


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
    S = cov[:, :4, :4] + R
    _symmetrise_(S)
    gain_t = solve_spd4(S, cov[:, :4, :])  # (K, 4, d) = S^-1 H P = (P H^T S^-1)^T
    gain = gain_t.swapaxes(1, 2)  # (K, d, 4)
    innovation = z - mean[:, :4]
    new_mean = mean + (gain @ innovation[:, :, None])[:, :, 0]
    # (I - K H) P (I - K H)^T: (I - K H) P = P - K (H P); then the same on the right.
    left = cov - gain @ cov[:, :4, :]
    joseph = left - left[:, :, :4] @ gain_t
    new_cov = joseph + gain @ R @ gain_t
    _symmetrise_(new_cov)
    return new_mean, new_cov
