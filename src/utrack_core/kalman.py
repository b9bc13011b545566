"""Pure, batched Kalman filter with a per-measurement noise R, and the motion models.

Nothing is stored on the filter: :func:`predict`, :func:`update` and :func:`project` map a
:class:`Gaussian` (batched over tracks) to a new one, for any ``F``, ``Q``, ``H``. Motion
models are small frozen objects that build ``F``, ``Q``, ``H`` and initial states;
trackers keep the Gaussians. The trackers' hot path uses the batched in-place steps of the
two motion models (:func:`predict_cv`, :func:`update_h` and the functions built on them:
``H = [I_4 0]`` and constant-velocity transitions as slices; the same numerics, inputs
trusted).

Numerics (float64 throughout): linear solves instead of inverses, the Joseph-form
covariance update, and symmetrisation after every step, so covariances stay symmetric
positive semi-definite.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from ._typing import BoolArray, FloatArray, IntArray
from ._validation import _as_float
from .boxes import _as_generic, _check_aspect_domain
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
    "predict_cv",
    "predict_sort",
    "predict_xyah",
    "predict_xyah_blocks",
    "project",
    "q_diag_xyah",
    "replay_sort",
    "update",
    "update_h",
    "update_rows",
    "update_rows_blocks",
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
    _check_aspect_domain(_as_generic(boxes, "boxes"), fmt, is_source=False, name="boxes")
    return _measurement_noise_trusted(boxes, covariances, fmt, mode)


#: Jacobian rows of the box centre, d(cx, cy) / d(x1, y1, x2, y2), over a zero 4x4.
_JAC_CENTRE = np.array([[0.5, 0.0, 0.5, 0.0], [0.0, 0.5, 0.0, 0.5], [0.0] * 4, [0.0] * 4])
_TINY = float(np.finfo(np.float64).tiny)


def _measurement_noise_trusted(
    boxes: FloatArray,
    covs: FloatArray,
    fmt: Literal["cxcyah", "cxcysr"],
    mode: Literal["jacobian", "released"],
) -> FloatArray:
    """:func:`detection_measurement_noise` of validated inputs (the one implementation).

    The Jacobian rows are written out (the centre rows are constant; the size rows follow
    the format) instead of :func:`~utrack_core.boxes.conversion_jacobian`'s general form;
    the trackers' NumPy kernel set uses this as is, and their numba twin is tested
    against it.
    """
    k = len(boxes)
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    J = np.empty((k, 4, 4))
    J[:] = _JAC_CENTRE  # rows cx, cy; the size rows are filled below
    # a = w / h (cxcyah row 2, cxcysr row 3): d/d(x1, y1, x2, y2) = (-1/h, w/h^2, 1/h, -w/h^2)
    aspect = 2 if fmt == "cxcyah" else 3
    inv_h, w_h2 = -1 / h, w / h**2
    J[:, aspect, 0], J[:, aspect, 1] = inv_h, w_h2
    J[:, aspect, 2], J[:, aspect, 3] = -inv_h, -w_h2
    if fmt == "cxcyah":  # h: (0, -1, 0, 1)
        J[:, 3] = (0.0, -1.0, 0.0, 1.0)
    else:  # s = w h: (-h, -w, h, w)
        J[:, 2, 0], J[:, 2, 1], J[:, 2, 2], J[:, 2, 3] = -h, -w, h, w
    if mode == "released":
        J[:, aspect, :] = 0.0
    R = J @ covs @ J.swapaxes(-1, -2)
    if mode == "released":
        R[:, aspect, aspect] = RELEASED_ASPECT_VARIANCE
        if fmt == "cxcyah":
            keep = R[:, 3, 3].copy()
            R[:, 3, :] = 0.0
            R[:, :, 3] = 0.0
            R[:, 3, 3] = keep
    # A detector may report a zero or singular covariance; a tiny relative floor keeps
    # H P H^T + R invertible (far below any real localisation error): |z| per coordinate,
    # but the box height for cx and cy, so that it is translation invariant (relative to
    # |cx| it would be a 10 px standard deviation at x = 1e7 px).
    scale = np.empty((k, 4))
    scale[:, 0] = scale[:, 1] = h
    if fmt == "cxcyah":
        scale[:, 2], scale[:, 3] = np.abs(w / h), np.abs(h)
    else:
        scale[:, 2], scale[:, 3] = np.abs(w * h), np.abs(w / h)
    R.reshape(k, 16)[:, ::5] += (MEASUREMENT_NOISE_RTOL * scale) ** 2 + _TINY
    out: FloatArray = 0.5 * (R + R.swapaxes(-1, -2))
    return out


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
        """Process noise Q (N, 8, 8) for states (N, 8): the diagonal :func:`q_diag_xyah`."""
        n = mean.shape[0]
        Q = np.zeros((n, 8, 8))
        Q.reshape(n, 64)[:, ::9] = q_diag_xyah(
            mean, self.std_weight_position, self.std_weight_velocity, self.aspect_std,
            self.aspect_velocity_std,
        )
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


# ----------------------------------------------------------------------------------------
# Batched in-place steps of the two motion models: the trackers' hot path.
#
# Both motion models (XYAHMotionModel for ByteTrack, SORTMotionModel for OC-SORT) are
# one-frame constant-velocity models whose measurement matrix is H = [I_4 0] and whose
# transition adds velocity k to position k for the first n_vel coordinates. The functions
# below exploit that structure: the batched products of predict() and update() become
# slices and small products, with the same numerics (float64, a linear solve for the gain,
# the Joseph-form update, symmetrisation after each step). They work in place on (K, d)
# means and (K, d, d) covariances and trust their inputs (the trackers build them; nothing
# is validated). tests/trackers/test_independent_references.py checks them against
# predict()/update() and hand-written products; the numba back-end's twins
# (utrack_core.trackers._numba._jit_kf) are tested against them.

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
    """ByteTrack's height-proportional process-noise variances: the diagonal of ``Q``.

    Inputs are trusted: nothing is validated (:func:`predict`, :func:`update` check theirs).

    Parameters
    ----------
    mean : ndarray of float64, shape (K, 8)
        ``[cx, cy, a, h, vcx, vcy, va, vh]`` states (pixels, unitless aspect, per frame).
    weight_position, weight_velocity : float
        Standard deviations per pixel of height (ByteTrack: 1/20, 1/160).
    aspect_std, aspect_velocity_std : float
        Constant standard deviations of ``a`` and ``va`` (ByteTrack: 1e-2, 1e-5).

    Returns
    -------
    ndarray of float64, shape (K, 8)
        Variances ``(w_p h)^2`` for ``cx, cy, h``, ``(w_v h)^2`` for their velocities, the
        aspect ones constant (pixels² and pixels² per frame²).
    """
    weights, offsets = _q_weights(weight_position, weight_velocity, aspect_std, aspect_velocity_std)
    # std = w_i * h (+ the constant aspect stds, where w_i = 0): same products as the
    # reference's w * h, and h * 0 + c == c exactly.
    std = mean[:, 3:4] * weights
    std += offsets
    out: FloatArray = std**2
    return out


@functools.lru_cache(maxsize=16)
def _q_weights(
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

    Inputs are trusted: nothing is validated (:func:`predict`, :func:`update` check theirs).
    """
    pos, vel = slice(0, n_vel), slice(4, 4 + n_vel)
    mean[:, pos] += mean[:, vel]
    cov[:, pos, :] += cov[:, vel, :]
    cov[:, :, pos] += cov[:, :, vel]
    d = cov.shape[-1]
    flat = cov.reshape(len(cov), d * d)
    flat[:, :: d + 1] += q_diag
    _symmetrise_(cov)


def _solve_spd4(S: FloatArray, B: FloatArray) -> FloatArray:
    """Solve ``S X = B`` (K, 4, m) for SPD 4x4 blocks `S` (K, 4, 4).

    A division when every ``S`` is diagonal (the baselines: diagonal ``R`` and block-diagonal
    state covariances), else a batched LU solve (``numpy.linalg.solve``).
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

    Inputs are trusted: nothing is validated (:func:`predict`, :func:`update` check theirs).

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
    gain_t = _solve_spd4(S, cov[:, :4, :])  # (K, 4, d) = S^-1 H P = (P H^T S^-1)^T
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


def _predict_masked(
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

    Parameters
    ----------
    mean : ndarray of float64, shape (K, 8)
        ``[cx, cy, a, h, vcx, vcy, va, vh]`` states, updated in place.
    cov : ndarray of float64, shape (K, 8, 8)
        Their covariances, updated in place.
    weight_position, weight_velocity, aspect_std, aspect_velocity_std : float
        The process noise of :func:`q_diag_xyah`.
    gap : int
        Frames to predict (>= 1); each frame recomputes ``Q`` from the current state.
    mask : ndarray of bool, shape (K,), or None
        Rows to predict; the others are left as they are.

    Notes
    -----
    Each frame is :func:`q_diag_xyah` then :func:`predict_cv` with ``n_vel = 4``: the
    same numbers as :meth:`XYAHMotionModel.predict`. Inputs are trusted (not validated).
    """
    args = (weight_position, weight_velocity, aspect_std, aspect_velocity_std)

    def step(m: FloatArray, c: FloatArray) -> None:
        predict_cv(m, c, 4, q_diag_xyah(m, *args))

    _predict_masked(mean, cov, gap, mask, step)


def predict_sort(mean: FloatArray, cov: FloatArray, q_diag: FloatArray, gap: int) -> None:
    """OC-SORT's prediction of every row, `gap` frames, in place.

    Parameters
    ----------
    mean : ndarray of float64, shape (K, 7)
        ``[cx, cy, s, r, vcx, vcy, vs]`` states (pixels, pixels² area, unitless ratio).
    cov : ndarray of float64, shape (K, 7, 7)
        Their covariances.
    q_diag : ndarray of float64, shape (7,)
        Diagonal of the constant process noise (SORT's ``Q``).
    gap : int
        Frames to predict (>= 1).

    Notes
    -----
    Each frame first zeroes the area velocity where it would make the area non-positive
    (the reference's clamp), then applies :func:`predict_cv` with ``n_vel = 3``. Inputs are
    trusted (not validated).
    """
    for _ in range(gap):
        mean[(mean[:, 6] + mean[:, 2]) <= 0, 6] = 0.0
        predict_cv(mean, cov, 3, q_diag)


def update_rows(
    mean: FloatArray, cov: FloatArray, rows: IntArray, z: FloatArray, R: FloatArray
) -> None:
    """:func:`update_h` of some rows, in place.

    Inputs are trusted: nothing is validated (:func:`predict`, :func:`update` check theirs).

    Parameters
    ----------
    mean, cov : ndarray of float64, shapes (T, d) and (T, d, d)
        States and covariances; the rows `rows` are replaced by their posteriors.
    rows : ndarray of int64, shape (K,)
        Distinct row indices.
    z : ndarray of float64, shape (K, 4)
        Their measurements (the first four state coordinates).
    R : ndarray of float64, shape (K, 4, 4)
        Their measurement noises.
    """
    m, c = update_h(mean.take(rows, 0), cov.take(rows, 0), z, R)
    mean[rows] = m
    cov[rows] = c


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

    Inputs are trusted: nothing is validated (:func:`predict`, :func:`update` check theirs).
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


# Block-structured covariances (ByteTrack with diagonal noise: fixed, NSA or "scaled" R).
# P0, Q and R are diagonal, F = [[I, I], [0, I]] and H = [I 0], so the 8x8 covariance stays
# four independent symmetric 2x2 blocks (P[k, k], P[k, 4 + k], P[4 + k, 4 + k]; all else
# +0.0) and S is diagonal. The two functions below do predict_xyah's and update_rows' steps
# on those 16 entries alone, as (16, K) contiguous rows (about 10 % of NumPy ByteTrack's
# time at N = 50, docs/speed.md), with the same bits (tests/trackers/test_fastkf_block.py):
# each entry is the one nonzero product of the dense step, same operands, same order.
# Valid only while the structure holds (_backend.kernels(block_cov=True)); covariances must
# be C-contiguous (K, 8, 8), else ValueError.

#: Flat indices into a (8, 8) covariance of the block entries, in (2, 2, 4) order:
#: ``[row is velocity, column is velocity, k]`` -> ``P[4 * bi + k, 4 * bj + k]``.
_BLOCK_INDEX = (
    32 * np.arange(2)[:, None, None] + 4 * np.arange(2)[None, :, None] + 9 * np.arange(4)
).reshape(16)


def _flat(cov: FloatArray) -> FloatArray:
    """`cov` (K, 8, 8) as a (K, 64) view (writes go through); ValueError if not C-contiguous."""
    if not cov.flags.c_contiguous:
        raise ValueError("the block Kalman kernels need C-contiguous (K, 8, 8) covariances")
    return cov.reshape(len(cov), 64)


def _predict_all(mean: FloatArray, cov: FloatArray, q_args: tuple[float, float, float, float]
                 ) -> None:
    """One frame of :func:`predict_cv` with ByteTrack's Q, every row, in place.

    The reference adds the velocity rows onto the position rows, then the velocity
    columns onto the position columns, then Q on the diagonal: ``P_pp <- ((P_pp + P_vp)
    + (P_pv + P_vv)) + q_p``, ``P_pv = P_vp <- P_pv + P_vv``, ``P_vv <- P_vv + q_v``
    (``P_vp == P_pv`` bit for bit: every step leaves P exactly symmetric).
    """
    # q_diag_xyah(mean).T built as (8, T) rows (contiguous): the same products, from the
    # state before the step as the reference
    weights, offsets = _q_weights(*q_args)
    q = weights[:, None] * mean[:, 3]
    q += offsets[:, None]
    np.square(q, out=q)
    mean[:, :4] += mean[:, 4:]
    flat = _flat(cov)
    b = flat.T[_BLOCK_INDEX]  # (16, T): one row per block entry, contiguous
    pp, pv, vp, vv = b[0:4], b[4:8], b[8:12], b[12:16]
    np.add(pv, vv, out=vp)  # the new cross term
    pp += pv
    pp += vp
    pp += q[:4]
    vv += q[4:]
    pv[...] = vp
    flat.T[_BLOCK_INDEX] = b


def predict_xyah_blocks(
    mean: FloatArray,
    cov: FloatArray,
    weight_position: float,
    weight_velocity: float,
    aspect_std: float,
    aspect_velocity_std: float,
    gap: int,
    mask: BoolArray | None,
) -> None:
    """:func:`predict_xyah` of block-structured covariances (same bits, in place).

    Inputs are trusted: nothing is validated (:func:`predict`, :func:`update` check theirs).
    """
    args = (weight_position, weight_velocity, aspect_std, aspect_velocity_std)
    _predict_masked(mean, cov, gap, mask, lambda m, c: _predict_all(m, c, args))


def update_rows_blocks(
    mean: FloatArray, cov: FloatArray, rows: IntArray, z: FloatArray, R: FloatArray
) -> None:
    """:func:`update_rows` of block-structured covariances and diagonal `R` (same bits).

    `R` is (K, 4, 4), or its diagonals as a (4, K) array (what ByteTrack builds). With
    ``b[bi, bj]`` the (4, K) entries ``P[4 bi + k, 4 bj + k]`` (``b[0]`` is ``H P``) and
    ``r`` the diagonal of `R`: ``g = b[0] / (b_pp + r)``, then the Joseph form entry by
    entry. Inputs are trusted: nothing is validated (:func:`predict`, :func:`update` check
    theirs).
    """
    k = len(rows)
    if k == 0:
        return
    flat = _flat(cov).reshape(-1)
    idx = rows * 64
    idx = idx + _BLOCK_INDEX[:, None]  # (16, K): flat positions of the block entries
    b = flat.take(idx).reshape(2, 2, 4, k)  # [row block, column block, coordinate, row]
    hp = b[0]
    r = R if R.ndim == 2 else R.reshape(k, 16)[:, ::5].T  # (4, K)
    g = hp / (hp[0] + r)  # the reference's S^-1 H P for a diagonal S
    # The states as (8, K) rows, like the blocks (ndarray.take: faster than fancy indexing;
    # z.T is contiguous when z comes from det_xyah, which builds it per coordinate).
    m = mean.T.take(rows, 1)
    innovation = z.T - m[:4]
    m += (g * innovation).reshape(8, k)
    left = g[:, None] * hp[None]  # P - K H P: b[bi] - g_bi (H P), both row blocks at once
    np.subtract(b, left, out=left)
    new = left - left[:, 0:1] * g[None]  # (I - K H) P (I - K H)^T
    gr = g * r
    new += gr[:, None] * g[None]  # + (K R) K^T
    cross = new[0, 1]  # symmetrised; (x + x) / 2 == x on the diagonal blocks
    cross += new[1, 0]
    cross *= 0.5
    new[1, 0] = cross
    mean[rows] = m.T
    flat[idx] = new.reshape(16, k)
