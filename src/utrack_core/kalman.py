"""Pure, batched Kalman filter with a per-measurement noise R, and the motion models.

Nothing is stored on the filter: every function maps a :class:`Gaussian` (batched over
tracks) to a new one. Motion models are small frozen objects that build ``F``, ``Q``,
``H`` and initial states; trackers keep the Gaussians.

Numerics (float64 throughout): linear solves instead of inverses, the Joseph-form
covariance update, and symmetrisation after every step, so covariances stay symmetric
positive semi-definite.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from ._typing import FloatArray
from .boxes import conversion_jacobian
from .errors import UtrackError

__all__ = [
    "RELEASED_ASPECT_VARIANCE",
    "Gaussian",
    "MeasurementNoise",
    "SORTMotionModel",
    "XYAHMotionModel",
    "detection_measurement_noise",
    "mahalanobis_sq",
    "predict",
    "project",
    "update",
]

MeasurementNoise = Literal["fixed", "jacobian", "released"]

#: Aspect-ratio measurement variance written by the authors' released code (SPEC section 5).
RELEASED_ASPECT_VARIANCE = 0.1


@dataclass(frozen=True, slots=True)
class Gaussian:
    """A batch of Gaussian states.

    Attributes
    ----------
    mean : ndarray of float64, shape (..., d)
    cov : ndarray of float64, shape (..., d, d)
    """

    mean: FloatArray
    cov: FloatArray

    def __len__(self) -> int:
        return int(self.mean.shape[0])

    def __getitem__(self, index: int | slice | npt.NDArray[np.int64] | npt.NDArray[np.bool_]) -> Gaussian:
        return Gaussian(self.mean[index], self.cov[index])


def _sym(c: FloatArray) -> FloatArray:
    return 0.5 * (c + c.swapaxes(-1, -2))


def predict(state: Gaussian, F: FloatArray, Q: FloatArray) -> Gaussian:
    """Time update ``x' = F x``, ``P' = F P F^T + Q``.

    Parameters
    ----------
    state : Gaussian
        Means (..., d) and covariances (..., d, d).
    F : ndarray of float64, shape (d, d) or (..., d, d)
        Transition matrix.
    Q : ndarray of float64, shape (d, d) or (..., d, d)
        Process noise.

    Returns
    -------
    Gaussian
        The prior.
    """
    mean = np.einsum("...ij,...j->...i", F, state.mean)
    cov = F @ state.cov @ np.swapaxes(F, -1, -2) + Q
    return Gaussian(mean, _sym(cov))


def project(state: Gaussian, H: FloatArray, R: FloatArray | None = None) -> Gaussian:
    """Map a state into measurement space: ``(H x, H P H^T + R)``.

    Parameters
    ----------
    state : Gaussian
        Means (..., d) and covariances (..., d, d).
    H : ndarray of float64, shape (m, d)
        Measurement matrix.
    R : ndarray of float64, shape (m, m) or (..., m, m), optional
        Measurement noise; omitted gives the distribution of ``H x`` alone.

    Returns
    -------
    Gaussian
        Means (..., m) and covariances (..., m, m).
    """
    mean = state.mean @ H.T
    cov = H @ state.cov @ H.T
    if R is not None:
        cov = cov + R
    return Gaussian(mean, _sym(cov))


def update(state: Gaussian, z: FloatArray, R: FloatArray, H: FloatArray) -> Gaussian:
    """Measurement update with a per-measurement noise (Joseph form).

    Parameters
    ----------
    state : Gaussian
        Priors, means (..., d) and covariances (..., d, d).
    z : ndarray of float64, shape (..., m)
        Measurements, one per state.
    R : ndarray of float64, shape (..., m, m) or (m, m)
        Measurement noise of each measurement (symmetric positive definite together with
        ``H P H^T``).
    H : ndarray of float64, shape (m, d)
        Measurement matrix.

    Returns
    -------
    Gaussian
        Posteriors. ``K = P H^T S^-1`` is obtained by solving with ``S = H P H^T + R``;
        ``P' = (I - K H) P (I - K H)^T + K R K^T``.
    """
    P = state.cov
    PHt = P @ H.T  # (..., d, m)
    S = _sym(H @ PHt + R)
    K = np.linalg.solve(S, PHt.swapaxes(-1, -2)).swapaxes(-1, -2)  # (..., d, m)
    innovation = z - state.mean @ H.T
    mean = state.mean + np.einsum("...ij,...j->...i", K, innovation)
    I_KH = np.eye(P.shape[-1]) - K @ H
    cov = I_KH @ P @ I_KH.swapaxes(-1, -2) + K @ R @ K.swapaxes(-1, -2)
    return Gaussian(mean, _sym(cov))


def mahalanobis_sq(
    projected: Gaussian, z: npt.ArrayLike, R: npt.ArrayLike | None = None
) -> FloatArray:
    """Squared Mahalanobis distances between projected tracks and measurements.

    Parameters
    ----------
    projected : Gaussian
        Track distributions in measurement space: means (T, m), covariances (T, m, m)
        (``H P H^T``, or with a fixed ``R`` already added by :func:`project`).
    z : array_like, shape (D, m)
        Measurements.
    R : array_like, shape (D, m, m), optional
        Per-measurement noise (e.g. the detector covariance mapped to the measurement
        space). When given, pair ``(t, d)`` uses ``S = cov_t + R_d``.

    Returns
    -------
    ndarray of float64, shape (T, D)
        ``(z_d - mu_t)^T S^-1 (z_d - mu_t)``, chi-square distributed with m degrees of
        freedom under the model.
    """
    mu, cov = projected.mean, projected.cov
    zz = np.asarray(z, dtype=np.float64)
    if zz.ndim != 2 or (len(mu) and zz.shape[1] != mu.shape[1]):
        raise UtrackError(f"z must have shape (D, {mu.shape[-1]}), got {zz.shape}")
    T, D = mu.shape[0], zz.shape[0]
    if T == 0 or D == 0:
        return np.zeros((T, D))
    diff = zz[None, :, :] - mu[:, None, :]  # (T, D, m)
    if R is None:
        L = np.linalg.cholesky(cov)  # (T, m, m)
        # Solve L y = diff for all detections of a track at once.
        y = np.linalg.solve(L, diff.swapaxes(1, 2))  # (T, m, D)
        return np.einsum("tmd,tmd->td", y, y)
    RR = np.asarray(R, dtype=np.float64)
    if RR.shape != (D, zz.shape[1], zz.shape[1]):
        raise UtrackError(f"R must have shape ({D}, {zz.shape[1]}, {zz.shape[1]}), got {RR.shape}")
    S = cov[:, None, :, :] + RR[None, :, :, :]
    sol = np.linalg.solve(S, diff[..., None])[..., 0]
    return np.einsum("tdm,tdm->td", diff, sol)


def detection_measurement_noise(
    boxes: FloatArray,
    covariances: FloatArray,
    *,
    fmt: Literal["cxcyah", "cxcysr"] = "cxcyah",
    mode: Literal["jacobian", "released"] = "jacobian",
) -> FloatArray:
    """Map detector box covariances (xyxy) to a Kalman measurement noise R (SPEC section 5).

    Parameters
    ----------
    boxes : ndarray of float64, shape (N, 4)
        Detection means, xyxy pixels, positive height.
    covariances : ndarray of float64, shape (N, 4, 4)
        Detection covariances over ``(x1, y1, x2, y2)``, pixels squared.
    fmt : {"cxcyah", "cxcysr"}, keyword-only
        The filter's measurement space (ByteTrack's ``[cx, cy, a, h]`` or SORT/OC-SORT's
        ``[cx, cy, s, r]``).
    mode : {"jacobian", "released"}, keyword-only
        ``"jacobian"``: ``R = J S J^T`` with the exact Jacobian of the conversion at the
        mean (PSD by construction). ``"released"``: the authors' variant for ``cxcyah`` —
        the aspect row of ``J`` zeroed, then ``R_aa = 0.1`` and the cross-covariances of
        ``h`` zeroed. For ``cxcysr`` the same rule zeroes the ``r`` row and sets
        ``R_rr = 0.1``.

    Returns
    -------
    ndarray of float64, shape (N, 4, 4)
        Symmetric PSD measurement noise in the filter's measurement units.
    """
    J = conversion_jacobian(boxes, "xyxy", fmt)
    aspect = 2 if fmt == "cxcyah" else 3
    if mode == "released":
        J = J.copy()
        J[:, aspect, :] = 0.0
    R = J @ covariances @ J.swapaxes(-1, -2)
    if mode == "released":
        R[:, aspect, aspect] = RELEASED_ASPECT_VARIANCE
        if fmt == "cxcyah":
            h = 3
            keep = R[:, h, h].copy()
            R[:, h, :] = 0.0
            R[:, :, h] = 0.0
            R[:, h, h] = keep
    return _sym(R)


@dataclass(frozen=True, slots=True, kw_only=True)
class XYAHMotionModel:
    """Constant-velocity model over ``[cx, cy, a, h, vcx, vcy, va, vh]`` (DeepSORT, ByteTrack).

    Noise is proportional to the box height ``h``, as in ifzhang/ByteTrack
    ``yolox/tracker/kalman_filter.py`` (MIT) and DeepSORT; ``dt = 1`` frame.

    Parameters
    ----------
    std_weight_position : float
        ``_std_weight_position = 1 / 20``.
    std_weight_velocity : float
        ``_std_weight_velocity = 1 / 160``.
    aspect_std : float
        Process-noise std of the aspect ratio (literal ``1e-2``).
    aspect_velocity_std : float
        Process-noise std of the aspect velocity (literal ``1e-5``).
    measurement_aspect_std : float
        Fixed measurement-noise std of the aspect ratio (literal ``1e-1``).
    """

    std_weight_position: float = 1.0 / 20
    std_weight_velocity: float = 1.0 / 160
    aspect_std: float = 1e-2
    aspect_velocity_std: float = 1e-5
    measurement_aspect_std: float = 1e-1

    ndim = 4

    @property
    def H(self) -> FloatArray:
        """Measurement matrix (4, 8)."""
        return np.eye(4, 8)

    def transition(self, dt: float = 1.0) -> FloatArray:
        """Transition matrix (8, 8) over `dt` frames."""
        F = np.eye(8)
        F[range(4), range(4, 8)] = dt
        return F

    def initiate(self, z: FloatArray, R: FloatArray | None = None) -> Gaussian:
        """Initial states from measurements ``z`` (N, 4) ``[cx, cy, a, h]``.

        Without `R` the covariance is ByteTrack's (position std ``2 * w_p * h``, velocity
        std ``10 * w_v * h``, aspect literals); with a per-detection `R` (N, 4, 4) the
        position block is `R` (SPEC section 5) and the velocity prior is unchanged.
        """
        n = z.shape[0]
        h = z[:, 3]
        wp, wv = self.std_weight_position, self.std_weight_velocity
        std = np.stack(
            [
                2 * wp * h, 2 * wp * h, np.full(n, self.aspect_std), 2 * wp * h,
                10 * wv * h, 10 * wv * h, np.full(n, self.aspect_velocity_std), 10 * wv * h,
            ],
            axis=1,
        )
        cov = np.zeros((n, 8, 8))
        idx = np.arange(8)
        cov[:, idx, idx] = std**2
        if R is not None:
            cov[:, :4, :4] = R
        mean = np.zeros((n, 8))
        mean[:, :4] = z
        return Gaussian(mean, cov)

    def process_noise(self, mean: FloatArray) -> FloatArray:
        """Process noise Q (N, 8, 8) for states (N, 8) (height-proportional)."""
        n = mean.shape[0]
        h = mean[:, 3]
        wp, wv = self.std_weight_position, self.std_weight_velocity
        std = np.stack(
            [
                wp * h, wp * h, np.full(n, self.aspect_std), wp * h,
                wv * h, wv * h, np.full(n, self.aspect_velocity_std), wv * h,
            ],
            axis=1,
        )
        Q = np.zeros((n, 8, 8))
        idx = np.arange(8)
        Q[:, idx, idx] = std**2
        return Q

    def fixed_measurement_noise(self, mean: FloatArray) -> FloatArray:
        """ByteTrack's measurement noise R (N, 4, 4) for states (N, 8)."""
        n = mean.shape[0]
        h = mean[:, 3]
        wp = self.std_weight_position
        std = np.stack([wp * h, wp * h, np.full(n, self.measurement_aspect_std), wp * h], axis=1)
        R = np.zeros((n, 4, 4))
        idx = np.arange(4)
        R[:, idx, idx] = std**2
        return R

    def predict(self, state: Gaussian, dt: float = 1.0) -> Gaussian:
        """Predict states `dt` frames ahead (Q scaled per frame as the reference: one step)."""
        if dt == 1.0:
            return predict(state, self.transition(1.0), self.process_noise(state.mean))
        # Multi-frame gaps: apply the one-frame model repeatedly so Q accumulates.
        out = state
        for _ in range(int(dt)):
            out = predict(out, self.transition(1.0), self.process_noise(out.mean))
        return out

    def update(self, state: Gaussian, z: FloatArray, R: FloatArray) -> Gaussian:
        """Measurement update with per-measurement noise R (N, 4, 4)."""
        return update(state, z, R, self.H)


@dataclass(frozen=True, slots=True, kw_only=True)
class SORTMotionModel:
    """Constant-velocity model over ``[cx, cy, s, r, vcx, vcy, vs]`` (SORT, OC-SORT).

    Values follow noahcao/OC_SORT ``trackers/ocsort_tracker/ocsort.py`` (MIT), which
    inherits them from SORT: ``R = diag(1, 1, 10, 10)``, ``P0 = 10 * diag(1, 1, 1, 1,
    1000, 1000, 1000)``, ``Q = diag(1, 1, 1, 1, 0.01, 0.01, 1e-4)``.
    """

    measurement_noise_diag: tuple[float, float, float, float] = (1.0, 1.0, 10.0, 10.0)
    initial_cov_diag: tuple[float, ...] = (10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4)
    process_noise_diag: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1e-2, 1e-2, 1e-4)

    ndim = 4

    @property
    def H(self) -> FloatArray:
        """Measurement matrix (4, 7)."""
        return np.eye(4, 7)

    @property
    def F(self) -> FloatArray:
        """Transition matrix (7, 7): ``cx, cy, s`` move with their velocities."""
        F = np.eye(7)
        F[0, 4] = F[1, 5] = F[2, 6] = 1.0
        return F

    @property
    def Q(self) -> FloatArray:
        """Process noise (7, 7)."""
        return np.diag(np.asarray(self.process_noise_diag))

    @property
    def R(self) -> FloatArray:
        """Fixed measurement noise (4, 4)."""
        return np.diag(np.asarray(self.measurement_noise_diag))

    def initiate(self, z: FloatArray, R: FloatArray | None = None) -> Gaussian:
        """Initial states from measurements ``z`` (N, 4) ``[cx, cy, s, r]``.

        With a per-detection `R` (N, 4, 4) the position block of ``P0`` is `R`.
        """
        n = z.shape[0]
        mean = np.zeros((n, 7))
        mean[:, :4] = z
        cov = np.broadcast_to(np.diag(np.asarray(self.initial_cov_diag)), (n, 7, 7)).copy()
        if R is not None:
            cov[:, :4, :4] = R
        return Gaussian(mean, cov)

    def predict(self, state: Gaussian) -> Gaussian:
        """One-frame prediction (the reference's non-negative-area clamp is the tracker's job)."""
        return predict(state, self.F, self.Q)

    def update(self, state: Gaussian, z: FloatArray, R: FloatArray) -> Gaussian:
        """Measurement update with per-measurement noise R (N, 4, 4)."""
        return update(state, z, R, self.H)
