"""The one hand-over point from torch to the tracker core (STYLE rule 24)."""

from __future__ import annotations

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
        float64 / int64 NumPy arrays, validated by ``Detections``; no torch tensor and no
        network-input scaling crosses this boundary.
    """
    return Detections(
        boxes=result.boxes.detach().double().cpu().numpy(),
        scores=result.scores.detach().double().cpu().numpy(),
        labels=result.labels.detach().cpu().numpy().astype("int64"),
        covariances=result.covariances.detach().double().cpu().numpy(),
    )
