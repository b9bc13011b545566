"""Association costs, ``(T, D)`` with rows = tracks and columns = detections; lower is better.

Similarities (``box_iou``, ``box_giou``) live in :mod:`utrack_core.boxes` and are never
rescaled; the builders here say what they return.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._typing import FloatArray
from ._validation import _as_float, as_boxes
from .boxes import _check_pixel_offset, _giou_trusted, _iou_trusted
from .ellipse import relax_boxes
from .errors import UtrackError

__all__ = [
    "CHI2_4DOF_95",
    "fuse_score",
    "giou_cost",
    "iou_cost",
    "relaxed_giou_cost",
]

#: ``chi2.ppf(0.95, 4)``: the 95 % gate of a squared Mahalanobis distance in 4-D
#: (DeepSORT's ``chi2inv95[4]``); checked against SciPy in the tests.
CHI2_4DOF_95 = 9.487729036781154


def iou_cost(
    track_boxes: npt.ArrayLike, det_boxes: npt.ArrayLike, *, pixel_offset: float = 0.0
) -> FloatArray:
    """``1 - IoU`` between track and detection boxes.

    Parameters
    ----------
    track_boxes : array_like, shape (T, 4)
        xyxy pixel boxes of the tracks (rows).
    det_boxes : array_like, shape (D, 4)
        xyxy pixel boxes of the detections (columns).
    pixel_offset : float, keyword-only
        See :func:`utrack_core.boxes.box_iou` (1 reproduces ByteTrack's ``cython_bbox``).

    Returns
    -------
    ndarray of float64, shape (T, D)
        Costs in [0, 1].

    Raises
    ------
    UtrackError
        On invalid boxes (named ``track_boxes`` / ``det_boxes``) or a negative
        `pixel_offset`.

    Examples
    --------
    >>> iou_cost([[0., 0., 2., 2.]], [[1., 0., 3., 2.]])
    array([[0.66666667]])
    """
    _check_pixel_offset(pixel_offset)
    t = as_boxes(track_boxes, "track_boxes")
    d = as_boxes(det_boxes, "det_boxes")
    return 1.0 - _iou_trusted(t, d, pixel_offset)


def fuse_score(cost: npt.ArrayLike, scores: npt.ArrayLike) -> FloatArray:
    """ByteTrack's score fusion of an IoU cost: ``1 - (1 - cost) * score``.

    Parameters
    ----------
    cost : array_like, shape (T, D)
        An IoU cost (``1 - IoU``).
    scores : array_like, shape (D,)
        Detection scores in [0, 1].

    Returns
    -------
    ndarray of float64, shape (T, D)
        ``1 - IoU * score`` computed in the reference's order of operations
        (``1 - (1 - cost) * score``); ``+inf`` costs stay ``+inf`` for positive scores.

    Raises
    ------
    UtrackError
        If `cost` is not 2-D or contains NaN, or `scores` is not (D,) in [0, 1].

    Examples
    --------
    >>> fuse_score([[0.5]], [0.5])
    array([[0.75]])
    """
    c = _as_float(cost, "cost")
    s = _as_float(scores, "scores")
    if c.ndim != 2:
        raise UtrackError(f"cost must be 2-D (tracks, detections), got shape {c.shape}")
    if s.shape != (c.shape[1],):
        raise UtrackError(
            f"scores must have shape ({c.shape[1]},) for cost {c.shape}, got {s.shape}"
        )
    if np.isnan(c).any():
        raise UtrackError("cost contains NaN")
    if not ((s >= 0.0) & (s <= 1.0)).all():
        raise UtrackError("scores must lie in [0, 1]")
    return 1.0 - (1.0 - c) * s[None, :]


def giou_cost(track_boxes: npt.ArrayLike, det_boxes: npt.ArrayLike) -> FloatArray:
    """``1 - GIoU`` between track and detection boxes.

    Parameters
    ----------
    track_boxes : array_like, shape (T, 4)
        xyxy pixel boxes (rows).
    det_boxes : array_like, shape (D, 4)
        xyxy pixel boxes (columns).

    Returns
    -------
    ndarray of float64, shape (T, D)
        Costs in [0, 2].

    Raises
    ------
    UtrackError
        On invalid boxes (named ``track_boxes`` / ``det_boxes``).

    Examples
    --------
    >>> giou_cost([[0., 0., 1., 1.]], [[2., 0., 3., 1.]])
    array([[1.33333333]])
    """
    t = as_boxes(track_boxes, "track_boxes")
    d = as_boxes(det_boxes, "det_boxes")
    return 1.0 - _giou_trusted(t, d)


def relaxed_giou_cost(
    track_boxes: npt.ArrayLike,
    track_covariances: npt.ArrayLike | None,
    det_boxes: npt.ArrayLike,
    det_covariances: npt.ArrayLike | None,
    *,
    prob: float = 0.95,
) -> FloatArray:
    """``1 - GIoU`` between boxes enlarged to their corner-ellipse extremities (SPEC 3).

    Parameters
    ----------
    track_boxes : array_like, shape (T, 4)
        The tracks' last observed boxes (xyxy pixels), not their predictions.
    track_covariances : array_like, shape (T, 4, 4), or None
        Covariances of those observations (pixels squared); None = no enlargement.
    det_boxes : array_like, shape (D, 4)
        Detection boxes, xyxy pixels.
    det_covariances : array_like, shape (D, 4, 4), or None
        Detection covariances; None = no enlargement.
    prob : float, keyword-only
        Probability mass of the corner ellipses.

    Returns
    -------
    ndarray of float64, shape (T, D)
        Costs in [0, 2].

    Raises
    ------
    UtrackError
        On invalid boxes or covariances (see :func:`utrack_core.ellipse.relax_boxes`).

    Examples
    --------
    Two unit-wide boxes 1 px apart touch once each is enlarged by 0.5 px per side
    (variance ``0.25 / r2``), so the GIoU rises from -1/3 to 0:

    >>> from utrack_core.ellipse import CHI2_2DOF_95 as r2
    >>> c = np.diag([0.25 / r2, 0.0, 0.25 / r2, 0.0])[None]
    >>> relaxed_giou_cost([[0., 0., 1., 1.]], c, [[2., 0., 3., 1.]], c).round(6)
    array([[1.]])
    """
    t = relax_boxes(as_boxes(track_boxes, "track_boxes"), track_covariances, prob=prob)
    d = relax_boxes(as_boxes(det_boxes, "det_boxes"), det_covariances, prob=prob)
    return 1.0 - _giou_trusted(t, d)
