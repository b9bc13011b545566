"""The birth gate of the calibrated variant: which unmatched detections may start a track.

A detection whose relative uncertainty ``u / u_ref`` exceeds ``birth_max_uncertainty`` is
held back (:mod:`._relative`). In a crowd that also holds back real people whose box is
uncertain *because* they are partly hidden: ``birth_occlusion_exempt`` lets such a box be
born when its uncertainty is explained by overlap, i.e. when at least that share of its own
area lies inside another detection of the frame or a track's predicted box. Both the ratio
and the overlap share are unitless, so the gate stays scale-free. ``birth_persistence``
(:class:`BirthGate`) lets a held-back detection through once it has been held back on that
many consecutive frames: a person a crowd keeps partly hidden is detected frame after frame,
the false boxes the gate is for come and go.
"""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _iou_parts, _iou_trusted
from ..config import UncertaintyConfig
from ..matching import linear_sum_assignment_numpy

__all__ = ["BirthGate", "max_overlap_share", "sure_births"]


def max_overlap_share(boxes: FloatArray, rows: IntArray, others: FloatArray) -> FloatArray:
    """Largest share ``intersection / own area`` (B,) of each candidate ``boxes[rows]``.

    `boxes` (N, 4) are the frame's detections, `rows` (B,) the candidates' rows (never
    compared with themselves), `others` (T, 4) further boxes (the tracks' predictions), all
    xyxy pixels. In [0, 1]; 0 without any other box.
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

    __slots__ = ("_held", "_runs")

    def __init__(self) -> None:
        self._held, self._runs = np.zeros((0, 4)), np.zeros(0, np.int64)  # last frame, runs

    def sure(self, births: IntArray, ratio: FloatArray, unc: UncertaintyConfig,
             boxes: FloatArray, track_boxes: FloatArray, min_iou: float) -> BoolArray:
        """:func:`sure_births`, then release the boxes held back ``birth_persistence`` times.

        A held-back box continues the run of the previous frame's held-back box it overlaps
        at IoU >= `min_iou` (the tracker's association threshold), matched one to one.
        """
        sure = sure_births(births, ratio, unc.birth_max_uncertainty,  # type: ignore[arg-type]
                           unc.birth_occlusion_exempt, boxes, track_boxes)
        if unc.birth_persistence is None:
            return sure
        doubt = np.flatnonzero(~sure)
        held = boxes[births[doubt]]
        runs = np.ones(len(doubt), np.int64)
        if len(doubt) and len(self._held):
            iou = _iou_trusted(held, self._held)
            r, c = linear_sum_assignment_numpy(-iou)
            ok = iou[r, c] >= min_iou
            runs[r[ok]] = self._runs[c[ok]] + 1
        release = runs >= unc.birth_persistence
        sure[doubt[release]] = True
        self._held, self._runs = held[~release], runs[~release]
        return sure
