"""The one hand-over point from torch to the tracker core (STYLE rule 24)."""

from __future__ import annotations

import torch

from utrack_core import Detections

from .postprocess import ImageResult

__all__ = ["to_detections"]


def to_detections(result: ImageResult) -> Detections:
    """Convert one image's torch results into ``utrack_core.Detections``.

    Parameters
    ----------
    result : ImageResult
        ``boxes`` (N, 4) xyxy pixels of the original image, ``covariances`` (N, 4, 4)
        pixels squared over ``(x1, y1, x2, y2)``, ``scores`` (N,) in [0, 1], ``labels`` (N,).

    Returns
    -------
    Detections
        float64 / int64 NumPy arrays (copies); no torch tensor and no network-input
        scaling crosses this boundary.

    Notes
    -----
    The postprocess guarantees what ``Detections.trusted`` needs (xyxy-ordered boxes,
    scores in [0, 1], exactly symmetric covariances from closed-form or fused
    Gaussians), except finiteness: a log-variance large enough to overflow ``exp``
    gives inf. So the arrays are screened for NaN/inf here, and only a frame with a
    non-finite value goes through the validating constructor, which names the field
    and the row. ``tests/detector/test_postprocess.py`` checks real model outputs
    against the constructor's rules.
    """
    boxes = result.boxes.detach().double().cpu()
    covs = result.covariances.detach().double().cpu()
    box_arr = boxes.numpy().copy()
    scores = result.scores.detach().double().cpu().numpy().copy()
    labels = result.labels.detach().cpu().numpy().astype("int64")
    cov_arr = covs.numpy().copy()
    if bool(torch.isfinite(boxes).all()) and bool(torch.isfinite(covs).all()):
        return Detections.trusted(box_arr, scores, labels, cov_arr)
    return Detections(boxes=box_arr, scores=scores, labels=labels, covariances=cov_arr)
