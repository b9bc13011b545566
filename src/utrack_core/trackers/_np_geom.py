"""NumPy kernels of the uncertainty extensions and of GIoU (trusted twins of public functions).

Each kernel computes what a public, validating function computes, on inputs that a
``Detections`` has validated once (finite, xyxy-ordered boxes; exactly symmetric PSD
covariances): :func:`ellipse_masks` of :func:`utrack_core.ellipse.ellipse_filter` (both
thresholds in one pass), :func:`relaxed` of :func:`utrack_core.ellipse.relax_boxes`,
:func:`entropy` of :func:`utrack_core.ellipse.gaussian_entropy`, :func:`det_noise` of
:func:`utrack_core.kalman.detection_measurement_noise` and :func:`giou_pairs` of
:func:`utrack_core.boxes.box_giou` and :func:`rel_uncertainty` of
:func:`._relative.relative_uncertainty` (``giou_dense`` *is* the function behind
``box_giou``, re-exported for the kernel set). The public functions are the
reference: ``tests/trackers/test_kernels.py`` checks each kernel here against its public
function, and ``tests/trackers/test_jit_geom.py`` each numba twin (:mod:`._numba._jit_geom`)
against the same public function. The trackers call them through :mod:`._backend`;
this module imports neither.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from .._typing import BoolArray, FloatArray
from ..boxes import _giou_trusted as giou_dense  # GIoU's one home
from ..config import UncertaintyConfig
from ..detections import Detections
from ..ellipse import ENTROPY_JITTER, chi2_2dof_quantile
from ..kalman import MEASUREMENT_NOISE_RTOL, RELEASED_ASPECT_VARIANCE
from ._relative import relative_uncertainty

__all__ = [
    "det_noise", "ellipse_masks", "entropy", "giou_dense", "giou_pairs", "rel_uncertainty",
    "relaxed",
]

_TINY = float(np.finfo(np.float64).tiny)
#: Jacobian rows of the box centre, d(cx, cy) / d(x1, y1, x2, y2), over a zero 4x4.
_JAC_CENTRE = np.array([[0.5, 0.0, 0.5, 0.0], [0.0, 0.5, 0.0, 0.5], [0.0] * 4, [0.0] * 4])
#: Flat (4x4) positions of the corner blocks' entries: top-left then bottom-right.
_CORNER_A, _CORNER_B, _CORNER_D = np.array([0, 10]), np.array([1, 11]), np.array([5, 15])


# --------------------------------------------------------------------------- kernels
def ellipse_masks(
    dets: Detections, unc: UncertaintyConfig
) -> tuple[BoolArray | None, BoolArray | None]:
    """Return the ellipse filter of every detection at ``tau1`` and ``tau2`` (None when off).

    Same rules as :func:`utrack_core.ellipse.ellipse_filter` without ``image_size``
    (the trackers never clip), computed once per frame for both thresholds.
    """
    covs = dets.covariances
    if not unc.ellipse_filter or covs is None:
        return None, None
    boxes = dets.boxes
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    r2 = chi2_2dof_quantile(unc.ellipse_prob)
    flat = covs.reshape(len(covs), 16)
    if unc.ellipse_rule == "axis_aligned":
        ext = np.sqrt(r2 * flat[:, ::5])
        major = np.maximum(ext[:, 0], ext[:, 2])
        minor = np.maximum(ext[:, 1], ext[:, 3])
    else:
        # Both corner blocks at once, with the arithmetic of ellipse._semi_axes_2x2; laid
        # out (2, K) so that every operation runs along the K detections.
        flat_t = flat.T
        a, b, d = flat_t[_CORNER_A], flat_t[_CORNER_B], flat_t[_CORNER_D]
        mid = 0.5 * (a + d)
        lam_max = mid + np.hypot(0.5 * (a - d), b)
        det = a * d - b * b
        pos = lam_max > 0
        lam_min = np.where(pos, det / np.where(pos, lam_max, 1.0), 0.0)
        np.maximum(lam_max, 0.0, out=lam_max)
        np.maximum(lam_min, 0.0, out=lam_min)
        major = np.sqrt(r2 * np.maximum(lam_max[0], lam_max[1]))
        minor = np.sqrt(r2 * np.maximum(lam_min[0], lam_min[1]))
    if unc.ellipse_rule == "released":
        major = np.trunc(2.0 * major) / 2.0
        minor = np.trunc(2.0 * minor) / 2.0
        return (
            (major < unc.tau1 * w) & (minor < unc.tau1 * h),
            (major < unc.tau2 * w) & (minor < unc.tau2 * h),
        )
    return (
        (major <= unc.tau1 * w) & (minor <= unc.tau1 * h),
        (major <= unc.tau2 * w) & (minor <= unc.tau2 * h),
    )


def relaxed(boxes: FloatArray, covs: FloatArray | None, prob: float) -> FloatArray:
    """Boxes (K, 4) enlarged to their corner-ellipse extremities (copies; None = as is)."""
    out = boxes.copy()
    if covs is None:
        return out
    ext = np.sqrt(chi2_2dof_quantile(prob) * np.diagonal(covs, axis1=1, axis2=2))
    out[:, :2] -= ext[:, :2]
    out[:, 2:] += ext[:, 2:]
    return out


def entropy(covs: FloatArray | None, n: int) -> FloatArray:
    """Differential entropy (K,) of 4-D box Gaussians, jittered where singular; zeros if None."""
    if covs is None:
        return np.zeros(n)
    sign, logdet = np.linalg.slogdet(covs)
    singular = sign <= 0
    if singular.any():
        _, logdet_j = np.linalg.slogdet(covs[singular] + ENTROPY_JITTER * np.eye(4))
        logdet = logdet.copy()
        logdet[singular] = logdet_j
    out: FloatArray = 0.5 * logdet + 2.0 * (1.0 + np.log(2.0 * np.pi))
    return out


def det_noise(
    boxes: FloatArray,
    covs: FloatArray,
    fmt: Literal["cxcyah", "cxcysr"],
    mode: Literal["jacobian", "released"],
) -> FloatArray:
    """Detector covariances mapped to the filter's measurement noise R (K, 4, 4).

    The arithmetic of :func:`utrack_core.kalman.detection_measurement_noise`, relative
    floor included, for trusted inputs.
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
    # The relative floor of detection_measurement_noise: |z| per coordinate, cx and cy by h.
    scale = np.empty((k, 4))
    scale[:, 0] = scale[:, 1] = h
    if fmt == "cxcyah":
        scale[:, 2], scale[:, 3] = np.abs(w / h), np.abs(h)
    else:
        scale[:, 2], scale[:, 3] = np.abs(w * h), np.abs(w / h)
    R.reshape(k, 16)[:, ::5] += (MEASUREMENT_NOISE_RTOL * scale) ** 2 + _TINY
    out: FloatArray = 0.5 * (R + R.swapaxes(-1, -2))
    return out


def rel_uncertainty(
    boxes: FloatArray, covs: FloatArray, valid: BoolArray, ref_mask: BoolArray
) -> tuple[FloatArray, FloatArray]:
    """Relative uncertainty of the `valid` rows (0 elsewhere), and its reference values.

    Returns ``u`` (K,) from :func:`._relative.relative_uncertainty` on the valid rows,
    and ``u[ref_mask]`` without its non-finite and non-positive values, in row order
    (what :meth:`._relative.UncertaintyReference.ratios_given` takes).
    """
    u = np.zeros(len(boxes))
    u[valid] = relative_uncertainty(boxes[valid], covs[valid])
    ref = u[ref_mask]
    return u, ref[np.isfinite(ref) & (ref > 0)]


def giou_pairs(a: FloatArray, b: FloatArray) -> FloatArray:
    """GIoU (E,) of box pairs ``a[i], b[i]`` with the arithmetic of ``box_giou``."""
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    iw = np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0])
    ih = np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1])
    inter = np.where((iw > 0) & (ih > 0), iw * ih, 0.0)
    union = (area_a + area_b) - inter
    enclose = (np.maximum(a[:, 2], b[:, 2]) - np.minimum(a[:, 0], b[:, 0])) * (
        np.maximum(a[:, 3], b[:, 3]) - np.minimum(a[:, 1], b[:, 1])
    )
    iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
    penalty = np.maximum(enclose - union, 0.0)
    out: FloatArray = iou - np.where(
        enclose > 0, penalty / np.where(enclose > 0, enclose, 1.0), 0.0
    )
    return out
