"""Apply a covariance model to detections and files; score it against ground truth.

Applying a model to a file also checks that the detections lie in the range the model was
fitted on (:mod:`.domain`) and warns, naming the features, when they do not.
"""

from __future__ import annotations

import os

import numpy as np

from ..detections import Detections
from ..eval.probabilistic import ProbabilisticQuality, probabilistic_quality
from ..io import DetectionWriter, ScoreMode, read_detections
from .data import MatchedDetections
from .domain import DEFAULT_THRESHOLD, DomainCheck, DomainReport
from .features import detection_features
from .model import CovarianceModel

__all__ = ["apply_model", "apply_to_detections", "evaluate_model", "file_domain_report"]

_NONE = np.zeros((0, 4, 4))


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


def apply_model(
    model: CovarianceModel,
    detections_path: str | os.PathLike[str],
    output_path: str | os.PathLike[str],
    image_size: tuple[float, float],
    *,
    frames: range | None = None,
    min_score: float = 0.0,
    scores: ScoreMode = "strict",
    domain_check: DomainCheck | None = None,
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
    domain_check : DomainCheck, keyword-only, optional
        Counts the written detections outside the model's fit range; pass one to read its
        :meth:`~.domain.DomainCheck.report` afterwards. By default a check with
        :data:`~.domain.DEFAULT_THRESHOLD` on the model's ``fit_range`` (none for models
        without one).

    Returns
    -------
    int
        Number of detections written.

    Warns
    -----
    DomainShiftWarning
        When more than the check's threshold of the detections lie outside the model's fit
        range for some feature (the warning names them; ``.report`` has the numbers).
    """
    check = domain_check or DomainCheck(getattr(model, "fit_range", None))
    count = 0
    with DetectionWriter(output_path, covariances=True) as writer:
        for frame, dets in read_detections(detections_path, frames=frames, scores=scores):
            kept = dets[dets.scores >= min_score] if min_score > 0 else dets
            feats = detection_features(kept.boxes, kept.scores, image_size)
            check.add(feats)
            covs = model.covariance_from_features(feats, kept.boxes) if len(kept) else _NONE
            writer.write(frame, kept.with_covariances(covs))
            count += len(kept)
    check.warn()
    return count


def file_domain_report(
    model: CovarianceModel,
    detections_path: str | os.PathLike[str],
    image_size: tuple[float, float],
    *,
    frames: range | None = None,
    min_score: float = 0.0,
    scores: ScoreMode = "strict",
    threshold: float = DEFAULT_THRESHOLD,
) -> DomainReport | None:
    """How far a detection file lies outside a model's fit range, per feature (no warning).

    Parameters
    ----------
    model : CovarianceModel
        The covariance model.
    detections_path : str or PathLike
        Detections (MOTChallenge ``det.txt`` or ``utrack-detections``).
    image_size : (width, height)
        Image size in pixels.
    frames : range, optional
        Only these frames.
    min_score : float, keyword-only
        Ignore detections scoring below this (as :func:`apply_model` would drop them).
    scores : {"strict", "clip", "rescale"}, keyword-only
        As in :func:`apply_model`.
    threshold : float, keyword-only
        Flagging threshold of the report.

    Returns
    -------
    DomainReport or None
        None when the model has no fit range (a baseline model or an older model file) or
        the file has no detection.
    """
    check = DomainCheck(getattr(model, "fit_range", None), threshold)
    if check.fit_range is None:
        return None
    for _, dets in read_detections(detections_path, frames=frames, scores=scores):
        kept = dets[dets.scores >= min_score] if min_score > 0 else dets
        check.add(detection_features(kept.boxes, kept.scores, image_size))
    return check.report()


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
