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
from ._validation import _as_float
from .boxes import _from_xyxy, conversion_jacobian
from .errors import UtrackError

__all__ = [
    "MEASUREMENT_NOISE_RTOL",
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

#: Measurement noise R: the baseline's fixed scheme, the detection covariance through the
#: Jacobian (paper), or the authors' released variant.
MeasurementNoise = Literal["fixed", "jacobian", "released"]

#: Aspect-ratio measurement variance written by the authors' released code (SPEC section 5).
RELEASED_ASPECT_VARIANCE = 0.1
#: Relative floor added to the diagonal of a detector-derived R (see
#: :func:`detection_measurement_noise`): standard deviations of ``1e-6`` times the box height
#: for ``cx, cy`` (and ``h``), and ``1e-6 |z_i|`` for ``a``, ``s`` and ``r``.
MEASUREMENT_NOISE_RTOL = 1e-6


@dataclass(frozen=True, slots=True)
class Gaussian:
    """A batch of Gaussian states.

    Attributes
    ----------
    mean : ndarray of float64, shape (..., d)
        Means, in the units of the state (pixels, pixels per frame, ...).
    cov : ndarray of float64, shape (..., d, d)
        Covariances, symmetric positive semi-definite, in squared state units.

    Raises
    ------
    UtrackError
        If the shapes do not match (``cov.shape != mean.shape + (d,)``).

    Examples
    --------
    >>> g = Gaussian(np.zeros((3, 8)), np.broadcast_to(np.eye(8), (3, 8, 8)))
    >>> len(g), g[1:].mean.shape
    (3, (2, 8))
    """

    mean: FloatArray
    cov: FloatArray

    def __post_init__(self) -> None:
        mean, cov = self.mean, self.cov
        if (
            mean.ndim < 1
            or cov.ndim != mean.ndim + 1
            or cov.shape[:-1] != mean.shape
            or cov.shape[-1] != mean.shape[-1]
        ):
            raise UtrackError(
                f"Gaussian needs mean (..., d) and cov (..., d, d), got {mean.shape} and "
                f"{cov.shape}"
            )

    def __len__(self) -> int:
        return int(self.mean.shape[0])

    def __getitem__(
        self, index: int | slice | npt.NDArray[np.int64] | npt.NDArray[np.bool_]
    ) -> Gaussian:
        """Select states along the leading batch dimension."""
        return Gaussian(self.mean[index], self.cov[index])


def _sym(c: FloatArray) -> FloatArray:
    return 0.5 * (c + c.swapaxes(-1, -2))


def _check_matrix(name: str, mat: FloatArray, rows: int, cols: int) -> None:
    if mat.ndim < 2 or mat.shape[-2:] != (rows, cols):
        raise UtrackError(f"{name} must have shape (..., {rows}, {cols}), got {mat.shape}")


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
        The prior, symmetrised.

    Raises
    ------
    UtrackError
        If `F` or `Q` is not (..., d, d).

    Examples
    --------
    >>> F = np.array([[1., 1.], [0., 1.]])              # position += velocity
    >>> g = predict(Gaussian(np.array([[0., 2.]]), np.eye(2)[None]), F, 0.5 * np.eye(2))
    >>> g.mean.tolist(), g.cov[0].tolist()              # F P F^T + Q
    ([[2.0, 2.0]], [[2.5, 1.0], [1.0, 1.5]])
    """
    d = state.mean.shape[-1]
    _check_matrix("F", F, d, d)
    _check_matrix("Q", Q, d, d)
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

    Raises
    ------
    UtrackError
        If `H` is not (m, d) or `R` is not (..., m, m).

    Examples
    --------
    >>> g = Gaussian(np.array([[1., 2.]]), np.diag([4., 9.])[None])
    >>> p = project(g, np.array([[1., 1.]]), np.array([[1.]]))   # x + v, var 4 + 9 + 1
    >>> p.mean.tolist(), p.cov.tolist()
    ([[3.0]], [[[14.0]]])
    """
    if H.ndim != 2 or H.shape[1] != state.mean.shape[-1]:
        raise UtrackError(f"H must have shape (m, {state.mean.shape[-1]}), got {H.shape}")
    if R is not None:
        _check_matrix("R", R, H.shape[0], H.shape[0])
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
        ``P' = (I - K H) P (I - K H)^T + K R K^T`` (Joseph form, symmetrised).

    Raises
    ------
    UtrackError
        On a shape mismatch, or NaN/inf in `z` or `R`.

    Notes
    -----
    The Joseph form keeps ``P'`` symmetric PSD for any gain and equals filterpy's
    ``KalmanFilter.update(z, R=R)``, against which it is tested to 1e-9.

    Examples
    --------
    Equal prior and measurement variances average the two:

    >>> g = update(Gaussian(np.array([[0.]]), np.array([[[1.]]])), np.array([[2.]]),
    ...            np.array([[[1.]]]), np.eye(1))
    >>> g.mean.tolist(), g.cov.tolist()
    ([[1.0]], [[[0.5]]])
    """
    d = state.mean.shape[-1]
    if H.ndim != 2 or H.shape[1] != d:
        raise UtrackError(f"H must have shape (m, {d}), got {H.shape}")
    m = H.shape[0]
    z = np.asarray(z, dtype=np.float64)
    R = np.asarray(R, dtype=np.float64)
    z_shape = (*state.mean.shape[:-1], m)
    if z.shape != z_shape:
        raise UtrackError(f"z must have shape {z_shape}, got {z.shape}")
    _check_matrix("R", R, m, m)
    if not (np.isfinite(z).all() and np.isfinite(R).all()):
        raise UtrackError("z and R must be finite (NaN or inf found)")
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
        freedom under the model (compare with ``costs.CHI2_4DOF_95`` for m = 4).

    Raises
    ------
    UtrackError
        On a shape mismatch, NaN/inf in `z` or `R`, or an ``S`` that is not positive
        definite.

    Examples
    --------
    >>> g = Gaussian(np.zeros((1, 2)), np.diag([4., 1.])[None])
    >>> mahalanobis_sq(g, [[2., 0.], [0., 3.]])    # 2^2 / 4 and 3^2 / 1
    array([[1., 9.]])
    """
    mu, cov = projected.mean, projected.cov
    if mu.ndim != 2:
        raise UtrackError(f"projected must be batched over tracks: mean (T, m), got {mu.shape}")
    m = mu.shape[1]
    zz = _as_float(z, "z")
    if zz.ndim != 2 or zz.shape[1] != m:
        raise UtrackError(f"z must have shape (D, {m}), got {zz.shape}")
    if not np.isfinite(zz).all():
        raise UtrackError("z contains NaN or inf")
    T, D = mu.shape[0], zz.shape[0]
    RR = None
    if R is not None:
        RR = _as_float(R, "R")
        if RR.shape != (D, m, m):
            raise UtrackError(f"R must have shape ({D}, {m}, {m}), got {RR.shape}")
        if not np.isfinite(RR).all():
            raise UtrackError("R contains NaN or inf")
    if T == 0 or D == 0:
        return np.zeros((T, D))
    diff = zz[None, :, :] - mu[:, None, :]  # (T, D, m)
    try:
        if RR is None:
            L = np.linalg.cholesky(cov)  # (T, m, m)
            # Solve L y = diff for all detections of a track at once.
            y = np.linalg.solve(L, diff.swapaxes(1, 2))  # (T, m, D)
            d2: FloatArray = np.einsum("tmd,tmd->td", y, y)
            return d2
        S = cov[:, None, :, :] + RR[None, :, :, :]
        sol = np.linalg.solve(S, diff[..., None])[..., 0]
    except np.linalg.LinAlgError as exc:
        raise UtrackError(
            f"mahalanobis_sq needs positive definite innovation covariances S ({exc}); "
            "pass R or add measurement noise to the projection"
        ) from None
    d2_r: FloatArray = np.einsum("tdm,tdm->td", diff, sol)
    return d2_r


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
        Symmetric PSD measurement noise in the filter's measurement units (pixels² for
        ``cx, cy, h``; ``a`` and ``r`` are unitless, ``s`` is pixels²).

    Raises
    ------
    UtrackError
        On an unknown `fmt` or `mode` (``"fixed"`` has no detector term: use the motion
        model's ``fixed_measurement_noise``), mismatched shapes, or a box of zero height.

    Notes
    -----
    First-order (delta-method) propagation; tested against Monte Carlo with small noise.
    A floor is added to the diagonal so that a zero or singular detector covariance still
    gives an invertible innovation covariance: standard deviations of
    ``MEASUREMENT_NOISE_RTOL`` (1e-6) times the box height for ``cx``, ``cy`` and ``h``, and
    times ``|a|``, ``|s|``, ``|r|`` for the other coordinates (8e-5 px for an 80 px box).

    Examples
    --------
    ``h = y2 - y1``, so ``var(h) = var(y1) + var(y2) = 2``; ``cy = (y1 + y2) / 2`` gives
    ``var(cy) = 0.5`` and ``cov(cy, h) = (var(y2) - var(y1)) / 2 = 0``:

    >>> R = detection_measurement_noise(np.array([[0., 0., 10., 20.]]), np.eye(4)[None])
    >>> np.round([R[0, 1, 1], R[0, 3, 3], R[0, 1, 3]], 9).tolist()    # up to the floor
    [0.5, 2.0, 0.0]
    """
    if fmt not in ("cxcyah", "cxcysr"):
        raise UtrackError(f"fmt must be 'cxcyah' or 'cxcysr', got {fmt!r}")
    if mode not in ("jacobian", "released"):
        raise UtrackError(
            f"mode must be 'jacobian' or 'released', got {mode!r} (the 'fixed' noise comes "
            "from the motion model's fixed_measurement_noise)"
        )
    boxes = _as_float(boxes, "boxes")
    covariances = _as_float(covariances, "covariances")
    if boxes.ndim != 2 or boxes.shape[1] != 4 or covariances.shape != (len(boxes), 4, 4):
        raise UtrackError(
            f"need boxes (N, 4) and covariances (N, 4, 4), got {boxes.shape} and "
            f"{covariances.shape}"
        )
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
    # A detector may report a zero or singular covariance; a tiny relative floor keeps
    # H P H^T + R invertible (it is far below any real localisation error). The centre's
    # floor scales with the box height, not with |cx|, so that it is translation invariant
    # (relative to |cx| it would be a 10 px standard deviation at x = 1e7 px).
    z = _from_xyxy(boxes, fmt)
    scale = np.abs(z)
    scale[:, :2] = (boxes[:, 3] - boxes[:, 1])[:, None]
    idx = np.arange(4)
    R[:, idx, idx] += (MEASUREMENT_NOISE_RTOL * scale) ** 2 + np.finfo(np.float64).tiny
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
        """Build initial states from measurements.

        Parameters
        ----------
        z : ndarray of float64, shape (N, 4)
            ``[cx, cy, a, h]`` (pixels, unitless aspect ``w / h``, pixels).
        R : ndarray of float64, shape (N, 4, 4), optional
            Per-detection measurement noise. Without it the covariance is ByteTrack's
            (position std ``2 * w_p * h``, velocity std ``10 * w_v * h``, aspect
            literals); with it the position block is `R` (SPEC section 5) and the
            velocity prior is unchanged.

        Returns
        -------
        Gaussian
            Means (N, 8) with zero velocity and covariances (N, 8, 8).
        """
        n = z.shape[0]
        h = z[:, 3]
        wp, wv = self.std_weight_position, self.std_weight_velocity
        var = np.empty((n, 8))  # the stds, squared in place below
        var[:, 0] = var[:, 1] = var[:, 3] = 2 * wp * h
        var[:, 4] = var[:, 5] = var[:, 7] = 10 * wv * h
        var[:, 2] = self.aspect_std
        var[:, 6] = self.aspect_velocity_std
        np.square(var, out=var)
        cov = np.zeros((n, 8, 8))
        cov.reshape(n, 64)[:, ::9] = var  # the diagonal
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
        """Predict states `dt` frames ahead.

        Parameters
        ----------
        state : Gaussian
            Means (N, 8) and covariances (N, 8, 8).
        dt : float
            A whole number of frames >= 1. A gap of k frames applies the one-frame model
            k times, so ``Q`` (recomputed from the predicted height) accumulates.

        Returns
        -------
        Gaussian
            The priors.

        Raises
        ------
        UtrackError
            If `dt` is not a whole number >= 1.
        """
        if not (np.isfinite(dt) and dt >= 1 and float(dt).is_integer()):
            raise UtrackError(f"dt must be a whole number of frames >= 1, got {dt!r}")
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
        """Build initial states from measurements.

        Parameters
        ----------
        z : ndarray of float64, shape (N, 4)
            ``[cx, cy, s, r]`` (pixels, pixels², unitless ``w / h``).
        R : ndarray of float64, shape (N, 4, 4), optional
            Per-detection measurement noise; when given it replaces the position block of
            ``P0``.

        Returns
        -------
        Gaussian
            Means (N, 7) with zero velocity and covariances (N, 7, 7).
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
