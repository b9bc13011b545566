"""Fit the scale of R from unlabelled detections, through the tracker (``fit --unlabelled``).

The offline twin of ``UncertaintyConfig.covariance_scale="online"``
(:mod:`utrack_core.consistency`): run ByteTrack over a user's detections with the
covariances as given, collect the innovations of the same *confident* matches the online
estimator sees (score > 0.6, IoU >= 0.5 with the prediction, before their update) and pick
the one factor ``c`` for every covariance at which the median NIS of those matches equals the
chi-square median (:func:`~utrack_core.consistency.solve_noise_scale`; or ``z^T (c R)^-1 z``
with ``statistic="measurement"``). The filter's prior depends on ``c``, so the fit reruns
the tracker with the rescaled covariances until ``c`` moves by less than `tolerance`.
:func:`scale_model` turns ``c`` into a model file ``utrack calibrate apply`` reads unchanged.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._typing import FloatArray
from ..config import ByteTrackConfig, OCSORTConfig
from ..consistency import OnlineNoiseScale, SelfCalibrationConfig, nis, solve_noise_scale
from ..detections import Detections
from ..errors import UtrackError
from .model import (
    ConstantCovarianceModel,
    CovarianceModel,
    HeteroscedasticModel,
    SizeProportionalModel,
)

__all__ = ["MIN_MATCHES", "UnlabelledFit", "fit_unlabelled_scale", "scale_model"]

#: Fewest confident matches a fit accepts: the median of 50 chi2(4) draws has a relative
#: standard error of about 15 %, the accuracy the test demands (25 %).
MIN_MATCHES = 50

#: A sequence: its frames in increasing order, every detection with a covariance.
Frames = Sequence[tuple[int, Detections]]


@dataclass(frozen=True)
class UnlabelledFit:
    """Result of :func:`fit_unlabelled_scale`.

    Attributes
    ----------
    scale : float
        The factor ``c`` for every detection covariance (R becomes ``c R``).
    matches : int
        Confident matches of the last pass (over all sequences).
    scales : tuple of float
        ``c`` after each pass (the first pass starts from 1).
    median_nis_before, median_nis_after : float
        Median of the fitted statistic over the confident matches with the covariances as
        given (first pass) and rescaled (last pass, before its own small correction).
    statistic : {"innovation", "measurement"}
        Which statistic was matched to the chi-square median.
    """

    scale: float
    matches: int
    scales: tuple[float, ...]
    median_nis_before: float
    median_nis_after: float
    statistic: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (stored in the model's metadata)."""
        return dataclasses.asdict(self) | {"scales": list(self.scales)}


class _Probe(OnlineNoiseScale):
    """Records the confident matches the online estimator would see; never changes R."""

    def __init__(self, config: SelfCalibrationConfig) -> None:
        super().__init__(config)
        self.pairs: list[tuple[FloatArray, FloatArray, FloatArray]] = []

    def observe(self, z: FloatArray, prior: FloatArray, R: FloatArray) -> float:
        self.pairs.append((z, prior, R))
        self.matches += len(z)
        return self.scale  # 1: the tracker runs with the covariances it was given


def _collect(
    config: ByteTrackConfig,
    sequences: Sequence[Frames],
    scale: float,
    selfcal: SelfCalibrationConfig,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(z, H P H^T, R)`` of every confident match, the covariances times `scale`."""
    from ..io.runner import build_tracker, track_frames

    pairs: list[tuple[FloatArray, FloatArray, FloatArray]] = []
    for frames in sequences:
        tracker = build_tracker(config)
        probe = _Probe(selfcal)
        # ByteTrack calls its covariance_scale estimator once per frame with the confident
        # matches (trackers/_selfcal.py); the probe takes its place.
        tracker._selfcal = probe  # type: ignore[union-attr]
        scaled = ((f, d if d.covariances is None or scale == 1.0
                   else d.with_covariances(d.covariances * scale)) for f, d in frames)  # fmt: skip
        for _ in track_frames(tracker, scaled):
            pass
        pairs += probe.pairs
    if not pairs:
        return np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4, 4))
    z, prior, R = (np.concatenate(a) for a in zip(*pairs, strict=True))
    return z, prior, R


def _median_scale(
    z: FloatArray, prior: FloatArray, R: FloatArray, cfg: SelfCalibrationConfig
) -> tuple[float, float]:
    """Return the pass's ``c`` (median of the per-match solutions) and median statistic at 1."""
    if cfg.statistic == "measurement":
        stat = nis(z, R)
        return float(np.clip(np.median(stat) / cfg.target, *cfg.bounds)), float(np.median(stat))
    c = solve_noise_scale(z, prior, R, cfg.target, cfg.bounds)
    return float(np.median(c)), float(np.median(nis(z, prior + R)))


def _check_inputs(config: ByteTrackConfig, sequences: Sequence[Frames]) -> None:
    mode = config.uncertainty.measurement_noise
    if mode not in ("jacobian", "released"):
        raise UtrackError(
            f"the unlabelled fit needs a tracker whose R is the detection covariance "
            f"(uncertainty.measurement_noise 'jacobian' or 'released'), got {mode!r}"
        )
    for k, frames in enumerate(sequences):
        for frame, d in frames:
            if d.covariances is None and len(d):
                raise UtrackError(
                    f"sequence {k}, frame {frame}: detections without covariances (give them "
                    "covariances, e.g. with a model from `utrack calibrate fit`)"
                )


def fit_unlabelled_scale(
    config: ByteTrackConfig | OCSORTConfig,
    sequences: Sequence[Frames],
    *,
    selfcal: SelfCalibrationConfig | None = None,
    max_passes: int = 6,
    tolerance: float = 0.02,
    min_matches: int = MIN_MATCHES,
) -> UnlabelledFit:
    """Fit the factor for every detection covariance that makes the median NIS chi2's.

    Parameters
    ----------
    config : ByteTrackConfig
        The tracker, with ``uncertainty.measurement_noise`` ``"jacobian"`` or ``"released"``
        (e.g. ``uncertaintytrack("bytetrack", variant="calibrated")``; an OCSORTConfig is
        refused: OC-SORT has no covariance_scale hook); its
        ``covariance_scale`` is ignored (the fit probes the matches itself).
    sequences : sequence of sequences of (int, Detections)
        Each sequence's frames in increasing order (as :func:`~utrack_core.io.iter_frames`
        yields them); every detection carries a covariance (xyxy, pixels²). Read once per pass.
    selfcal : SelfCalibrationConfig, keyword-only, optional
        Selection rule, target, bounds and statistic, as for the online estimator.
    max_passes : int, keyword-only
        Tracker runs at most (each with the covariances times the current ``c``; with
        ``"innovation"`` each pass takes half its step in ``log c``, as the prior moves too).
    tolerance : float, keyword-only
        Stop when a pass changes ``c`` by less than this factor (0.02: 2 %).
    min_matches : int, keyword-only
        Fewest confident matches a pass needs.

    Returns
    -------
    UnlabelledFit

    Raises
    ------
    UtrackError
        A tracker that is not ByteTrack or ignores the covariances, detections without
        covariances, fewer than `min_matches` confident matches, or a scale at its bound
        (no ``c`` in ``selfcal.bounds`` reaches the target: with ``"innovation"``, the
        process noise alone explains the innovations).
    """
    cfg = SelfCalibrationConfig() if selfcal is None else selfcal
    if max_passes < 1 or not tolerance > 0:
        raise UtrackError(f"need max_passes >= 1 and tolerance > 0, got {max_passes}, {tolerance}")
    if not isinstance(config, ByteTrackConfig):
        raise UtrackError(
            f"the unlabelled fit runs ByteTrack (the tracker with the online scale), got a "
            f"{type(config).__name__}"
        )
    _check_inputs(config, sequences)
    config = dataclasses.replace(
        config, uncertainty=dataclasses.replace(config.uncertainty, covariance_scale="fixed")
    )
    scale, scales, medians, n = 1.0, [], [], 0
    for _ in range(max_passes):
        z, prior, R = _collect(config, sequences, scale, cfg)
        n = len(z)
        if n < min_matches:
            raise UtrackError(
                f"only {n} confident matches (score > {cfg.min_score:g}, IoU >= "
                f"{cfg.min_iou:g} with the prediction) in {len(sequences)} sequence(s); need at "
                f"least {min_matches} to fit a scale (give more frames or sequences)"
            )
        step, median = _median_scale(z, prior, R, cfg)
        medians.append(median)
        _check_bounds(step, cfg, scale, median)
        # Half steps in log c for the innovation NIS: the prior follows c, and a full step
        # overshoots (synthetic stream of the tests: 0.013, 0.24, 0.10, 0.16).
        scale *= step if cfg.statistic == "measurement" else math.sqrt(step)
        scales.append(scale)
        if abs(math.log(step)) < math.log1p(tolerance):
            break
    return UnlabelledFit(scale, n, tuple(scales), medians[0], medians[-1], cfg.statistic)


def _check_bounds(step: float, cfg: SelfCalibrationConfig, scale: float, median: float) -> None:
    lo, hi = cfg.bounds
    if lo * (1 + 1e-6) < step < hi * (1 - 1e-6):
        return
    why = (
        "the tracker's process noise alone explains the innovations; use the 'measurement' "
        "statistic (--statistic measurement)"
        if cfg.statistic == "innovation" and step <= lo * (1 + 1e-6)
        else "check that the detections' covariances are in pixels squared"
    )
    raise UtrackError(
        f"no scale in [{lo * scale:g}, {hi * scale:g}] brings the median {cfg.statistic} NIS "
        f"({median:.4g} at scale {scale:g}) to {cfg.target:.4g}: {why}"
    )


def scale_model(model: CovarianceModel, scale: float) -> CovarianceModel:
    """Return `model` with every covariance times `scale`.

    Exact for the two baselines; for :class:`HeteroscedasticModel` the log-standard
    deviations move by ``log(scale) / 2`` and the bias by ``sqrt(scale)`` (the covariance
    is the second moment ``D C D + mu mu^T``), and so do the ranges their predictions are
    clipped to (``bias_range``, ``log_std_range``); exact except where the standard
    deviation meets :data:`~.model.LOG_STD_RANGE` and for the 1e-4 px² variance floor.

    Parameters
    ----------
    model : CovarianceModel
        A fitted or loaded model.
    scale : float
        Positive, finite factor.

    Returns
    -------
    CovarianceModel
        Of the same kind, with the same fit range.
    """
    if not (math.isfinite(scale) and scale > 0):
        raise UtrackError(f"scale must be a finite positive number, got {scale!r}")
    if isinstance(model, ConstantCovarianceModel):
        return ConstantCovarianceModel(model.covariance * scale)
    if isinstance(model, SizeProportionalModel):
        return SizeProportionalModel(model.normalised_covariance * scale)
    if isinstance(model, HeteroscedasticModel):
        shift, root = 0.5 * math.log(scale), math.sqrt(scale)
        beta = model.beta.copy()
        beta[0] += shift  # the intercept row: every coordinate's log-std
        # the clip's ranges move with the predictions, or they would undo part of the scale
        bias = None if model.bias_range is None else model.bias_range * root
        log_std = None if model.log_std_range is None else model.log_std_range + shift
        return dataclasses.replace(model, alpha=model.alpha * root, beta=beta,
                                   bias_range=bias, log_std_range=log_std)
    raise UtrackError(f"cannot rescale a {type(model).__name__}")
