"""Domain check: are detections like the ones a covariance model was fitted on.

A covariance model describes one detector's errors on one domain (docs/calibration.md). Fitted
on MOT17 YOLOX-X detections and applied to another detector or dataset, it extrapolates its
regressions to features it never saw, and the covariances it gives are not calibrated. This
module stores, at fit time, the range of every feature over the fit data (:class:`FitRange`:
minimum and maximum, the 0.5 % and 99.5 % quantiles, and the fraction of fit detections
outside the quantiles), and at apply time counts the detections beyond it per feature
(:class:`DomainCheck`, additive over frames so a whole file is checked without keeping its
features). A feature is *flagged* when more than :data:`DEFAULT_THRESHOLD` of the detections
lie beyond the fit data's minimum or maximum, where the model extrapolates; the fraction
beyond the quantiles is reported as well (a softer sign of a shift; on MOT17 it reaches
13-23 % for one feature on four of seven left-out sequences, so it does not warn).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._typing import BoolArray, FloatArray
from ..errors import UtrackError
from .features import FEATURE_NAMES

__all__ = [
    "DEFAULT_THRESHOLD",
    "FIT_QUANTILES",
    "DomainCheck",
    "DomainReport",
    "DomainShiftWarning",
    "FitRange",
    "domain_report",
]

#: Quantiles of the fit data that bound a feature's fit range (0.5 % and 99.5 %).
FIT_QUANTILES = (0.005, 0.995)
#: A feature is flagged when more than this fraction of the detections lie beyond the fit
#: data's minimum or maximum (docs/calibration.md has the measured fractions).
DEFAULT_THRESHOLD = 0.05


def read_array(
    doc: dict[str, Any], key: str, shape: tuple[int, ...], path: str, *, within: str = ""
) -> FloatArray:
    """``doc[key]`` of a model file as a finite float64 array of `shape`.

    Raises :class:`UtrackError` naming `path`, `within` (e.g. ``"fit_range "``) and `key`.
    """
    try:
        arr = np.asarray(doc[key], dtype=np.float64)
    except KeyError:
        raise UtrackError(f"{path}: {within or 'model file '}lacks {key!r}") from None
    except (TypeError, ValueError):
        raise UtrackError(f"{path}: {within}{key!r} is not a numeric array") from None
    if arr.shape != shape or not np.isfinite(arr).all():
        raise UtrackError(
            f"{path}: {within}{key!r} must be a finite array of shape {shape}, got {arr.shape}"
        )
    return arr


@dataclass(frozen=True)
class FitRange:
    """Range of each feature over the data a model was fitted on.

    Attributes
    ----------
    feature_names : tuple of str
        Feature columns (:data:`~.features.FEATURE_NAMES`).
    low, high : ndarray of float64, shape (F,)
        The :data:`FIT_QUANTILES` quantiles of each feature over the fit detections.
    minimum, maximum : ndarray of float64, shape (F,)
        Extremes of each feature over the fit detections.
    outside_fraction : ndarray of float64, shape (F,)
        Fraction of the fit detections outside ``[low, high]`` (at most 0.01; less where
        values tie at a bound, e.g. ``covered_by_higher`` at 0).
    num_detections : int
        Number of fit detections.
    """

    feature_names: tuple[str, ...]
    low: FloatArray
    high: FloatArray
    minimum: FloatArray
    maximum: FloatArray
    outside_fraction: FloatArray
    num_detections: int

    @classmethod
    def from_features(cls, features: FloatArray) -> FitRange:
        """Range of the fit data's features, shape (K, F) with ``F = len(FEATURE_NAMES)``."""
        low, high = np.quantile(features, FIT_QUANTILES, axis=0)
        outside = ((features < low) | (features > high)).mean(axis=0)
        return cls(
            feature_names=FEATURE_NAMES,
            low=low,
            high=high,
            minimum=features.min(axis=0),
            maximum=features.max(axis=0),
            outside_fraction=outside,
            num_detections=int(features.shape[0]),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (the ``fit_range`` entry of a model file)."""
        return {
            "quantiles": list(FIT_QUANTILES),
            "low": self.low.tolist(),
            "high": self.high.tolist(),
            "min": self.minimum.tolist(),
            "max": self.maximum.tolist(),
            "outside_fraction": self.outside_fraction.tolist(),
            "num_detections": self.num_detections,
        }

    @classmethod
    def from_dict(cls, doc: Any, path: str) -> FitRange:
        """Read a ``fit_range`` entry; :class:`UtrackError` naming `path` if malformed."""
        f = len(FEATURE_NAMES)
        if not isinstance(doc, dict):
            raise UtrackError(f"{path}: 'fit_range' must be an object")
        if doc.get("quantiles") != list(FIT_QUANTILES):
            raise UtrackError(
                f"{path}: fit_range quantiles {doc.get('quantiles')!r} differ from this "
                f"version's {list(FIT_QUANTILES)}"
            )
        arrays = {
            key: read_array(doc, key, (f,), path, within="fit_range ")
            for key in ("low", "high", "min", "max", "outside_fraction")
        }
        n = doc.get("num_detections")
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise UtrackError(f"{path}: fit_range 'num_detections' must be a positive integer")
        return cls(
            feature_names=FEATURE_NAMES,
            low=arrays["low"],
            high=arrays["high"],
            minimum=arrays["min"],
            maximum=arrays["max"],
            outside_fraction=arrays["outside_fraction"],
            num_detections=n,
        )


@dataclass(frozen=True)
class DomainReport:
    """Per-feature fraction of detections outside a model's fit range.

    Attributes
    ----------
    fit_range : FitRange
        The model's fit range.
    below, above : ndarray of float64, shape (F,)
        Fraction of the checked detections below ``fit_range.minimum`` / above
        ``fit_range.maximum``.
    outside_quantiles : ndarray of float64, shape (F,)
        Fraction outside ``[fit_range.low, fit_range.high]`` (compare with
        ``fit_range.outside_fraction``).
    num_detections : int
        Number of detections checked.
    threshold : float
        A feature is flagged when ``below + above`` exceeds this.
    clipped : float or None
        Fraction of the checked detections whose prediction the model clipped to the range
        it gave on its fit data (:meth:`~.model.CovarianceModel.clipped`): boxes it would
        otherwise extrapolate to. Reported, never flagged: in domain it is not 0 either
        (10 % of MOT17-04's detections with the other six sequences' model). None when the
        check was not given it.
    """

    fit_range: FitRange
    below: FloatArray
    above: FloatArray
    outside_quantiles: FloatArray
    num_detections: int
    threshold: float
    clipped: float | None = None

    @property
    def outside(self) -> FloatArray:
        """Fraction beyond the fit data's minimum or maximum per feature, shape (F,)."""
        return self.below + self.above

    @property
    def flagged(self) -> tuple[str, ...]:
        """Names of the features with more than `threshold` of the detections outside."""
        names = self.fit_range.feature_names
        return tuple(n for n, o in zip(names, self.outside, strict=True) if o > self.threshold)

    def message(self) -> str:
        """One line naming the flagged features (empty when none is)."""
        flagged = set(self.flagged)
        if not flagged:
            return ""
        fr = self.fit_range
        parts = []
        for i, name in enumerate(fr.feature_names):
            if name in flagged:
                lo, hi = self.below[i], self.above[i]
                side = f"< {fr.minimum[i]:.3g}" if lo >= hi else f"> {fr.maximum[i]:.3g}"
                parts.append(f"{name} {100 * (lo + hi):.1f} % ({side})")
        clip = "" if self.clipped is None else (
            f"; {100 * self.clipped:.1f} % got a clipped covariance")
        return (
            f"of {self.num_detections} detections, these fractions lie beyond the covariance "
            f"model's fit range: {', '.join(parts)} (warning above "
            f"{100 * self.threshold:g} %){clip}; their covariances "
            "are extrapolated (within the spread the model fitted). The model is fitted per "
            "detector and domain: utrack calibrate "
            "fit on labelled sequences of this detector; without labels, rescale it (utrack "
            "calibrate fit --unlabelled) or track with uncertainty.covariance_scale=guarded "
            "(the calibrated ut-bytetrack preset's; docs/calibration.md)"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready per-feature table."""
        fr = self.fit_range
        return {
            "num_detections": self.num_detections,
            "threshold": self.threshold,
            "flagged": list(self.flagged),
            "clipped": self.clipped,
            "features": {
                name: {
                    "below_min": float(self.below[i]),
                    "above_max": float(self.above[i]),
                    "outside_quantiles": float(self.outside_quantiles[i]),
                    "fit_min": float(fr.minimum[i]),
                    "fit_max": float(fr.maximum[i]),
                    "fit_outside_quantiles": float(fr.outside_fraction[i]),
                }
                for i, name in enumerate(fr.feature_names)
            },
        }


class DomainShiftWarning(UserWarning):
    """Warning that detections lie outside a covariance model's fit range.

    Attributes
    ----------
    report : DomainReport
        The per-feature report behind the warning.
    """

    def __init__(self, report: DomainReport) -> None:
        super().__init__(report.message())
        self.report = report


class DomainCheck:
    """Running count, over frames, of detections outside a fit range.

    Parameters
    ----------
    fit_range : FitRange or None
        The model's fit range (``getattr(model, "fit_range", None)``); None (a baseline
        model, or a file written before fit ranges were stored) disables the check.
    threshold : float
        See :class:`DomainReport`.
    """

    def __init__(self, fit_range: FitRange | None, threshold: float = DEFAULT_THRESHOLD) -> None:
        if not 0.0 <= threshold <= 1.0:
            raise UtrackError(f"the domain-check threshold must be in [0, 1], got {threshold}")
        self.fit_range = fit_range
        self.threshold = threshold
        f = len(FEATURE_NAMES)
        self._below = np.zeros(f, dtype=np.int64)
        self._above = np.zeros(f, dtype=np.int64)
        self._outside_q = np.zeros(f, dtype=np.int64)
        self._count = 0
        self._clipped: int | None = None

    def add(self, features: FloatArray, clipped: BoolArray | None = None) -> None:
        """Count one frame's (or any batch's) features, shape (N, F).

        `clipped` (N,): which of them the model clipped (:meth:`~.model.CovarianceModel.
        clipped`); give it on every call or on none.
        """
        if clipped is not None and np.shape(clipped) != (len(features),):
            raise UtrackError(f"clipped must have shape ({len(features)},), one flag per "
                              f"detection of features, got {np.shape(clipped)}")
        if self.fit_range is None or len(features) == 0:
            return
        if clipped is not None:
            self._clipped = (self._clipped or 0) + int(np.count_nonzero(clipped))
        fr = self.fit_range
        self._below += (features < fr.minimum).sum(axis=0)
        self._above += (features > fr.maximum).sum(axis=0)
        self._outside_q += ((features < fr.low) | (features > fr.high)).sum(axis=0)
        self._count += len(features)

    def report(self) -> DomainReport | None:
        """Return the report so far; None when the check is disabled or nothing was counted."""
        if self.fit_range is None or self._count == 0:
            return None
        return DomainReport(
            fit_range=self.fit_range,
            below=self._below / self._count,
            above=self._above / self._count,
            outside_quantiles=self._outside_q / self._count,
            num_detections=self._count,
            threshold=self.threshold,
            clipped=None if self._clipped is None else self._clipped / self._count,
        )

    def warn(self, stacklevel: int = 3) -> DomainReport | None:
        """:meth:`report`, issuing a :class:`DomainShiftWarning` when a feature is flagged."""
        rep = self.report()
        if rep is not None and rep.flagged:
            warnings.warn(DomainShiftWarning(rep), stacklevel=stacklevel)
        return rep


def domain_report(
    fit_range: FitRange | None, features: FloatArray, *, threshold: float = DEFAULT_THRESHOLD,
    clipped: BoolArray | None = None,
) -> DomainReport | None:
    """Per-feature fraction of `features` (N, F) outside `fit_range` (None: no check).

    `clipped` (N,), optional: which of them the model clipped (``model.clipped(features)``).
    """
    check = DomainCheck(fit_range, threshold)
    check.add(features, clipped)
    return check.report()
