"""Learned, calibrated box covariances for deterministic detectors (``utrack calibrate``).

Fit a heteroscedastic Gaussian model of a detector's box errors on labelled data
(:func:`fit_model` on :func:`collect_matches` output), save it as JSON, and apply it to any
detection file to obtain covariances the UncertaintyTrack extensions can use. Pure NumPy.
See ``docs/calibration.md``.
"""

from __future__ import annotations

from .apply import (
    MAX_OUTSIDE_IMAGE_FRACTION,
    MIN_EXTENT_FRACTION,
    ImageExtent,
    apply_model,
    apply_to_detections,
    evaluate_model,
    file_domain_report,
    image_extent,
)
from .data import MatchedDetections, SequenceSource, collect_matches, find_sequences, split_frames
from .domain import (
    DEFAULT_THRESHOLD,
    DomainCheck,
    DomainReport,
    DomainShiftWarning,
    FitRange,
    domain_report,
)
from .features import FEATURE_NAMES, detection_features
from .model import (
    ConstantCovarianceModel,
    CovarianceModel,
    HeteroscedasticModel,
    SizeProportionalModel,
    fit_model,
    fitted_min_score,
    load_model,
)

__all__ = [
    "DEFAULT_THRESHOLD",
    "FEATURE_NAMES",
    "MAX_OUTSIDE_IMAGE_FRACTION",
    "MIN_EXTENT_FRACTION",
    "ConstantCovarianceModel",
    "CovarianceModel",
    "DomainCheck",
    "DomainReport",
    "DomainShiftWarning",
    "FitRange",
    "HeteroscedasticModel",
    "ImageExtent",
    "MatchedDetections",
    "SequenceSource",
    "SizeProportionalModel",
    "apply_model",
    "apply_to_detections",
    "collect_matches",
    "detection_features",
    "domain_report",
    "evaluate_model",
    "file_domain_report",
    "find_sequences",
    "fit_model",
    "fitted_min_score",
    "image_extent",
    "load_model",
    "split_frames",
]
