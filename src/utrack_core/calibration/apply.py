"""Apply a covariance model to detections and files; score it against ground truth."""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator

import numpy as np

from ..detections import Detections
from ..eval.probabilistic import ProbabilisticQuality, probabilistic_quality
from ..io import DetectionWriter, ScoreMode, read_detections
from .data import MatchedDetections
from .model import CovarianceModel

__all__ = ["apply_model", "apply_to_detections", "evaluate_model"]


def apply_to_detections(
    model: CovarianceModel, detections: Detections, image_size: tuple[float, float]
) -> Detections:
    """Return `detections` with the model's covariances (boxes and scores unchanged).

    Parameters
    ----------
    model : CovarianceModel
        A fitted or loaded model.
    detections : Detections
        One frame's detections (all of them: crowding features use the whole frame).
    image_size : (width, height)
        Image size in pixels.

    Returns
    -------
    Detections
        With ``covariances`` (N, 4, 4) in pixels squared.
    """
    covs = model.predict(detections.boxes, detections.scores, image_size)
    return detections.with_covariances(covs)


def _frames(
    model: CovarianceModel, pairs: Iterable[tuple[int, Detections]], image_size: tuple[float, float]
) -> Iterator[tuple[int, Detections]]:
    for frame, dets in pairs:
        yield frame, apply_to_detections(model, dets, image_size)


def apply_model(
    model: CovarianceModel,
    detections_path: str | os.PathLike[str],
    output_path: str | os.PathLike[str],
    image_size: tuple[float, float],
    *,
    frames: range | None = None,
    min_score: float = 0.0,
    scores: ScoreMode = "strict",
) -> int:
    """Write a ``utrack-detections`` file with the model's covariances.

    Parameters
    ----------
    model : CovarianceModel
        The covariance model.
    detections_path : str or PathLike
        Input detections (MOTChallenge ``det.txt`` or ``utrack-detections``).
    output_path : str or PathLike
        Output file (written atomically).
    image_size : (width, height)
        Image size in pixels.
    frames : range, optional
        Only these frames.
    min_score : float, keyword-only
        Drop detections scoring below this first.
    scores : {"strict", "clip", "rescale"}, keyword-only
        Scores outside [0, 1] in a MOTChallenge file (see
        :func:`~utrack_core.io.read_mot_detections`).

    Returns
    -------
    int
        Number of detections written.
    """
    count = 0
    with DetectionWriter(output_path, covariances=True) as writer:
        for frame, dets in read_detections(detections_path, frames=frames, scores=scores):
            kept = dets[dets.scores >= min_score] if min_score > 0 else dets
            writer.write(frame, apply_to_detections(model, kept, image_size))
            count += len(kept)
    return count


def evaluate_model(
    model: CovarianceModel,
    matched: MatchedDetections,
    *,
    rng: np.random.Generator,
    num_samples: int = 200,
) -> ProbabilisticQuality:
    """NLL, Energy Score and 95 % corner coverage of a model on matched detections.

    Parameters
    ----------
    model : CovarianceModel
        The model to score.
    matched : MatchedDetections
        Matched pairs (from :func:`~.data.collect_matches`); their features were computed
        with every detection of their frame, as at inference.
    rng : numpy.random.Generator, keyword-only
        Source of the Energy Score draws.
    num_samples : int, keyword-only
        Draws per detection for the Energy Score.

    Returns
    -------
    ProbabilisticQuality
        Mean NLL (nats), mean Energy Score (pixels) and corner coverage.
    """
    covs = model.covariance_from_features(matched.features, matched.boxes)
    return probabilistic_quality(
        matched.boxes, covs, matched.gt_boxes, rng=rng, num_samples=num_samples
    )
