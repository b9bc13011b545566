"""The birth gate of the calibrated variant: which unmatched detections may start a track.

A detection whose relative uncertainty ``u / u_ref`` exceeds ``birth_max_uncertainty`` is
held back (:mod:`._relative`). In a crowd that also holds back real people, uncertain
*because* partly hidden: ``birth_occlusion_exempt`` lets a box through when at least that
share of its area lies inside another detection or a track's prediction. With
``birth_persistence`` a held-back box starts a *tentative* track instead, confirmed once matched
that many times (a hidden person is detected frame after frame, false boxes come and go; the
trackers keep the state). All scale-free.
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _iou_parts

__all__ = ["max_overlap_share", "sure_births"]


def max_overlap_share(boxes: FloatArray, rows: IntArray, others: FloatArray) -> FloatArray:
    """Largest share (B,) of each ``boxes[rows]`` inside another row (not itself) or `others`."""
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

    `ratio`: the frame's ``u / u_ref`` per detection row; `limit`, `exempt`:
    ``birth_max_uncertainty``, ``birth_occlusion_exempt`` (None: the plain gate); `boxes`,
    `track_boxes`: the frame's detections and the tracks' predicted boxes (xyxy pixels).
    """
    sure: BoolArray = ratio[births] <= limit
    if exempt is not None and not sure.all():
        doubt = births[~sure]
        sure[~sure] = max_overlap_share(boxes, doubt, track_boxes) >= exempt
    return sure
