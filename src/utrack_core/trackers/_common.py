"""Pieces shared by the trackers: input checks, class gating, the relaxation stage."""

from __future__ import annotations

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..boxes import _giou_trusted
from ..config import UncertaintyConfig
from ..detections import Detections
from ..ellipse import ellipse_filter, gaussian_entropy, relax_boxes
from ..errors import UtrackError
from ..matching import Matches, greedy_ordered, hungarian


def check_frame(detections: object, frame_gap: int) -> Detections:
    """Validate the arguments of ``update``."""
    if not isinstance(detections, Detections):
        raise UtrackError(
            f"update() takes a Detections, got {type(detections).__name__}; "
            "build one with Detections(boxes=..., scores=...) or Detections.from_array"
        )
    if isinstance(frame_gap, bool) or not isinstance(frame_gap, (int, np.integer)) or frame_gap < 1:
        raise UtrackError(f"frame_gap must be an integer >= 1, got {frame_gap!r}")
    return detections


def positive_size(boxes: FloatArray) -> BoolArray:
    """Boxes with positive width and height (the motion models need an aspect ratio)."""
    return (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])


def class_gate(cost: FloatArray, track_labels: IntArray, det_labels: IntArray) -> FloatArray:
    """Forbid (+inf) pairs of different classes."""
    if cost.size == 0:
        return cost
    return np.where(track_labels[:, None] == det_labels[None, :], cost, np.inf)


def ellipse_keep(dets: Detections, idx: IntArray, tau: float, unc: UncertaintyConfig) -> IntArray:
    """Return the indices among `idx` passing the ellipse filter (all without covariances)."""
    if not unc.ellipse_filter or dets.covariances is None or len(idx) == 0:
        return idx
    keep = ellipse_filter(
        dets.boxes[idx], dets.covariances[idx], tau, rule=unc.ellipse_rule, prob=unc.ellipse_prob
    )
    return idx[keep]


def relaxation_match(
    track_obs_boxes: FloatArray,
    track_obs_covs: FloatArray,
    dets: Detections,
    det_idx: IntArray,
    unc: UncertaintyConfig,
    *,
    track_labels: IntArray | None = None,
    solver: str = "auto",
) -> Matches:
    """Run the relaxation stage (SPEC 3-4): GIoU of enlarged boxes, Hungarian or entropy-greedy.

    Rows are the candidate tracks (their last observed detection box and covariance),
    columns the candidate detections ``det_idx``. A pair is allowed iff
    ``GIoU >= relaxation_min_giou`` (times the detection score when
    ``relaxation_score_weighted``).
    """
    covs = None if dets.covariances is None else dets.covariances[det_idx]
    t_boxes = relax_boxes(track_obs_boxes, track_obs_covs, prob=unc.ellipse_prob)
    d_boxes = relax_boxes(dets.boxes[det_idx], covs, prob=unc.ellipse_prob)
    giou = _giou_trusted(t_boxes, d_boxes)
    score = giou * dets.scores[det_idx][None, :] if unc.relaxation_score_weighted else giou
    allowed = score >= unc.relaxation_min_giou
    cost = np.where(allowed, 1.0 - giou, np.inf)
    if track_labels is not None:
        cost = class_gate(cost, track_labels, dets.labels[det_idx])
    if unc.greedy_matching:
        if unc.greedy_order == "entropy":
            entropy = gaussian_entropy(covs, n=len(det_idx))
            order = np.argsort(entropy, kind="stable")
        else:
            order = np.arange(len(det_idx))
        return greedy_ordered(cost, order)
    return hungarian(cost, gating="filter", solver=solver)  # type: ignore[arg-type]
