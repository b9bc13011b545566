"""Apply a covariance model to detections and files; score it against ground truth.

Applying a model to a file also checks that the detections lie in the range the model was
fitted on (:mod:`.domain`) and warns, naming the features, when they do not.
:func:`image_extent` tells whether an image size is the detections' frame at all.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from .._typing import FloatArray
from ..detections import Detections
from ..eval.probabilistic import ProbabilisticQuality, probabilistic_quality
from ..io import DetectionWriter, ScoreMode, read_detections
from .data import MatchedDetections
from .domain import DEFAULT_THRESHOLD, DomainCheck, DomainReport
from .features import detection_features
from .model import CovarianceModel

__all__ = [
    "MAX_OUTSIDE_IMAGE_FRACTION",
    "MIN_EXTENT_FRACTION",
    "ImageExtent",
    "apply_model",
    "apply_to_detections",
    "evaluate_model",
    "file_domain_report",
    "image_extent",
]

_NONE = np.zeros((0, 4, 4))

#: An image size is not the detections' frame when more than this fraction of them lie
#: entirely outside it. Detectors do emit boxes that run past the border (a person cut by
#: it), never boxes that miss the frame: with the right size at most 0.04 % do (7 of 17616,
#: scores <= 0.03, MOT17-05 YOLOX-X; none in MOT15's Faster R-CNN files), with W and H
#: swapped at least 4 % (docs/calibration.md, "Image size").
MAX_OUTSIDE_IMAGE_FRACTION = 0.01
#: An image size is suspect (a warning, not an error) when the boxes reach less than this
#: fraction of its width or height: in every MOT17 and MOT15 file some box reaches the right
#: border and the lowest reach is 71 % of the height (TUD-Stadtmitte); MOT17-05 (640x480)
#: said to be 1920x1080 reaches 49 % of the width.
MIN_EXTENT_FRACTION = 0.6


@dataclass(frozen=True)
class ImageExtent:
    """Where a detection file's boxes lie relative to an image size.

    Attributes
    ----------
    image_size : (float, float)
        The image size checked, pixels.
    num_detections : int
        Detections read.
    num_outside : int
        Those that do not overlap the image ``[0, W] x [0, H]`` at all.
    extent : (float, float)
        Largest ``x2`` and largest ``y2`` over the file (0 when it is empty).
    first_outside : (int, ndarray of float64, shape (4,)) or None
        Frame and xyxy box of the first detection outside the image.
    """

    image_size: tuple[float, float]
    num_detections: int
    num_outside: int
    extent: tuple[float, float]
    first_outside: tuple[int, FloatArray] | None

    @property
    def fraction_outside(self) -> float:
        """``num_outside / num_detections`` (0 for an empty file)."""
        return self.num_outside / self.num_detections if self.num_detections else 0.0

    @property
    def contradicts(self) -> bool:
        """More than :data:`MAX_OUTSIDE_IMAGE_FRACTION` of the detections lie outside."""
        return self.fraction_outside > MAX_OUTSIDE_IMAGE_FRACTION

    @property
    def underfills(self) -> bool:
        """The boxes reach less than :data:`MIN_EXTENT_FRACTION` of the width or height."""
        if self.num_detections == 0:
            return False
        (w, h), (right, bottom) = self.image_size, self.extent
        return right < MIN_EXTENT_FRACTION * w or bottom < MIN_EXTENT_FRACTION * h


def image_extent(
    detections_path: str | os.PathLike[str],
    image_size: tuple[float, float],
    *,
    frames: range | None = None,
    scores: ScoreMode = "strict",
) -> ImageExtent:
    """Count the detections of a file that lie entirely outside an image of `image_size`.

    Parameters
    ----------
    detections_path : str or PathLike
        Detections (MOTChallenge ``det.txt`` or ``utrack-detections``).
    image_size : (width, height)
        Image size in pixels (``(inf, inf)`` to measure only the extent).
    frames : range, optional
        Only these frames.
    scores : {"strict", "clip", "rescale"}, keyword-only
        As in :func:`apply_model`.

    Returns
    -------
    ImageExtent
        Counts, extent and the first detection outside; ``.contradicts`` says whether the
        size can be the detections' frame (:data:`MAX_OUTSIDE_IMAGE_FRACTION`),
        ``.underfills`` whether it is suspiciously large (:data:`MIN_EXTENT_FRACTION`).
    """
    width, height = float(image_size[0]), float(image_size[1])
    count = outside = 0
    right = bottom = 0.0
    first: tuple[int, FloatArray] | None = None
    for frame, dets in read_detections(detections_path, frames=frames, scores=scores):
        b = dets.boxes
        if len(b) == 0:
            continue
        miss = (b[:, 2] <= 0) | (b[:, 3] <= 0) | (b[:, 0] >= width) | (b[:, 1] >= height)
        if first is None and miss.any():
            first = (frame, b[int(np.argmax(miss))].copy())
        count += len(b)
        outside += int(miss.sum())
        right, bottom = max(right, float(b[:, 2].max())), max(bottom, float(b[:, 3].max()))
    return ImageExtent((width, height), count, outside, (right, bottom), first)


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
            check.add(feats, model.clipped(feats))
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
        feats = detection_features(kept.boxes, kept.scores, image_size)
        check.add(feats, model.clipped(feats))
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
