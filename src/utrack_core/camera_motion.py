"""Camera-motion compensation (CMC): warp track states by an image-to-image affine.

A camera warp ``A`` (2, 3) maps a pixel ``p`` of the previous frame to ``M p + t`` in the
current one (``M = A[:, :2]``, ``t = A[:, 2]``), the convention of BoT-SORT's GMC files
(:mod:`utrack_core.io.gmc`). A tracker given ``camera_motion=A`` moves every track (tracked,
unconfirmed and lost) into the current frame's pixels before it predicts.

Box model (one choice for every state and stored box, so they stay consistent): the box
centre moves with the full affine; the width scales by ``a11`` and the height by ``a22``
(an axis-aligned box stays axis-aligned: the rotation and shear terms move its centre
only). Then every state of the trackers is a *linear* function of the old one, its
Jacobian ``J`` is constant, and ``mean' = J mean + b``, ``cov' = J cov J^T`` are exact:

- ``[cx, cy, a, h]`` (ByteTrack, OC-SORT with ``ocsort_motion_noise="xyah"``):
  ``c' = M c + t``, ``a' = (a11 / a22) a``, ``h' = a22 h``; velocities the same without
  ``t``;
- ``[cx, cy, s, r]`` (OC-SORT): ``s' = a11 a22 s`` (area), ``r' = (a11 / a22) r``;
  ``vs' = a11 a22 vs``;
- xyxy boxes: ``x1' = a11 x1 + a12 (y1 + y2) / 2 + tx`` (and alike), their covariances
  through that 4x4 Jacobian;
- unit ``(dy, dx)`` directions (OC-SORT's velocity direction): rotated and stretched by
  ``M``, then normalised again.

BoT-SORT (``tracker/bot_sort.py``, ``STrack.multi_gmc``, MIT) warps its ``[x, y, w, h]``
state in pairs with ``M`` (so a rotation mixes width and height); for a zoom
(``a12 = a21 = 0``) both give the same state, and MOT17's warps have ``|a12|, |a21|`` of
order 1e-3. Identity warps are skipped by the trackers, so their outputs are unchanged
bit for bit.

Warp uncertainty: an estimated similarity ``M = [[a, -b], [b, a]]``, ``t = (tx, ty)`` comes
with the covariance ``C`` (4, 4) of ``(a, b, tx, ty)`` (:mod:`utrack_core.viz.camera_motion`). A
point ``p = (x, y)`` is mapped with the error covariance ``G(p) C G(p)^T``, where
``G(p) = [[x, -y, 1, 0], [y, x, 0, 1]]`` is the exact Jacobian of ``M p + t`` in the
parameters (:func:`warp_position_covariance`). Adding it to the tracks' covariances was
measured and changed nothing (about 0.03 px against a track's few px; docs/camera_motion.md),
so the trackers do not take it.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._typing import FloatArray
from .boxes import _iou_trusted
from .errors import UtrackError

__all__ = [
    "INNOVATION_MIN_IOU",
    "INNOVATION_MIN_PAIRS",
    "MIN_WARP_DETERMINANT",
    "MIN_WARP_SHIFT_PX",
    "as_camera_warp",
    "as_warp_covariance",
    "estimate_shift_from_innovations",
    "is_identity_warp",
    "similarity_parameter_jacobian",
    "suppress_small_warps",
    "warp_displacement",
    "warp_box_covariances",
    "warp_boxes",
    "warp_directions",
    "warp_points",
    "warp_position_covariance",
    "warp_sort_state",
    "warp_xyah_state",
    "xyah_jacobian",
]

#: A warp whose 2x2 part has ``det(M)`` at or below this is refused as not invertible
#: (MOT17's GMC files have ``det(M)`` in about [0.9, 1.1]).
MIN_WARP_DETERMINANT = 1e-6

#: Default dead-band of the command line: warps that move no image corner by this many
#: pixels or more are replaced by the identity. BoT-SORT estimates its warps on frames
#: downscaled by 2, where 1 px is half a pixel: below it a warp is estimation noise, and
#: a static camera's noisy file then changes nothing (docs/camera_motion.md: chosen a
#: priori as the only value tried, and measured on MOT17 half-val with and without it).
MIN_WARP_SHIFT_PX = 1.0
#: Pairs (predicted track, detection) of the innovations estimate must overlap this much
#: (mutual best IoU): large enough that a neighbour's box rarely qualifies.
INNOVATION_MIN_IOU = 0.3
#: Fewer qualifying pairs than this and the innovations estimate is "no motion": a median
#: of one or two innovations is an object's motion, not the camera's.
INNOVATION_MIN_PAIRS = 3

_IDENTITY = np.eye(2, 3)


def as_camera_warp(value: npt.ArrayLike, name: str = "camera_motion") -> FloatArray:
    """Validate a camera warp: a finite (2, 3) affine that keeps orientation.

    Parameters
    ----------
    value : array_like, shape (2, 3)
        ``[[a11, a12, tx], [a21, a22, ty]]``: previous-frame pixels to current-frame
        pixels.
    name : str
        Argument name used in error messages.

    Returns
    -------
    ndarray of float64, shape (2, 3)

    Raises
    ------
    UtrackError
        If the shape is wrong, an entry is NaN or inf, ``det(M) <= MIN_WARP_DETERMINANT``
        (not invertible, or a mirror image) or ``a11`` or ``a22`` is not positive (box
        widths or heights would turn negative).

    Examples
    --------
    >>> as_camera_warp([[1.0, 0.0, 3.0], [0.0, 1.0, -2.0]])[:, 2]
    array([ 3., -2.])
    """
    A = np.asarray(value, dtype=np.float64)
    if A.shape != (2, 3):
        raise UtrackError(f"{name} must be a (2, 3) affine [[a11, a12, tx], [a21, a22, ty]], "
                          f"got shape {A.shape}")
    if not np.isfinite(A).all():
        raise UtrackError(f"{name} contains NaN or inf: {A.tolist()}")
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    if not det > MIN_WARP_DETERMINANT or not (A[0, 0] > 0 and A[1, 1] > 0):
        raise UtrackError(
            f"{name} is not an orientation-keeping invertible warp (det {det:.3g}, "
            f"a11 {A[0, 0]:.3g}, a22 {A[1, 1]:.3g}; need det > {MIN_WARP_DETERMINANT:g} and "
            "a11, a22 > 0); pass None or the identity for 'no camera motion'"
        )
    return A


def is_identity_warp(A: FloatArray | None) -> bool:
    """Whether `A` is None or exactly the identity (then nothing is warped).

    Examples
    --------
    >>> is_identity_warp(None), is_identity_warp(np.eye(2, 3))
    (True, True)
    """
    return A is None or bool(np.array_equal(A, _IDENTITY))


def warp_points(points: FloatArray, A: FloatArray) -> FloatArray:
    """Map pixel points (N, 2) ``(x, y)`` by the warp (2, 3): ``M p + t``.

    Examples
    --------
    >>> warp_points(np.array([[1.0, 2.0]]), np.array([[2.0, 0.0, 1.0], [0.0, 2.0, 0.0]]))
    array([[3., 4.]])
    """
    out: FloatArray = points @ A[:, :2].T + A[:, 2]
    return out


def similarity_parameter_jacobian(points: FloatArray) -> FloatArray:
    """Jacobians (N, 2, 4) of ``M p + t`` in ``(a, b, tx, ty)`` at points (N, 2) ``(x, y)``.

    Examples
    --------
    >>> similarity_parameter_jacobian(np.array([[2.0, 3.0]]))[0]
    array([[ 2., -3.,  1.,  0.],
           [ 3.,  2.,  0.,  1.]])
    """
    x, y = points[:, 0], points[:, 1]
    one, zero = np.ones_like(x), np.zeros_like(x)
    G: FloatArray = np.stack([np.stack([x, -y, one, zero], axis=-1),
                              np.stack([y, x, zero, one], axis=-1)], axis=1)
    return G


def warp_position_covariance(points: FloatArray, parameter_cov: FloatArray) -> FloatArray:
    """Covariance (N, 2, 2), pixels², of warped points (N, 2) from the warp's own uncertainty.

    Parameters
    ----------
    points : ndarray of float64, shape (N, 2)
        ``(x, y)`` pixels of the previous frame.
    parameter_cov : ndarray of float64, shape (4, 4)
        Covariance of the similarity's ``(a, b, tx, ty)`` (``M = [[a, -b], [b, a]]``), e.g.
        ``CameraMotionEstimate.covariances[k]``.

    Returns
    -------
    ndarray of float64, shape (N, 2, 2)
        ``G(p) C G(p)^T``, symmetric PSD (first-order exact: the warp is linear in its
        parameters).

    Examples
    --------
    >>> C = np.diag([0.0, 0.0, 0.25, 0.25])          # translation only, 0.5 px each axis
    >>> warp_position_covariance(np.array([[100.0, 50.0]]), C)[0]
    array([[0.25, 0.  ],
           [0.  , 0.25]])
    """
    G = similarity_parameter_jacobian(points)
    out: FloatArray = G @ as_warp_covariance(parameter_cov) @ G.swapaxes(-1, -2)
    return 0.5 * (out + out.swapaxes(-1, -2))


def as_warp_covariance(value: npt.ArrayLike, name: str = "parameter_cov") -> FloatArray:
    """Validate the (4, 4) covariance of a warp's ``(a, b, tx, ty)``: finite and symmetric.

    Examples
    --------
    >>> as_warp_covariance(np.eye(4)).shape
    (4, 4)
    """
    C = np.asarray(value, dtype=np.float64)
    if C.shape != (4, 4) or not np.isfinite(C).all() or not np.allclose(C, C.T):
        raise UtrackError(
            f"{name} must be a finite symmetric (4, 4) covariance of the warp's (a, b, tx, "
            f"ty), e.g. CameraMotionEstimate.covariances[k]; got shape {C.shape}"
        )
    return C


def xyah_jacobian(A: FloatArray) -> FloatArray:
    """Jacobian (4, 4) of ``[cx, cy, a, h]`` under the warp (the box model above)."""
    J = np.zeros((4, 4))
    J[:2, :2] = A[:, :2]
    J[2, 2] = A[0, 0] / A[1, 1]
    J[3, 3] = A[1, 1]
    return J


def _sort_jacobian(A: FloatArray) -> FloatArray:
    """Jacobian (4, 4) of ``[cx, cy, s, r]`` (s area, r = w / h) under the warp."""
    J = np.zeros((4, 4))
    J[:2, :2] = A[:, :2]
    J[2, 2] = A[0, 0] * A[1, 1]
    J[3, 3] = A[0, 0] / A[1, 1]
    return J


def _box_jacobian(A: FloatArray) -> FloatArray:
    """Jacobian (4, 4) of xyxy boxes under the warp (centre by M, w by a11, h by a22)."""
    (a11, a12), (a21, a22) = A[:, :2]
    return np.array([
        [a11, a12 / 2, 0.0, a12 / 2],
        [a21 / 2, a22, a21 / 2, 0.0],
        [0.0, a12 / 2, a11, a12 / 2],
        [a21 / 2, 0.0, a21 / 2, a22],
    ])


def _warp_state(mean: FloatArray, cov: FloatArray | None, J: FloatArray, A: FloatArray
                ) -> tuple[FloatArray, FloatArray | None]:
    """``J mean + (t, 0...)``, ``J cov J^T`` (symmetrised) for states (T, d)."""
    new_mean = mean @ J.T
    new_mean[:, :2] += A[:, 2]
    if cov is None:
        return new_mean, None
    new_cov = J @ cov @ J.T
    new_cov = 0.5 * (new_cov + new_cov.swapaxes(-1, -2))
    return new_mean, new_cov


def warp_xyah_state(mean: FloatArray, cov: FloatArray | None, A: FloatArray
                    ) -> tuple[FloatArray, FloatArray | None]:
    """Warp ``[cx, cy, a, h, vcx, vcy, va, vh]`` states and their covariances.

    Parameters
    ----------
    mean : ndarray of float64, shape (T, 8), or (T, 4) without velocities
        States in the previous frame's pixels.
    cov : ndarray of float64, shape (T, 8, 8) (or (T, 4, 4)), or None
        Their covariances.
    A : ndarray of float64, shape (2, 3)
        The camera warp (:func:`as_camera_warp`).

    Returns
    -------
    (ndarray, ndarray or None)
        New arrays (the inputs are not modified): ``J mean + b`` and ``J cov J^T``.

    Examples
    --------
    >>> zoom = np.array([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    >>> warp_xyah_state(np.array([[10., 20., 0.5, 40., 1., 0., 0., 2.]]), None, zoom)[0]
    array([[20. , 40. ,  0.5, 80. ,  2. ,  0. ,  0. ,  4. ]])
    """
    J4 = xyah_jacobian(A)
    d = mean.shape[1]
    J: FloatArray = J4 if d == 4 else np.kron(np.eye(2), J4).astype(np.float64)
    return _warp_state(mean, cov, J, A)


def warp_sort_state(mean: FloatArray, cov: FloatArray | None, A: FloatArray
                    ) -> tuple[FloatArray, FloatArray | None]:
    """Warp SORT's ``[cx, cy, s, r, vcx, vcy, vs]`` states (T, 7) (or (T, 4)) and covariances.

    As :func:`warp_xyah_state`; ``s`` (area) scales by ``a11 a22``, ``r`` by ``a11 / a22``.

    Examples
    --------
    >>> zoom = np.array([[2.0, 0.0, 1.0], [0.0, 2.0, 0.0]])
    >>> warp_sort_state(np.array([[10., 20., 300., 0.5, 1., 0., 3.]]), None, zoom)[0]
    array([[2.1e+01, 4.0e+01, 1.2e+03, 5.0e-01, 2.0e+00, 0.0e+00, 1.2e+01]])
    """
    J4 = _sort_jacobian(A)
    d = mean.shape[1]
    if d == 4:
        J = J4
    else:
        J = np.zeros((7, 7))
        J[:4, :4] = J4
        J[4:, 4:] = J4[:3, :3]
    return _warp_state(mean, cov, J, A)


def warp_boxes(boxes: FloatArray, A: FloatArray) -> FloatArray:
    """Warp xyxy pixel boxes (N, 4): centre by the affine, width by a11, height by a22.

    Examples
    --------
    >>> warp_boxes(np.array([[0., 0., 10., 20.]]), np.array([[2., 0., 1.], [0., 1., 0.]]))
    array([[ 1.,  0., 21., 20.]])
    """
    out: FloatArray = boxes @ _box_jacobian(A).T
    out[:, 0::2] += A[0, 2]
    out[:, 1::2] += A[1, 2]
    return out


def warp_box_covariances(covs: FloatArray, A: FloatArray) -> FloatArray:
    """Warp xyxy box covariances (N, 4, 4) through the Jacobian of :func:`warp_boxes`."""
    J = _box_jacobian(A)
    out: FloatArray = J @ covs @ J.T
    return 0.5 * (out + out.swapaxes(-1, -2))


def warp_directions(directions: FloatArray, A: FloatArray) -> FloatArray:
    """Warp unit ``(dy, dx)`` directions (N, 2) by ``M`` and normalise again (0 stays 0).

    Examples
    --------
    >>> warp_directions(np.array([[0.0, 1.0]]), np.array([[0., -1., 0.], [1., 0., 0.]]))
    array([[1., 0.]])
    """
    xy = directions[:, ::-1] @ A[:, :2].T
    norm = np.sqrt((xy**2).sum(axis=1))
    safe = np.where(norm > 0, norm, 1.0)
    out: FloatArray = (xy / safe[:, None])[:, ::-1].copy()
    return out


def estimate_shift_from_innovations(
    predicted_boxes: FloatArray,
    detection_boxes: FloatArray,
    *,
    min_iou: float = INNOVATION_MIN_IOU,
    min_pairs: int = INNOVATION_MIN_PAIRS,
) -> FloatArray:
    """Image-free camera translation: the median innovation of confident matches.

    Each predicted box is paired with the detection it overlaps most when that detection
    overlaps no other prediction more (mutual best IoU, at least `min_iou`); the warp is
    the translation by the per-axis median of ``detection centre - predicted centre``.
    Objects move independently; the camera moves them all, so the median is the camera's
    share of the innovations (robust to up to half the pairs being wrong or moving).

    Parameters
    ----------
    predicted_boxes : ndarray of float64, shape (T, 4)
        xyxy pixel boxes the tracker predicts for this frame (before compensation).
    detection_boxes : ndarray of float64, shape (D, 4)
        This frame's confident (high-score) detections, xyxy pixels.
    min_iou : float, keyword-only
        Least IoU of a pair.
    min_pairs : int, keyword-only
        Least pairs; below it the identity is returned.

    Returns
    -------
    ndarray of float64, shape (2, 3)
        ``[[1, 0, tx], [0, 1, ty]]``; the identity without enough pairs (T or D may be 0).

    Examples
    --------
    >>> pred = np.array([[0., 0., 10., 10.], [50., 0., 60., 10.], [0., 50., 10., 60.]])
    >>> estimate_shift_from_innovations(pred, pred + 2.0)[:, 2]
    array([2., 2.])
    """
    out = np.eye(2, 3)
    if len(predicted_boxes) == 0 or len(detection_boxes) == 0:
        return out
    iou = _iou_trusted(predicted_boxes, detection_boxes)
    best_det = iou.argmax(axis=1)
    best_trk = iou.argmax(axis=0)
    rows = np.arange(len(predicted_boxes))
    ok = (best_trk[best_det] == rows) & (iou[rows, best_det] >= min_iou)
    if int(ok.sum()) < min_pairs:
        return out
    p, d = predicted_boxes[ok], detection_boxes[best_det[ok]]
    shift = 0.5 * ((d[:, :2] + d[:, 2:]) - (p[:, :2] + p[:, 2:]))
    out[:, 2] = np.median(shift, axis=0)
    return out


def warp_displacement(warps: FloatArray, width: float, height: float) -> FloatArray:
    """Largest displacement (pixels) of the image corners under each warp (N, 2, 3) -> (N,).

    Examples
    --------
    >>> warp_displacement(np.array([[[1.0, 0.0, 0.5], [0.0, 1.0, 0.0]]]), 640, 480)
    array([0.5])
    """
    corners = np.array([[0.0, 0.0], [width, 0.0], [0.0, height], [width, height]])
    moved = np.einsum("nij,kj->nki", warps[:, :, :2], corners) + warps[:, None, :, 2]
    out: FloatArray = np.sqrt(((moved - corners) ** 2).sum(axis=2)).max(axis=1)
    return out


def suppress_small_warps(
    warps: FloatArray, width: float, height: float, min_shift: float
) -> FloatArray:
    """Replace warps (N, 2, 3) that move every image corner by < `min_shift` px by the identity.

    Examples
    --------
    >>> w = np.array([[[1.0, 0.0, 0.4], [0.0, 1.0, 0.0]], [[1.0, 0.0, 3.0], [0.0, 1.0, 0.0]]])
    >>> suppress_small_warps(w, 640, 480, 1.0)[:, 0, 2]
    array([0., 3.])
    """
    out = warps.copy()
    out[warp_displacement(warps, width, height) < min_shift] = np.eye(2, 3)
    return out
