"""Box formats, conversions with exact covariance propagation, area, IoU, GIoU, clipping.

Formats (all in pixels, x right, y down; the batch dimension leads):

========= ====================================== ==========================================
name      columns                                used by
========= ====================================== ==========================================
xyxy      ``x1, y1, x2, y2``                     this package (canonical), torchvision
xywh      ``x1, y1, w, h`` (top-left + size)     MOTChallenge files, COCO
cxcywh    ``cx, cy, w, h``                       YOLOX decoding
cxcyah    ``cx, cy, a = w / h, h``               DeepSORT / ByteTrack Kalman filter
cxcysr    ``cx, cy, s = w * h, r = w / h``       SORT / OC-SORT Kalman filter
========= ====================================== ==========================================

Every conversion has a covariance twin, ``J C J^T`` with ``J`` the exact Jacobian of the
conversion at the given boxes (first-order propagation; exact for the linear formats).
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
import numpy.typing as npt

from ._typing import FloatArray
from ._validation import _as_float, as_boxes
from .errors import UtrackError

__all__ = [
    "BoxFormat",
    "box_area",
    "box_giou",
    "box_iou",
    "clip_boxes",
    "convert_box_covariances",
    "convert_boxes",
    "conversion_jacobian",
]

#: Box parametrisations: corners, corner + size, centre + size, centre + aspect + height
#: (ByteTrack's Kalman state), centre + scale (area) + aspect ratio (SORT / OC-SORT).
BoxFormat = Literal["xyxy", "xywh", "cxcywh", "cxcyah", "cxcysr"]
_FORMATS: tuple[str, ...] = get_args(BoxFormat)
_ASPECT_FORMATS = ("cxcyah", "cxcysr")


def _check_format(fmt: str, name: str) -> None:
    if fmt not in _FORMATS:
        raise UtrackError(f"{name} must be one of {list(_FORMATS)}, got {fmt!r}")


def _as_generic(value: npt.ArrayLike, name: str) -> FloatArray:
    arr = _as_float(value, name)
    if arr.ndim < 1 or arr.shape[-1] != 4:
        raise UtrackError(f"{name} must have shape (..., 4), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise UtrackError(f"{name} contains NaN or inf")
    return arr


def _check_pixel_offset(pixel_offset: float) -> None:
    if not (np.isfinite(pixel_offset) and pixel_offset >= 0):
        raise UtrackError(f"pixel_offset must be a finite number >= 0, got {pixel_offset!r}")


def _to_xyxy(b: FloatArray, src: str) -> FloatArray:
    p, q, u, v = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    if src == "xyxy":
        return b.copy()
    if src == "xywh":
        return np.stack([p, q, p + u, q + v], axis=-1)
    if src == "cxcywh":
        return np.stack([p - u / 2, q - v / 2, p + u / 2, q + v / 2], axis=-1)
    if src == "cxcyah":
        w = u * v
        return np.stack([p - w / 2, q - v / 2, p + w / 2, q + v / 2], axis=-1)
    # cxcysr: w = sqrt(s r), h = sqrt(s / r)
    w = np.sqrt(u * v)
    h = np.sqrt(u / v)
    return np.stack([p - w / 2, q - h / 2, p + w / 2, q + h / 2], axis=-1)


def _from_xyxy(b: FloatArray, dst: str) -> FloatArray:
    x1, y1, x2, y2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    w, h = x2 - x1, y2 - y1
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    if dst == "xyxy":
        return b.copy()
    if dst == "xywh":
        return np.stack([x1, y1, w, h], axis=-1)
    if dst == "cxcywh":
        return np.stack([cx, cy, w, h], axis=-1)
    if dst == "cxcyah":
        return np.stack([cx, cy, w / h, h], axis=-1)
    return np.stack([cx, cy, w * h, w / h], axis=-1)


def _jac_from_xyxy(b: FloatArray, dst: str) -> FloatArray:
    """d(dst)/d(xyxy) at xyxy boxes b, shape (..., 4, 4)."""
    x1, y1, x2, y2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    w, h = x2 - x1, y2 - y1
    J = np.zeros((*b.shape[:-1], 4, 4))
    if dst == "xyxy":
        J[..., [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
        return J
    if dst == "xywh":
        J[..., 0, 0] = J[..., 1, 1] = 1.0
        J[..., 2, 0], J[..., 2, 2] = -1.0, 1.0
        J[..., 3, 1], J[..., 3, 3] = -1.0, 1.0
        return J
    # centre rows are common to the remaining formats
    J[..., 0, 0] = J[..., 0, 2] = 0.5
    J[..., 1, 1] = J[..., 1, 3] = 0.5
    if dst == "cxcywh":
        J[..., 2, 0], J[..., 2, 2] = -1.0, 1.0
        J[..., 3, 1], J[..., 3, 3] = -1.0, 1.0
        return J
    # aspect a = w / h: da/dx1 = -1/h, da/dy1 = w/h^2, da/dx2 = 1/h, da/dy2 = -w/h^2
    aspect_row = np.stack([-1 / h, w / h**2, 1 / h, -w / h**2], axis=-1)
    if dst == "cxcyah":
        J[..., 2, :] = aspect_row
        J[..., 3, 1], J[..., 3, 3] = -1.0, 1.0
        return J
    # cxcysr: s = w h: ds/dx1 = -h, ds/dy1 = -w, ds/dx2 = h, ds/dy2 = w
    J[..., 2, :] = np.stack([-h, -w, h, w], axis=-1)
    J[..., 3, :] = aspect_row
    return J


def _jac_to_xyxy(b: FloatArray, src: str) -> FloatArray:
    """d(xyxy)/d(src) at src-format boxes b, shape (..., 4, 4)."""
    u, v = b[..., 2], b[..., 3]
    J = np.zeros((*b.shape[:-1], 4, 4))
    if src == "xyxy":
        J[..., [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
        return J
    if src == "xywh":
        J[..., 0, 0] = J[..., 1, 1] = J[..., 2, 0] = J[..., 3, 1] = 1.0
        J[..., 2, 2] = J[..., 3, 3] = 1.0
        return J
    J[..., 0, 0] = J[..., 2, 0] = 1.0
    J[..., 1, 1] = J[..., 3, 1] = 1.0
    if src == "cxcywh":
        J[..., 0, 2], J[..., 2, 2] = -0.5, 0.5
        J[..., 1, 3], J[..., 3, 3] = -0.5, 0.5
        return J
    if src == "cxcyah":  # u = a, v = h, w = a h
        J[..., 0, 2], J[..., 0, 3] = -v / 2, -u / 2
        J[..., 2, 2], J[..., 2, 3] = v / 2, u / 2
        J[..., 1, 3], J[..., 3, 3] = -0.5, 0.5
        return J
    # cxcysr: u = s, v = r; w = sqrt(s r), h = sqrt(s / r)
    w, h = np.sqrt(u * v), np.sqrt(u / v)
    dw_ds, dw_dr = v / (2 * w), u / (2 * w)
    dh_ds, dh_dr = 1 / (2 * v * h), -u / (2 * v**2 * h)
    J[..., 0, 2], J[..., 0, 3] = -dw_ds / 2, -dw_dr / 2
    J[..., 2, 2], J[..., 2, 3] = dw_ds / 2, dw_dr / 2
    J[..., 1, 2], J[..., 1, 3] = -dh_ds / 2, -dh_dr / 2
    J[..., 3, 2], J[..., 3, 3] = dh_ds / 2, dh_dr / 2
    return J


def _check_aspect_domain(b: FloatArray, fmt: str, *, is_source: bool, name: str) -> None:
    if is_source:
        if fmt == "cxcyah":
            bad = (b[..., 3] <= 0) | (b[..., 2] < 0)
            what = "a >= 0 and h > 0"
        elif fmt == "cxcysr":
            bad = (b[..., 2] < 0) | (b[..., 3] <= 0)
            what = "s >= 0 and r > 0"
        else:
            if fmt in ("xywh", "cxcywh"):
                bad = (b[..., 2] < 0) | (b[..., 3] < 0)
                if bad.any():
                    idx = np.argwhere(bad)[0].tolist()
                    raise UtrackError(f"{name} has a negative width or height at {idx}")
            return
    else:
        bad = (b[..., 3] - b[..., 1]) <= 0
        what = "positive height (the aspect w / h is undefined otherwise)"
    if bad.any():
        idx = np.argwhere(bad)[0].tolist()
        raise UtrackError(f"{name} must have {what} for format {fmt!r}; first bad box at {idx}")


def convert_boxes(boxes: npt.ArrayLike, src: BoxFormat, dst: BoxFormat) -> FloatArray:
    """Convert boxes between formats.

    Parameters
    ----------
    boxes : array_like, shape (..., 4)
        Boxes in format `src`, pixels.
    src, dst : {"xyxy", "xywh", "cxcywh", "cxcyah", "cxcysr"}
        Source and destination formats (see the module docstring).

    Returns
    -------
    ndarray of float64, shape (..., 4)
        Boxes in format `dst` (always a new array).

    Raises
    ------
    UtrackError
        On an unknown format, NaN/inf, a broken xyxy order, or a box of zero height
        converted to an aspect-ratio format (its aspect is undefined).

    Examples
    --------
    >>> convert_boxes([[10., 20., 30., 60.]], "xyxy", "cxcyah")
    array([[20. , 40. ,  0.5, 40. ]])
    """
    _check_format(src, "src")
    _check_format(dst, "dst")
    b = _as_generic(boxes, "boxes")
    if src == "xyxy":
        as_boxes(b.reshape(-1, 4))
    _check_aspect_domain(b, src, is_source=True, name="boxes")
    xyxy = _to_xyxy(b, src)
    if dst in _ASPECT_FORMATS:
        _check_aspect_domain(xyxy, dst, is_source=False, name="boxes")
    return _from_xyxy(xyxy, dst)


def conversion_jacobian(boxes: npt.ArrayLike, src: BoxFormat, dst: BoxFormat) -> FloatArray:
    """Jacobian ``d dst / d src`` of :func:`convert_boxes` at `boxes`.

    Parameters
    ----------
    boxes : array_like, shape (..., 4)
        Boxes in format `src` (the linearisation point).
    src, dst : {"xyxy", "xywh", "cxcywh", "cxcyah", "cxcysr"}
        Source and destination formats.

    Returns
    -------
    ndarray of float64, shape (..., 4, 4)
        ``J[..., i, j] = d dst_i / d src_j``.

    Raises
    ------
    UtrackError
        On an unknown format, NaN/inf, a negative size, or a zero-height box where an
        aspect-ratio format is involved.

    Examples
    --------
    >>> conversion_jacobian([[0., 0., 4., 2.]], "xyxy", "cxcywh")[0]
    array([[ 0.5,  0. ,  0.5,  0. ],
           [ 0. ,  0.5,  0. ,  0.5],
           [-1. ,  0. ,  1. ,  0. ],
           [ 0. , -1. ,  0. ,  1. ]])
    """
    _check_format(src, "src")
    _check_format(dst, "dst")
    b = _as_generic(boxes, "boxes")
    _check_aspect_domain(b, src, is_source=True, name="boxes")
    xyxy = _to_xyxy(b, src)
    if dst in _ASPECT_FORMATS:
        _check_aspect_domain(xyxy, dst, is_source=False, name="boxes")
    if src in _ASPECT_FORMATS and (xyxy[..., 3] - xyxy[..., 1] <= 0).any():
        raise UtrackError("boxes must have positive height to linearise an aspect-ratio format")
    return _jac_from_xyxy(xyxy, dst) @ _jac_to_xyxy(b, src)


def convert_box_covariances(
    covariances: npt.ArrayLike, boxes: npt.ArrayLike, src: BoxFormat, dst: BoxFormat
) -> FloatArray:
    """Propagate box covariances through a format conversion: ``J C J^T``.

    Parameters
    ----------
    covariances : array_like, shape (..., 4, 4)
        Covariances over the `src` coordinates (pixels squared for pixel coordinates).
    boxes : array_like, shape (..., 4)
        The mean boxes in format `src` at which the conversion is linearised.
    src, dst : {"xyxy", "xywh", "cxcywh", "cxcyah", "cxcysr"}
        Source and destination formats.

    Returns
    -------
    ndarray of float64, shape (..., 4, 4)
        Symmetric covariances over the `dst` coordinates.

    Raises
    ------
    UtrackError
        On mismatched shapes, NaN/inf covariances, or any reason
        :func:`conversion_jacobian` rejects `boxes`.

    Notes
    -----
    Exact for the linear formats (xyxy, xywh, cxcywh); a first-order (delta-method)
    approximation for the aspect and area coordinates, tested against Monte Carlo.

    Examples
    --------
    >>> c = np.diag([1., 1., 1., 1.])[None]
    >>> convert_box_covariances(c, [[0., 0., 10., 10.]], "xyxy", "xywh")[0, 2, 2]
    np.float64(2.0)
    """
    cov = _as_float(covariances, "covariances")
    b = _as_float(boxes, "boxes")
    if cov.ndim < 2 or cov.shape[-2:] != (4, 4) or cov.shape[:-2] != b.shape[:-1]:
        raise UtrackError(
            f"covariances must have shape (..., 4, 4) matching boxes (..., 4); "
            f"got {cov.shape} and {b.shape}"
        )
    if not np.isfinite(cov).all():
        raise UtrackError("covariances contain NaN or inf")
    J = conversion_jacobian(b, src, dst)
    out = J @ cov @ J.swapaxes(-1, -2)
    return 0.5 * (out + out.swapaxes(-1, -2))


def box_area(boxes: npt.ArrayLike) -> FloatArray:
    """Area of xyxy boxes.

    Parameters
    ----------
    boxes : array_like, shape (N, 4)
        xyxy pixel boxes.

    Returns
    -------
    ndarray of float64, shape (N,)
        ``(x2 - x1) * (y2 - y1)`` in pixels squared (0 for degenerate boxes).

    Raises
    ------
    UtrackError
        If `boxes` is not (N, 4), is not finite, or breaks xyxy order.

    Examples
    --------
    >>> box_area([[0., 0., 2., 3.]])
    array([6.])
    """
    b = as_boxes(boxes)
    return (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])


def _iou_parts(
    a: FloatArray, b: FloatArray, pixel_offset: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Intersection, union, and the enclosing box area (N, M) (trusted inputs)."""
    area_a = (a[:, 2] - a[:, 0] + pixel_offset) * (a[:, 3] - a[:, 1] + pixel_offset)
    area_b = (b[:, 2] - b[:, 0] + pixel_offset) * (b[:, 3] - b[:, 1] + pixel_offset)
    iw = np.minimum(a[:, None, 2], b[None, :, 2]) - np.maximum(a[:, None, 0], b[None, :, 0])
    ih = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
    iw = iw + pixel_offset
    ih = ih + pixel_offset
    overlap = (iw > 0) & (ih > 0)
    inter = np.where(overlap, iw * ih, 0.0)
    # Order of operations as cython_bbox: (area_a + area_b) - inter.
    union = (area_a[:, None] + area_b[None, :]) - inter
    return inter, union, area_a, area_b


def _iou_trusted(a: FloatArray, b: FloatArray, offset: float = 0.0) -> FloatArray:
    """IoU (N, M) of trusted xyxy boxes, ``offset`` added to widths and heights.

    The one implementation (box_iou, costs, the trackers' ``iou_dense`` kernel; its numba
    twin is tested against it). ``cython_bbox`` order: ``(area_a + area_b) - inter``; 0
    where the union is not positive.
    """
    at, bt = a.T, b.T  # coordinate rows: broadcasting runs along contiguous columns
    area_a = (at[2] - at[0] + offset) * (at[3] - at[1] + offset)
    area_b = (bt[2] - bt[0] + offset) * (bt[3] - bt[1] + offset)
    iw: FloatArray = np.minimum(at[2][:, None], bt[2])
    iw -= np.maximum(at[0][:, None], bt[0])
    ih = np.minimum(at[3][:, None], bt[3])
    ih -= np.maximum(at[1][:, None], bt[1])
    if offset:
        iw += offset
        ih += offset
    np.maximum(iw, 0.0, out=iw)
    np.maximum(ih, 0.0, out=ih)
    iw *= ih  # intersection
    union = area_a[:, None] + area_b
    union -= iw
    if union.size and np.minimum.reduce(union, axis=None) > 0:  # usual: no masked division
        iw /= union
        return iw
    out: FloatArray = np.divide(iw, union, out=np.zeros_like(iw), where=union > 0)
    return out


def _giou_trusted(a: FloatArray, b: FloatArray) -> FloatArray:
    """GIoU (N, M) of trusted xyxy boxes: the one implementation (box_giou, costs, trackers).

    The trackers' NumPy kernel set uses it as is (``trackers._np_geom.giou_dense``), and
    their numba twin is tested against :func:`box_giou`.
    """
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    bt = b.T
    iw = np.minimum(a[:, 2:3], bt[2]) - np.maximum(a[:, 0:1], bt[0])
    ih = np.minimum(a[:, 3:4], bt[3]) - np.maximum(a[:, 1:2], bt[1])
    inter = np.where((iw > 0) & (ih > 0), iw * ih, 0.0)
    # Order of operations as cython_bbox: (area_a + area_b) - inter.
    union = (area_a[:, None] + area_b[None, :]) - inter
    enclose = (np.maximum(a[:, 2:3], bt[2]) - np.minimum(a[:, 0:1], bt[0])) * (
        np.maximum(a[:, 3:4], bt[3]) - np.minimum(a[:, 1:2], bt[1])
    )
    # enclose >= union holds exactly; in floating point union = (A + B) - inter can exceed
    # enclose by an ulp (nested boxes), which would make GIoU > IoU. Clamp the penalty at 0.
    penalty = np.maximum(enclose - union, 0.0)
    if union.size and union.min() > 0 and enclose.min() > 0:
        # The usual case, with the same values as the masked expressions below.
        penalty /= enclose
        fast: FloatArray = inter / union
        fast -= penalty
        return fast
    with np.errstate(divide="ignore", invalid="ignore"):
        iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
        out: FloatArray = iou - np.where(
            enclose > 0, penalty / np.where(enclose > 0, enclose, 1.0), 0.0
        )
    return out


def _iou_pairs_trusted(a: FloatArray, b: FloatArray, offset: float = 0.0) -> FloatArray:
    """IoU (E,) of trusted box pairs ``a[i], b[i]`` (E, 4), as :func:`_iou_trusted` per pair.

    The trackers' sparse overlaps (``matching._iou_pairs``) and self-calibration use it.
    """
    iw = np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]) + offset
    ih = np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]) + offset
    inter = np.where((iw > 0) & (ih > 0), iw * ih, 0.0)
    area_a = (a[:, 2] - a[:, 0] + offset) * (a[:, 3] - a[:, 1] + offset)
    area_b = (b[:, 2] - b[:, 0] + offset) * (b[:, 3] - b[:, 1] + offset)
    union = (area_a + area_b) - inter
    out: FloatArray = np.divide(inter, union, out=np.zeros_like(inter), where=union > 0)
    return out


def _giou_pairs_trusted(a: FloatArray, b: FloatArray) -> FloatArray:
    """GIoU (E,) of trusted box pairs ``a[i], b[i]`` (E, 4), as :func:`_giou_trusted` per pair.

    The trackers' relaxation stage uses it on the sparse pairs it allows.
    """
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


def box_iou(
    boxes1: npt.ArrayLike, boxes2: npt.ArrayLike, *, pixel_offset: float = 0.0
) -> FloatArray:
    """Pairwise intersection over union.

    Parameters
    ----------
    boxes1 : array_like, shape (N, 4)
        xyxy pixel boxes with ``x1 <= x2`` and ``y1 <= y2``.
    boxes2 : array_like, shape (M, 4)
        Same format as `boxes1`.
    pixel_offset : float, keyword-only
        Added to every width and height before computing areas. ``0`` (default) is the
        continuous convention; ``1`` reproduces the inclusive-pixel convention of
        ``cython_bbox`` that ByteTrack's reference code uses.

    Returns
    -------
    ndarray of float64, shape (N, M)
        ``iou[i, j]`` in [0, 1]; 0 where the union has zero area (two degenerate boxes).

    Raises
    ------
    UtrackError
        If an input is not (K, 4), is not finite, or breaks xyxy order, or if
        `pixel_offset` is negative or not finite.

    Examples
    --------
    Intersection 1 x 2 = 2, union 4 + 4 - 2 = 6:

    >>> box_iou(np.array([[0., 0., 2., 2.]]), np.array([[1., 0., 3., 2.]]))
    array([[0.33333333]])
    """
    _check_pixel_offset(pixel_offset)
    return _iou_trusted(as_boxes(boxes1, "boxes1"), as_boxes(boxes2, "boxes2"), pixel_offset)


def box_giou(boxes1: npt.ArrayLike, boxes2: npt.ArrayLike) -> FloatArray:
    """Pairwise generalised IoU (Rezatofighi et al., CVPR 2019).

    Parameters
    ----------
    boxes1 : array_like, shape (N, 4)
        xyxy pixel boxes.
    boxes2 : array_like, shape (M, 4)
        xyxy pixel boxes.

    Returns
    -------
    ndarray of float64, shape (N, M)
        ``IoU - (|C| - |A u B|) / |C|`` in [-1, 1], with C the smallest enclosing box.
        Degenerate cases: the penalty is 0 when the enclosing box has zero area (so the
        GIoU of two identical points is 0), never NaN.

    Raises
    ------
    UtrackError
        If an input is not (K, 4), is not finite, or breaks xyxy order.

    Examples
    --------
    Disjoint unit squares: IoU 0, enclosing box 3 x 1 = 3, union 2, so 0 - (3 - 2) / 3:

    >>> box_giou([[0., 0., 1., 1.]], [[2., 0., 3., 1.]])
    array([[-0.33333333]])
    """
    return _giou_trusted(as_boxes(boxes1, "boxes1"), as_boxes(boxes2, "boxes2"))


def clip_boxes(boxes: npt.ArrayLike, width: float, height: float) -> FloatArray:
    """Clip xyxy boxes to the image ``[0, width] x [0, height]``.

    Parameters
    ----------
    boxes : array_like, shape (N, 4)
        xyxy pixel boxes.
    width, height : float
        Image size in pixels (> 0).

    Returns
    -------
    ndarray of float64, shape (N, 4)
        Clipped boxes; a box entirely outside becomes a zero-area box on the border.

    Raises
    ------
    UtrackError
        If `boxes` is invalid (see :func:`box_area`) or the image size is not positive.

    Examples
    --------
    >>> clip_boxes([[-5., 2., 12., 8.]], 10, 6)
    array([[ 0.,  2., 10.,  6.]])
    """
    if not (np.isfinite(width) and np.isfinite(height) and width > 0 and height > 0):
        raise UtrackError(f"width and height must be positive, got {width} and {height}")
    b = as_boxes(boxes).copy()
    b[:, [0, 2]] = np.clip(b[:, [0, 2]], 0.0, width)
    b[:, [1, 3]] = np.clip(b[:, [1, 3]], 0.0, height)
    return b
