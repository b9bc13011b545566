"""Learned, calibrated box covariances for deterministic detectors (``utrack calibrate``).

Fit a heteroscedastic Gaussian model of a detector's box errors on labelled data
(:func:`fit_model` on :func:`collect_matches` output), save it as JSON, and apply it to any
detection file to obtain covariances the UncertaintyTrack extensions can use. Pure NumPy.
See ``docs/calibration.md``.
"""

from __future__ import annotations

from .apply import apply_model, apply_to_detections, evaluate_model, file_domain_report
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
    load_model,
)

__all__ = [
    "DEFAULT_THRESHOLD",
    "FEATURE_NAMES",
    "ConstantCovarianceModel",
    "CovarianceModel",
    "DomainCheck",
    "DomainReport",
    "DomainShiftWarning",
    "FitRange",
    "HeteroscedasticModel",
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
    "load_model",
    "split_frames",
]
