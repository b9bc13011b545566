"""Inference-time features of a detection, for the learned covariance model.

Everything here is computable from one frame's detector output and the image size: the
box itself, its score, where it lies relative to the image border, and how crowded its
neighbourhood is (overlap with the other detections of the frame). Nothing reads ground
truth.
"""

from __future__ import annotations

import numpy as np

from .._typing import FloatArray
from ..boxes import _iou_parts

__all__ = ["FEATURE_NAMES", "detection_features"]

#: Names of the columns returned by :func:`detection_features`, in order.
FEATURE_NAMES: tuple[str, ...] = (
    "score",
    "score_sq",
    "log_rel_height",
    "log_aspect",
    "near_left",
    "near_top",
    "near_right",
    "near_bottom",
    "max_iou_neighbour",
    "covered_by_higher",
    "log1p_neighbours",
)

#: Neighbours are other detections with IoU above this (crowding count).
NEIGHBOUR_IOU = 0.05
#: Smallest box side used in ratios (pixels), so degenerate boxes give finite features.
MIN_SIDE = 1e-3


def detection_features(
    boxes: FloatArray, scores: FloatArray, image_size: tuple[float, float]
) -> FloatArray:
    """Features of every detection of one frame.

    Parameters
    ----------
    boxes : ndarray of float64, shape (N, 4)
        xyxy pixel boxes of *all* detections of the frame (crowding features look at the
        others).
    scores : ndarray of float64, shape (N,)
        Scores in [0, 1].
    image_size : (width, height)
        Image size in pixels.

    Returns
    -------
    ndarray of float64, shape (N, len(FEATURE_NAMES))
        Columns as :data:`FEATURE_NAMES`: score and its square; log of the box height
        relative to the image height; log aspect ``w / h``; four border-proximity terms
        ``exp(-distance_to_border / box_side)`` (1 at or beyond the border, 0 far away);
        the largest IoU with another detection; the largest fraction of the box covered
        by a higher-scoring detection (an occlusion cue); ``log(1 + #neighbours)`` with
        IoU > :data:`NEIGHBOUR_IOU`.
    """
    n = boxes.shape[0]
    width, height = float(image_size[0]), float(image_size[1])
    w = np.maximum(boxes[:, 2] - boxes[:, 0], MIN_SIDE)
    h = np.maximum(boxes[:, 3] - boxes[:, 1], MIN_SIDE)
    out = np.empty((n, len(FEATURE_NAMES)))
    out[:, 0] = scores
    out[:, 1] = scores**2
    out[:, 2] = np.log(h / height)
    out[:, 3] = np.log(w / h)
    out[:, 4] = np.exp(-np.maximum(boxes[:, 0], 0.0) / w)
    out[:, 5] = np.exp(-np.maximum(boxes[:, 1], 0.0) / h)
    out[:, 6] = np.exp(-np.maximum(width - boxes[:, 2], 0.0) / w)
    out[:, 7] = np.exp(-np.maximum(height - boxes[:, 3], 0.0) / h)
    if n > 1:
        inter, union, area, _ = _iou_parts(boxes, boxes, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            iou = np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)
            covered = np.where(area[:, None] > 0, inter / np.maximum(area[:, None], 1e-12), 0.0)
        np.fill_diagonal(iou, 0.0)
        higher = scores[None, :] > scores[:, None]  # column j scores higher than row i
        out[:, 8] = iou.max(axis=1)
        out[:, 9] = np.where(higher, covered, 0.0).max(axis=1)
        out[:, 10] = np.log1p((iou > NEIGHBOUR_IOU).sum(axis=1))
    else:
        out[:, 8:] = 0.0
    return out
