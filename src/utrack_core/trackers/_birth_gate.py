"""The birth gate of the calibrated variant: which unmatched detections may start a track.

A detection whose relative uncertainty ``u / u_ref`` exceeds ``birth_max_uncertainty`` is
held back (:mod:`._relative`). In a crowd that also holds back real people, uncertain
*because* partly hidden: ``birth_occlusion_exempt`` lets a box through when at least that
share of its area lies inside another detection or a track's prediction, and
``birth_persistence`` (:class:`BirthGate`) once held back on that many consecutive frames (a
hidden person is detected frame after frame, false boxes come and go). All scale-free.
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _iou_parts, _iou_trusted
from ..config import UncertaintyConfig
from ..matching import linear_sum_assignment_numpy

__all__ = ["BirthGate", "max_overlap_share", "sure_births"]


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


class BirthGate:
    """:func:`sure_births` with the memory ``birth_persistence`` needs (one per tracker)."""

    __slots__ = ("_frame", "_held", "_runs")

    def __init__(self) -> None:
        self._held, self._runs = np.zeros((0, 4)), np.zeros(0, np.int64)  # last frame, runs
        self._frame = -1  # the frame of the last call: runs hold only across consecutive ones

    def sure(self, births: IntArray, ratio: FloatArray, unc: UncertaintyConfig, boxes: FloatArray,
             track_boxes: FloatArray, min_iou: float, frame: int) -> BoolArray:
        """:func:`sure_births`, releasing boxes held back ``birth_persistence`` frames in a row."""
        sure = sure_births(births, ratio, unc.birth_max_uncertainty,  # type: ignore[arg-type]
                           unc.birth_occlusion_exempt, boxes, track_boxes)
        if unc.birth_persistence is None:
            return sure
        doubt = np.flatnonzero(~sure)
        held = boxes[births[doubt]]
        runs = np.ones(len(doubt), np.int64)
        if len(doubt) and len(self._held) and frame == self._frame + 1:
            iou = _iou_trusted(held, self._held)
            r, c = linear_sum_assignment_numpy(-iou)
            ok = iou[r, c] >= min_iou  # one to one, at the tracker's association IoU
            runs[r[ok]] = self._runs[c[ok]] + 1
        release = runs >= unc.birth_persistence
        sure[doubt[release]] = True
        self._held, self._runs, self._frame = held[~release], runs[~release], frame
        return sure
