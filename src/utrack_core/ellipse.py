"""Confidence ellipses of box corners, the ellipse filter, relaxed boxes and entropy.

SPEC sections 1-4. A box Gaussian has mean ``[x1, y1, x2, y2]`` and covariance ``S``
(4x4, pixels squared); ``S[0:2, 0:2]`` is the top-left corner block and ``S[2:4, 2:4]``
the bottom-right one. The ``prob`` confidence ellipse of a 2-D Gaussian ``N(m, C)`` is
``{x : (x - m)^T C^-1 (x - m) <= r2}`` with ``r2 = chi2.ppf(prob, 2) = -2 ln(1 - prob)``.

Image convention: x right, y down, so a positive angle turns clockwise on screen.
"""

from __future__ import annotations

from typing import Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from ._typing import BoolArray, FloatArray
from ._validation import SYMMETRY_RTOL, _as_float, as_boxes
from .errors import UtrackError

__all__ = [
    "CHI2_2DOF_95",
    "ENTROPY_JITTER",
    "CornerEllipses",
    "Ellipse",
    "EllipseRule",
    "chi2_2dof_quantile",
    "confidence_ellipse",
    "corner_ellipses",
    "corner_extents",
    "ellipse_filter",
    "gaussian_entropy",
    "relax_boxes",
]

#: Ellipse-filter rules: the paper's, the released code's, or axis-aligned extents.
EllipseRule = Literal["paper", "released", "axis_aligned"]

#: ``chi2.ppf(0.95, 2) = -2 ln 0.05``: squared radius of the 95 % ellipse of a 2-D Gaussian.
CHI2_2DOF_95 = float(-2.0 * np.log(0.05))
#: Added to the diagonal of a singular covariance before its log-determinant (pixels^2).
ENTROPY_JITTER = 1e-4


def chi2_2dof_quantile(prob: float) -> float:
    """Quantile of the chi-square distribution with 2 degrees of freedom.

    Parameters
    ----------
    prob : float
        Probability in (0, 1).

    Returns
    -------
    float
        ``-2 ln(1 - prob)`` (closed form; no SciPy needed).

    Examples
    --------
    >>> round(chi2_2dof_quantile(0.95), 6)
    5.991465
    """
    if not 0.0 < prob < 1.0:
        raise UtrackError(f"prob must lie in (0, 1), got {prob!r}")
    return float(-2.0 * np.log1p(-prob))


class Ellipse(NamedTuple):
    """Batched 2-D ellipses.

    Attributes
    ----------
    center : ndarray of float64, shape (..., 2)
        Centre ``(x, y)`` in pixels.
    semi_axes : ndarray of float64, shape (..., 2)
        ``(a, b)``, semi-major first, pixels.
    angle : ndarray of float64, shape (...,)
        Direction of the major axis in radians from +x toward +y, in [-pi/2, pi/2).
    """

    center: FloatArray
    semi_axes: FloatArray
    angle: FloatArray


class CornerEllipses(NamedTuple):
    """The confidence ellipses of the top-left and bottom-right corners of N boxes."""

    top_left: Ellipse
    bottom_right: Ellipse


def _check_square_covs(cov: FloatArray, name: str) -> FloatArray:
    """Finite, symmetric within SYMMETRY_RTOL, non-negative variances; returns cov symmetrised.

    Cheaper than :func:`~utrack_core._validation.as_covariances` (no eigen-decomposition,
    no warning): the ellipse functions clip tiny negative eigenvalues to zero themselves.
    """
    if not np.isfinite(cov).all():
        raise UtrackError(f"{name} contain NaN or inf")
    if cov.size == 0:
        return cov
    lead = cov.shape[:-2]
    flat = cov.reshape(-1, *cov.shape[-2:])
    scale = np.abs(flat).max(axis=(1, 2))
    asym = np.abs(flat - flat.swapaxes(1, 2)).max(axis=(1, 2)) / np.where(scale > 0, scale, 1.0)
    if (asym > SYMMETRY_RTOL).any():
        k = int(np.flatnonzero(asym > SYMMETRY_RTOL)[0])
        idx = np.unravel_index(k, lead) if lead else ()
        raise UtrackError(
            f"{name} must be symmetric (at {list(map(int, idx))}: relative asymmetry "
            f"{asym[k]:.3g} > tolerance {SYMMETRY_RTOL:g})"
        )
    diag = np.diagonal(cov, axis1=-2, axis2=-1)
    if (diag < 0).any():
        idx = np.argwhere(diag < 0)[0][:-1].tolist()
        raise UtrackError(f"{name} must have non-negative variances (negative at {idx})")
    return 0.5 * (cov + cov.swapaxes(-1, -2))


def _check_cov2(cov: FloatArray) -> FloatArray:
    if cov.ndim < 2 or cov.shape[-2:] != (2, 2):
        raise UtrackError(f"cov must have shape (..., 2, 2), got {cov.shape}")
    return _check_square_covs(cov, "cov")


def confidence_ellipse(mean: npt.ArrayLike, cov: npt.ArrayLike, *, prob: float = 0.95) -> Ellipse:
    """Confidence ellipses of 2-D Gaussians.

    Parameters
    ----------
    mean : array_like, shape (..., 2)
        Centres in pixels.
    cov : array_like, shape (..., 2, 2)
        Symmetric PSD covariances in pixels squared.
    prob : float, keyword-only
        Probability mass inside the ellipse.

    Returns
    -------
    Ellipse
        ``center`` = `mean` (..., 2), ``semi_axes = sqrt(r2 * eigenvalues)`` (..., 2)
        in pixels, major first, and ``angle`` (...,) of the major axis in radians from +x
        toward +y (clockwise on screen, since y points down), in [-pi/2, pi/2). Negative
        eigenvalues (round-off) count as 0. For a circle the angle is arbitrary.

    Raises
    ------
    UtrackError
        If the shapes do not match, an input is not finite, a covariance is asymmetric
        beyond ``SYMMETRY_RTOL`` or has a negative variance, or `prob` is not in (0, 1).

    Examples
    --------
    A 95 % ellipse of ``diag(4, 1)`` has semi-axes ``sqrt(5.99 * 4) = 4.90`` and
    ``sqrt(5.99) = 2.45`` along x and y:

    >>> e = confidence_ellipse([0., 0.], [[4., 0.], [0., 1.]])
    >>> np.round(e.semi_axes / np.sqrt(chi2_2dof_quantile(0.95)), 6).tolist(), float(e.angle)
    ([2.0, 1.0], 0.0)
    """
    m = _as_float(mean, "mean")
    c = _check_cov2(_as_float(cov, "cov"))
    if m.shape != c.shape[:-1]:
        raise UtrackError(f"mean shape {m.shape} does not match cov shape {c.shape}")
    if not np.isfinite(m).all():
        raise UtrackError("mean contains NaN or inf")
    r2 = chi2_2dof_quantile(prob)
    evals, evecs = np.linalg.eigh(c)  # ascending
    semi_axes = np.sqrt(r2 * np.maximum(evals[..., ::-1], 0.0))
    angle = np.arctan2(evecs[..., 1, -1], evecs[..., 0, -1])
    angle = (angle + np.pi / 2) % np.pi - np.pi / 2  # eigenvector sign is arbitrary
    return Ellipse(m.copy(), semi_axes, angle)


def _semi_axes_2x2(c: FloatArray, r2: float) -> FloatArray:
    """Closed-form semi-axes (..., 2) (major first) of 2x2 symmetric PSD blocks (fast path).

    ``l_max = mid + rad`` has no cancellation; ``l_min`` is taken as ``det / l_max``
    rather than ``mid - rad``, which loses all digits of a small eigenvalue next to a
    large one (``diag(1e6, 1e-6)``: ``mid - rad`` is off by 8e-6 relative).
    """
    a, b, d = c[..., 0, 0], c[..., 0, 1], c[..., 1, 1]
    mid = 0.5 * (a + d)
    rad = np.hypot(0.5 * (a - d), b)
    lam_max = mid + rad
    det = a * d - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_min = np.where(lam_max > 0, det / np.where(lam_max > 0, lam_max, 1.0), 0.0)
    lam: FloatArray = np.stack([np.maximum(lam_max, 0.0), np.clip(lam_min, 0.0, None)], axis=-1)
    semi: FloatArray = np.sqrt(r2 * lam)
    return semi


def _as_box_covs(covariances: npt.ArrayLike, name: str = "covariances") -> FloatArray:
    cov = _as_float(covariances, name)
    if cov.ndim != 3 or cov.shape[1:] != (4, 4):
        raise UtrackError(f"{name} must have shape (N, 4, 4), got {cov.shape}")
    return _check_square_covs(cov, name)


def corner_ellipses(
    boxes: npt.ArrayLike, covariances: npt.ArrayLike, *, prob: float = 0.95
) -> CornerEllipses:
    """Confidence ellipses of both corners of N box Gaussians.

    Parameters
    ----------
    boxes : array_like, shape (N, 4)
        Mean boxes, xyxy pixels.
    covariances : array_like, shape (N, 4, 4)
        Box covariances over ``(x1, y1, x2, y2)``, pixels squared.
    prob : float, keyword-only
        Probability mass inside each ellipse (0.95 in the paper).

    Returns
    -------
    CornerEllipses
        ``top_left`` centred on ``(x1, y1)`` from ``S[0:2, 0:2]`` and ``bottom_right``
        centred on ``(x2, y2)`` from ``S[2:4, 2:4]``, each an :class:`Ellipse` batched
        over N.

    Raises
    ------
    UtrackError
        On mismatched shapes, invalid boxes, or invalid covariances (see
        :func:`confidence_ellipse`).

    Examples
    --------
    >>> e = corner_ellipses([[0., 0., 10., 10.]], np.diag([4., 1., 1., 9.])[None])
    >>> np.round(e.bottom_right.semi_axes / np.sqrt(CHI2_2DOF_95), 6).tolist()
    [[3.0, 1.0]]
    >>> bool(e.bottom_right.angle[0] == -np.pi / 2)  # major axis vertical (y down)
    True
    """
    b = as_boxes(boxes)
    cov = _as_box_covs(covariances)
    if b.shape != (cov.shape[0], 4):
        raise UtrackError(f"boxes must have shape ({cov.shape[0]}, 4), got {b.shape}")
    return CornerEllipses(
        confidence_ellipse(b[:, :2], cov[:, :2, :2], prob=prob),
        confidence_ellipse(b[:, 2:], cov[:, 2:, 2:], prob=prob),
    )


def corner_extents(covariances: npt.ArrayLike, *, prob: float = 0.95) -> FloatArray:
    """Axis-aligned half-extents of both corner ellipses.

    Parameters
    ----------
    covariances : array_like, shape (N, 4, 4)
        Box covariances over ``(x1, y1, x2, y2)``, pixels squared.
    prob : float, keyword-only
        Probability mass inside each ellipse.

    Returns
    -------
    ndarray of float64, shape (N, 4)
        ``[ex_tl, ey_tl, ex_br, ey_br]`` with ``ex = sqrt(r2 * C[0, 0])`` and
        ``ey = sqrt(r2 * C[1, 1])``: the exact half-width and half-height of the
        bounding rectangle of each ellipse, in pixels.

    Raises
    ------
    UtrackError
        If `covariances` is not (N, 4, 4), not finite, asymmetric beyond
        ``SYMMETRY_RTOL`` or has a negative variance, or `prob` is not in (0, 1).

    Examples
    --------
    >>> c = np.diag([4., 1., 0., 9.])[None]
    >>> np.round(corner_extents(c) / np.sqrt(CHI2_2DOF_95), 6).tolist()
    [[2.0, 1.0, 0.0, 3.0]]
    """
    cov = _as_box_covs(covariances)
    r2 = chi2_2dof_quantile(prob)
    return np.sqrt(r2 * np.diagonal(cov, axis1=1, axis2=2))


def relax_boxes(
    boxes: npt.ArrayLike, covariances: npt.ArrayLike | None, *, prob: float = 0.95
) -> FloatArray:
    """Enlarge boxes to the extremities of their corner ellipses (SPEC section 3).

    Parameters
    ----------
    boxes : array_like, shape (N, 4)
        Mean boxes, xyxy pixels.
    covariances : array_like, shape (N, 4, 4), or None
        Box covariances. ``None`` returns the boxes unchanged (no uncertainty known).
    prob : float, keyword-only
        Probability mass of the ellipses.

    Returns
    -------
    ndarray of float64, shape (N, 4)
        ``[x1 - ex_tl, y1 - ey_tl, x2 + ex_br, y2 + ey_br]`` in pixels (a new array),
        with the half-extents of :func:`corner_extents`.

    Raises
    ------
    UtrackError
        On invalid boxes (see :func:`~utrack_core.boxes.box_area`), invalid covariances
        (see :func:`corner_extents`) or a row-count mismatch.

    Examples
    --------
    Variances ``1 / r2`` and ``4 / r2`` give half-extents 1 and 2 pixels:

    >>> r2 = CHI2_2DOF_95
    >>> relax_boxes([[10., 10., 20., 20.]], np.diag([1 / r2, 4 / r2, 0., 1 / r2])[None])
    array([[ 9.,  8., 20., 21.]])
    """
    b = as_boxes(boxes)
    if covariances is None:
        return b.copy()
    cov = _as_box_covs(covariances)
    chi2_2dof_quantile(prob)  # validates prob
    if cov.shape[0] != b.shape[0]:
        raise UtrackError(f"covariances must have {b.shape[0]} rows, got {cov.shape[0]}")
    return _relaxed_trusted(b, cov, prob)


def _relaxed_trusted(boxes: FloatArray, covs: FloatArray | None, prob: float) -> FloatArray:
    """:func:`relax_boxes` of validated inputs (new array; None = the boxes as they are).

    The one implementation: the trackers' NumPy kernel set uses it as is, and their numba
    twin is tested against it.
    """
    out = boxes.copy()
    if covs is None:
        return out
    ext = np.sqrt(chi2_2dof_quantile(prob) * np.diagonal(covs, axis1=1, axis2=2))
    out[:, :2] -= ext[:, :2]
    out[:, 2:] += ext[:, 2:]
    return out


def ellipse_filter(
    boxes: npt.ArrayLike,
    covariances: npt.ArrayLike | None,
    tau: float,
    *,
    rule: EllipseRule = "paper",
    prob: float = 0.95,
    image_size: tuple[float, float] | None = None,
) -> BoolArray:
    """Which detections pass the confidence-ellipse filter (SPEC section 2).

    Parameters
    ----------
    boxes : array_like, shape (N, 4)
        Mean boxes, xyxy pixels.
    covariances : array_like, shape (N, 4, 4), or None
        Box covariances; ``None`` keeps every detection (nothing to judge by).
    tau : float
        Threshold relative to the box size (``tau1`` or ``tau2`` of the paper), > 0.
    rule : {"paper", "released", "axis_aligned"}, keyword-only
        ``"paper"``: keep iff ``max(a_tl, a_br) <= tau * w`` and ``max(b_tl, b_br) <= tau * h``
        with ``a``/``b`` the semi-major/minor axes. ``"released"``: the authors' code — the
        full axis lengths ``2a``, ``2b`` truncated to integers, halved, compared with strict
        ``<``, and ``w``, ``h`` measured after clipping the box to `image_size` (when given).
        ``"axis_aligned"``: ``max(ex_tl, ex_br) <= tau * w`` and ``max(ey_tl, ey_br) <= tau * h``
        with the axis-aligned half-extents (horizontal uncertainty against width, vertical
        against height).
    prob : float, keyword-only
        Probability mass of the ellipses (0.95 in the paper).
    image_size : (width, height), keyword-only, optional
        Only used by ``rule="released"``.

    Returns
    -------
    ndarray of bool, shape (N,)
        True where the detection is kept.

    Raises
    ------
    UtrackError
        On invalid boxes or covariances, a row-count mismatch, a non-positive `tau`, an
        unknown `rule`, `prob` outside (0, 1), or a non-positive `image_size`.

    Examples
    --------
    Identity covariance: a = b = sqrt(5.99) = 2.45 <= 0.6 * 10 and <= 0.6 * 20, kept;
    ``100 I``: a = 24.5 > 6, dropped.

    >>> boxes = np.array([[0., 0., 10., 20.], [0., 0., 10., 20.]])
    >>> covs = np.stack([np.eye(4), 100 * np.eye(4)])
    >>> ellipse_filter(boxes, covs, 0.6).tolist()
    [True, False]
    """
    b = as_boxes(boxes)
    if not (np.isfinite(tau) and tau > 0):
        raise UtrackError(f"tau must be a positive number, got {tau!r}")
    if rule not in ("paper", "released", "axis_aligned"):
        raise UtrackError(f"rule must be 'paper', 'released' or 'axis_aligned', got {rule!r}")
    if image_size is not None:
        if len(image_size) != 2 or not all(np.isfinite(v) and v > 0 for v in image_size):
            raise UtrackError(
                f"image_size must be (width, height) with positive sizes, got {image_size!r}"
            )
    n = b.shape[0]
    if covariances is None:
        return np.ones(n, dtype=bool)
    cov = _as_box_covs(covariances)
    if cov.shape[0] != n:
        raise UtrackError(f"covariances must have {n} rows, got {cov.shape[0]}")
    w = b[:, 2] - b[:, 0]
    h = b[:, 3] - b[:, 1]
    major, minor = _corner_axes_trusted(cov, chi2_2dof_quantile(prob), rule)
    if rule == "released" and image_size is not None:  # the released code clips the box
        width, height = image_size
        cx = np.clip(b[:, [0, 2]], 0.0, width)
        cy = np.clip(b[:, [1, 3]], 0.0, height)
        w = cx[:, 1] - cx[:, 0]
        h = cy[:, 1] - cy[:, 0]
    return _ellipse_keep(major, minor, w, h, tau, rule)


#: Flat (4x4) positions of the corner blocks' entries: top-left then bottom-right.
_CORNER_A, _CORNER_B, _CORNER_D = np.array([0, 10]), np.array([1, 11]), np.array([5, 15])


def _corner_axes_trusted(
    covs: FloatArray, r2: float, rule: str
) -> tuple[FloatArray, FloatArray]:
    """Return the larger major and minor half-axes (K,) of the two corner ellipses (trusted).

    ``"axis_aligned"``: the half-extents of :func:`corner_extents` instead of the axes.
    Both corner blocks at once with the arithmetic of :func:`_semi_axes_2x2`, laid out
    (2, K) so that every operation runs along the K boxes; ``sqrt(r2 max(l_tl, l_br))``
    equals ``max(sqrt(r2 l_tl), sqrt(r2 l_br))`` exactly (both monotone, correctly rounded).
    The one implementation: :func:`ellipse_filter` and the trackers' kernels use it.
    """
    flat = covs.reshape(len(covs), 16)
    if rule == "axis_aligned":
        ext = np.sqrt(r2 * flat[:, ::5])
        return np.maximum(ext[:, 0], ext[:, 2]), np.maximum(ext[:, 1], ext[:, 3])
    flat_t = flat.T
    a, b, d = flat_t[_CORNER_A], flat_t[_CORNER_B], flat_t[_CORNER_D]
    lam_max = 0.5 * (a + d) + np.hypot(0.5 * (a - d), b)
    pos = lam_max > 0
    lam_min = np.where(pos, (a * d - b * b) / np.where(pos, lam_max, 1.0), 0.0)
    np.maximum(lam_max, 0.0, out=lam_max)
    np.maximum(lam_min, 0.0, out=lam_min)
    return (np.sqrt(r2 * np.maximum(lam_max[0], lam_max[1])),
            np.sqrt(r2 * np.maximum(lam_min[0], lam_min[1])))


def _ellipse_keep(
    major: FloatArray, minor: FloatArray, w: FloatArray, h: FloatArray, tau: float, rule: str
) -> BoolArray:
    """Return the filter's test, ``major <= tau w`` and ``minor <= tau h`` (K,).

    ``"released"``: the full axes truncated to half pixels and strict comparisons (the
    authors' code, SPEC section 2).
    """
    if rule == "released":
        major = np.trunc(2.0 * major) / 2.0
        minor = np.trunc(2.0 * minor) / 2.0
        return (major < tau * w) & (minor < tau * h)
    return (major <= tau * w) & (minor <= tau * h)


def gaussian_entropy(covariances: npt.ArrayLike | None, n: int | None = None) -> FloatArray:
    """Differential entropy of 4-D box Gaussians (SPEC section 4).

    Parameters
    ----------
    covariances : array_like, shape (N, 4, 4), or None
        Box covariances in pixels squared. ``None`` (no uncertainty known) gives zeros of
        length `n`, so an entropy order degrades to the input order.
    n : int, optional
        Number of rows when `covariances` is None.

    Returns
    -------
    ndarray of float64, shape (N,)
        ``0.5 * log det(S) + 2 * (1 + log(2 pi))`` in nats (``S`` in pixels squared, so
        the value depends on the unit). Where ``S`` is singular (``det <= 0`` in floating
        point), :data:`ENTROPY_JITTER` times the identity is added first, so the value is
        finite.

    Raises
    ------
    UtrackError
        If `covariances` is invalid (see :func:`corner_extents`), or is None and `n` is
        not a non-negative int.

    Examples
    --------
    Identity: ``log det = 0``, so ``H = 2 (1 + log 2 pi) = 2 (1 + 1.837877) = 5.675754``:

    >>> float(np.round(gaussian_entropy(np.eye(4)[None])[0], 6))
    5.675754
    """
    if covariances is None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
            raise UtrackError(f"n must be a non-negative int when covariances is None, got {n!r}")
        return np.zeros(int(n))
    return _entropy_trusted(_as_box_covs(covariances))


def _entropy_trusted(covs: FloatArray) -> FloatArray:
    """:func:`gaussian_entropy` of validated (N, 4, 4) covariances (the one implementation)."""
    sign, logdet = np.linalg.slogdet(covs)
    singular = sign <= 0
    if singular.any():
        _, logdet_j = np.linalg.slogdet(covs[singular] + ENTROPY_JITTER * np.eye(4))
        logdet = logdet.copy()
        logdet[singular] = logdet_j
    out: FloatArray = 0.5 * logdet + 2.0 * (1.0 + np.log(2.0 * np.pi))
    return out
