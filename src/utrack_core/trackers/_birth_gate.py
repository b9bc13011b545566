"""The birth gate of the calibrated variant: which unmatched detections may start a track.

A detection whose relative uncertainty ``u / u_ref`` exceeds ``birth_max_uncertainty`` is
held back (:mod:`._relative`). In a crowd that also holds back real people whose box is
uncertain *because* they are partly hidden: ``birth_occlusion_exempt`` lets such a box be
born when its uncertainty is explained by overlap, i.e. when at least that share of its own
area lies inside another detection of the frame or a track's predicted box. Both the ratio
and the overlap share are unitless, so the gate stays scale-free.
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _iou_parts

__all__ = ["max_overlap_share", "sure_births"]


def max_overlap_share(boxes: FloatArray, rows: IntArray, others: FloatArray) -> FloatArray:
    """Largest share of each box ``boxes[rows]`` covered by another box (B,).

    Parameters
    ----------
    boxes : ndarray of float64, shape (N, 4)
        The frame's detections, xyxy pixels.
    rows : ndarray of int64, shape (B,)
        The candidates, rows of `boxes`; a candidate is never compared with its own row.
    others : ndarray of float64, shape (T, 4)
        Further boxes (the tracks' predictions), xyxy pixels.

    Returns
    -------
    ndarray of float64, shape (B,)
        ``max intersection / own area`` over the other detections and `others`, in [0, 1];
        0 without any other box.
    """
    if not len(rows):
        return np.zeros(0)
    inter, _, area, _ = _iou_parts(boxes[rows], np.concatenate([boxes, others]), 0.0)
    inter[np.arange(len(rows)), rows] = 0.0  # not itself
    share: FloatArray = inter.max(axis=1, initial=0.0) / np.maximum(area, 1e-12)
    return share


def sure_births(
    births: IntArray, ratio: FloatArray, limit: float, exempt: float | None,
    boxes: FloatArray, track_boxes: FloatArray,
) -> BoolArray:
    """Which candidate births pass the gate (B,): confident, or uncertain but occluded.

    `ratio` is the frame's ``u / u_ref`` per detection row, `limit` the
    ``birth_max_uncertainty`` and `exempt` the ``birth_occlusion_exempt`` (None: the plain
    gate); `boxes` the frame's detections and `track_boxes` the tracks' predicted boxes
    (xyxy pixels).
    """
    sure: BoolArray = ratio[births] <= limit
    if exempt is not None and not sure.all():
        doubt = births[~sure]
        sure[~sure] = max_overlap_share(boxes, doubt, track_boxes) >= exempt
    return sure
