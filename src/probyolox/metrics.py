"""Average precision of detections against ground-truth boxes (NumPy only).

``average_precision`` is the PASCAL VOC 2010+ / COCO-style computation at one IoU
threshold: detections of all frames are ranked by score (ties: input order), each is a true
positive when it overlaps a still-unmatched ground-truth box of its frame with IoU >=
threshold (the best-overlapping one; greedy), and AP is the area under the precision
envelope (all-point interpolation, as VOC 2010+; COCO samples it at 101 recall points).
Ground truth marked ``ignore`` neither counts as a miss nor makes a match a false positive.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from utrack_core.boxes import box_iou

__all__ = ["APResult", "average_precision"]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class APResult:
    """AP and its ingredients.

    Attributes
    ----------
    ap : float
        Average precision in [0, 1].
    num_gt : int
        Ground-truth boxes that count.
    num_det : int
        Detections ranked.
    precision, recall : ndarray of float64, shape (num_det,)
        Along the ranking (without ignored matches).
    """

    ap: float
    num_gt: int
    num_det: int
    precision: FloatArray
    recall: FloatArray


def average_precision(
    detections: Iterable[tuple[int, FloatArray, FloatArray]],
    ground_truth: Mapping[int, FloatArray],
    *,
    iou_threshold: float = 0.5,
    ignore: Mapping[int, FloatArray] | None = None,
) -> APResult:
    """AP of scored boxes against ground truth, over many frames.

    Parameters
    ----------
    detections : iterable of (int, ndarray (N, 4), ndarray (N,))
        Per frame: xyxy boxes and scores.
    ground_truth : mapping of int to ndarray (G, 4)
        Per frame: xyxy ground-truth boxes (same pixel convention as the detections).
    iou_threshold : float
        A match needs IoU >= this (0.5 for AP50).
    ignore : mapping of int to ndarray (G,) of bool, optional
        Per frame, ground truth to ignore.

    Returns
    -------
    APResult

    Examples
    --------
    >>> gt = {1: np.array([[0., 0, 10, 10]]), 2: np.array([[0., 0, 10, 10]])}
    >>> dets = [(1, np.array([[0., 0, 10, 10], [50, 50, 60, 60]]), np.array([0.9, 0.8])),
    ...         (2, np.zeros((0, 4)), np.zeros(0))]
    >>> round(average_precision(dets, gt).ap, 4)  # TP at rank 1 -> recall 0.5, precision 1
    0.5
    """
    records = []  # (score, order, is_tp, is_ignored)
    order = 0
    used: dict[int, np.ndarray] = {f: np.zeros(len(b), dtype=bool) for f, b in ground_truth.items()}
    frames = []
    for frame, boxes, scores in detections:
        frames.append(
            (frame, np.asarray(boxes, np.float64).reshape(-1, 4), np.asarray(scores, np.float64))
        )
    # rank globally, then match greedily in rank order (frames are independent)
    flat = [(s, i, f, k) for i, (f, b, sc) in enumerate(frames) for k, s in enumerate(sc)]
    flat.sort(key=lambda t: (-t[0], t[1], t[3]))
    ious = {
        i: box_iou(b, ground_truth[f]) if f in ground_truth and len(ground_truth[f]) else None
        for i, (f, b, _) in enumerate(frames)
    }
    num_gt = 0
    for f, g in ground_truth.items():
        ign = ignore.get(f) if ignore is not None else None
        num_gt += len(g) - (int(np.sum(ign)) if ign is not None else 0)
    for score, i, f, k in flat:
        iou = ious[i]
        tp = ignored = False
        if iou is not None:
            row = np.where(used[f], -1.0, iou[k])
            j = int(np.argmax(row))
            if row[j] >= iou_threshold:
                used[f][j] = True
                ign = ignore.get(f) if ignore is not None else None
                if ign is not None and ign[j]:
                    ignored = True
                else:
                    tp = True
        records.append((score, order, tp, ignored))
        order += 1
    kept = [r for r in records if not r[3]]
    tps = np.array([r[2] for r in kept], dtype=np.float64)
    tp_cum = np.cumsum(tps)
    fp_cum = np.cumsum(1.0 - tps)
    recall = tp_cum / num_gt if num_gt else np.zeros_like(tp_cum)
    precision = tp_cum / np.maximum(tp_cum + fp_cum, np.finfo(np.float64).tiny)
    if num_gt == 0 or len(kept) == 0:
        return APResult(0.0, num_gt, len(kept), precision, recall)
    mrec = np.concatenate([[0.0], recall, [1.0]])
    mpre = np.concatenate([[0.0], precision, [0.0]])
    mpre = np.maximum.accumulate(mpre[::-1])[::-1]
    steps = np.flatnonzero(mrec[1:] != mrec[:-1])
    ap = float(np.sum((mrec[steps + 1] - mrec[steps]) * mpre[steps + 1]))
    return APResult(ap, num_gt, len(kept), precision, recall)
