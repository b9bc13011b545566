"""Learned box covariances for deterministic detectors.

A detector's box error ``e = gt - det`` (pixels, over ``x1, y1, x2, y2``) is modelled,
in units of the box size ``s = (w, h, w, h)``, as a heteroscedastic Gaussian

``e / s  ~  N(mu(f), D(f) C D(f))``,  ``D(f) = diag(exp(f @ beta))``,  ``mu(f) = f @ alpha``

with ``f`` the standardised inference-time features of :mod:`.features` (plus an
intercept), ``beta`` a log-standard-deviation regression per coordinate, ``alpha`` a bias
regression and ``C`` a constant 4x4 correlation matrix. Because the tracker keeps the
detector's box as the mean, the covariance a model assigns is the second moment about the
detection: ``S = diag(s) (D C D + mu mu^T) diag(s)``, symmetric positive definite by
construction.

Fitting is pure NumPy: ridge least squares for ``alpha``, then Newton's method on the
(convex) Gaussian negative log-likelihood of each coordinate for ``beta``, then the
correlation of the standardised residuals for ``C``.

Two simple baselines share the interface: :class:`ConstantCovarianceModel` (one pixel
covariance for every box) and :class:`SizeProportionalModel` (one covariance in box-size
units). Models are saved as small JSON files (``docs/calibration.md``).
"""

from __future__ import annotations

import errno
import json
import os
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .._typing import BoolArray, FloatArray
from ..errors import UtrackError, os_error_reason
from .domain import FitRange, read_array
from .features import FEATURE_NAMES, detection_features

__all__ = [
    "MODEL_FORMAT",
    "ConstantCovarianceModel",
    "CovarianceModel",
    "HeteroscedasticModel",
    "SizeProportionalModel",
    "fit_model",
    "fitted_min_score",
    "load_model",
]

#: Format tag written in every model file.
MODEL_FORMAT = "utrack-covariance-model"
MODEL_VERSION = 1
#: Log-std (in box-size units) is clipped to this range when predicting: 0.1 % .. 200 %.
LOG_STD_RANGE = (float(np.log(1e-3)), float(np.log(2.0)))
#: Variance floor in pixels squared, so tiny boxes still get a positive-definite covariance.
MIN_VARIANCE_PX = 1e-4


def _size_scale(boxes: FloatArray) -> FloatArray:
    w = np.maximum(boxes[:, 2] - boxes[:, 0], 1e-3)
    h = np.maximum(boxes[:, 3] - boxes[:, 1], 1e-3)
    return np.stack([w, h, w, h], axis=1)


def _floor(cov: FloatArray) -> FloatArray:
    cov = 0.5 * (cov + cov.swapaxes(1, 2))
    idx = np.arange(4)
    cov[:, idx, idx] += MIN_VARIANCE_PX
    return cov


class CovarianceModel:
    """Interface of a covariance model: box covariances from detector outputs."""

    kind: ClassVar[str] = ""

    def predict(
        self, boxes: FloatArray, scores: FloatArray, image_size: tuple[float, float]
    ) -> FloatArray:
        """Covariances of one frame's detections.

        Parameters
        ----------
        boxes : ndarray of float64, shape (N, 4)
            All detections of the frame, xyxy pixels.
        scores : ndarray of float64, shape (N,)
            Their scores in [0, 1].
        image_size : (width, height)
            Image size in pixels.

        Returns
        -------
        ndarray of float64, shape (N, 4, 4)
            Symmetric positive-definite covariances over ``(x1, y1, x2, y2)``, pixels².
        """
        if len(boxes) == 0:
            return np.zeros((0, 4, 4))
        return self.covariance_from_features(detection_features(boxes, scores, image_size), boxes)

    def covariance_from_features(self, features: FloatArray, boxes: FloatArray) -> FloatArray:
        """Covariances (N, 4, 4) from precomputed features (N, F) and boxes (N, 4)."""
        raise NotImplementedError

    def clipped(self, features: FloatArray) -> BoolArray:
        """Which detections (N,) of `features` (N, F) get a clipped prediction: none here."""
        return np.zeros(len(features), dtype=bool)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (without the format header)."""
        raise NotImplementedError

    def save(self, path: str | os.PathLike[str], *, metadata: dict[str, Any] | None = None) -> None:
        """Write the model as JSON, atomically.

        Parameters
        ----------
        path : str or PathLike
            Output file.
        metadata : dict, optional
            Free-form provenance (training data, split, command) stored with the model.
        """
        from ..io.atomic import atomic_write

        doc = {"format": MODEL_FORMAT, "version": MODEL_VERSION, "kind": self.kind}
        doc.update(self.to_dict())
        doc["metadata"] = metadata or {}
        with atomic_write(path) as fh:
            json.dump(doc, fh, indent=1)
            fh.write("\n")


@dataclass(frozen=True)
class ConstantCovarianceModel(CovarianceModel):
    """The same pixel covariance for every detection (baseline).

    Attributes
    ----------
    covariance : ndarray of float64, shape (4, 4)
        Second moment of the training errors, pixels².
    """

    covariance: FloatArray
    kind: ClassVar[str] = "constant"

    @classmethod
    def fit(cls, errors: FloatArray) -> ConstantCovarianceModel:
        """Fit from pixel errors ``gt - det`` of shape (K, 4)."""
        return cls(errors.T @ errors / max(len(errors), 1))

    def covariance_from_features(self, features: FloatArray, boxes: FloatArray) -> FloatArray:
        """See :meth:`CovarianceModel.covariance_from_features` (features unused)."""
        return _floor(np.broadcast_to(self.covariance, (len(boxes), 4, 4)).copy())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"covariance": self.covariance.tolist()}


@dataclass(frozen=True)
class SizeProportionalModel(CovarianceModel):
    """A covariance proportional to the box size (baseline): ``diag(s) M diag(s)``.

    Attributes
    ----------
    normalised_covariance : ndarray of float64, shape (4, 4)
        Second moment of the errors divided by ``(w, h, w, h)``.
    """

    normalised_covariance: FloatArray
    kind: ClassVar[str] = "size_proportional"

    @classmethod
    def fit(cls, errors: FloatArray, boxes: FloatArray) -> SizeProportionalModel:
        """Fit from pixel errors (K, 4) and the detection boxes (K, 4)."""
        r = errors / _size_scale(boxes)
        return cls(r.T @ r / max(len(r), 1))

    def covariance_from_features(self, features: FloatArray, boxes: FloatArray) -> FloatArray:
        """See :meth:`CovarianceModel.covariance_from_features` (features unused)."""
        s = _size_scale(boxes)
        return _floor(s[:, :, None] * self.normalised_covariance[None] * s[:, None, :])

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"normalised_covariance": self.normalised_covariance.tolist()}


@dataclass(frozen=True)
class HeteroscedasticModel(CovarianceModel):
    """Feature-dependent Gaussian error model (the module docstring gives the form).

    Attributes
    ----------
    feature_names : tuple of str
        Feature columns (see :data:`~.features.FEATURE_NAMES`).
    feature_mean, feature_std : ndarray of float64, shape (F,)
        Standardisation of the features (from the training data).
    alpha : ndarray of float64, shape (F + 1, 4)
        Bias regression (intercept first), box-size units.
    beta : ndarray of float64, shape (F + 1, 4)
        Log-standard-deviation regression (intercept first).
    correlation : ndarray of float64, shape (4, 4)
        Correlation of the standardised residuals.
    fit_range : FitRange or None
        Central range of each feature over the fit data, for the domain check of
        :func:`~.apply.apply_model` (:mod:`.domain`); None for a model file written before
        fit ranges were stored (no check). Never used by the covariances.
    bias_range, log_std_range : ndarray of float64, shape (2, 4), or None
        Lowest (row 0) and highest (row 1) bias and log standard deviation per coordinate
        that the regressions give on the fit data. Predictions are clipped to them: the
        log-linear regressions are not extrapolated beyond what the model saw. Without
        the clip, a box unlike any fitted one (say at an image border that no fitted box
        touched) can get standard deviations at both ends of :data:`LOG_STD_RANGE` at
        once, i.e. a nearly singular covariance that makes a Kalman update jump by
        hundreds of pixels (docs/calibration.md, "Extrapolation"). None (a model file
        written before they were stored): no clip, the earlier predictions.
    """

    feature_names: tuple[str, ...]
    feature_mean: FloatArray
    feature_std: FloatArray
    alpha: FloatArray
    beta: FloatArray
    correlation: FloatArray
    fit_range: FitRange | None = None
    bias_range: FloatArray | None = None
    log_std_range: FloatArray | None = None
    kind: ClassVar[str] = "heteroscedastic"

    def design(self, features: FloatArray) -> FloatArray:
        """Standardised design matrix (N, F + 1) with an intercept column."""
        z = (features - self.feature_mean) / self.feature_std
        return np.column_stack([np.ones(len(z)), z])

    def _regressions(self, features: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Unclipped bias and log standard deviation (N, 4) each, box-size units."""
        X = self.design(features)
        return X @ self.alpha, X @ self.beta

    def normalised_moments(self, features: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Bias (N, 4) and standard deviations (N, 4) in box-size units."""
        mu, log_std = self._regressions(features)
        if self.bias_range is not None:
            mu = np.clip(mu, self.bias_range[0], self.bias_range[1])
        if self.log_std_range is not None:
            log_std = np.clip(log_std, self.log_std_range[0], self.log_std_range[1])
        std = np.exp(np.clip(log_std, *LOG_STD_RANGE))
        return mu, std

    def clipped(self, features: FloatArray) -> BoolArray:
        """Which detections the clip binds on, i.e. where the regressions would extrapolate.

        Parameters
        ----------
        features : ndarray of float64, shape (N, F)
            As for :meth:`covariance_from_features`.

        Returns
        -------
        ndarray of bool, shape (N,)
            True where the unclipped bias or log standard deviation of some coordinate lies
            outside :attr:`bias_range` / :attr:`log_std_range` (or :data:`LOG_STD_RANGE`,
            which binds on every model) by more than 1e-9. The domain check counts them
            (:class:`~.domain.DomainReport.clipped`).
        """
        mu, log_std = self._regressions(features)
        tol = 1e-9  # the fit data's extremes lie on the bounds, up to rounding

        def beyond(x: FloatArray, lo: Any, hi: Any) -> BoolArray:
            out: BoolArray = ((x < lo - tol) | (x > hi + tol)).any(axis=1)
            return out

        out = beyond(log_std, *LOG_STD_RANGE)
        if self.bias_range is not None:
            out |= beyond(mu, *self.bias_range)
        if self.log_std_range is not None:
            out |= beyond(log_std, *self.log_std_range)
        return out

    def covariance_from_features(self, features: FloatArray, boxes: FloatArray) -> FloatArray:
        """See :meth:`CovarianceModel.covariance_from_features`."""
        mu, std = self.normalised_moments(features)
        s = _size_scale(boxes)
        d = std * s
        m = mu * s
        cov = d[:, :, None] * self.correlation[None] * d[:, None, :] + m[:, :, None] * m[:, None, :]
        return _floor(cov)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {
            "feature_names": list(self.feature_names),
            "feature_mean": self.feature_mean.tolist(),
            "feature_std": self.feature_std.tolist(),
            "alpha": self.alpha.tolist(),
            "beta": self.beta.tolist(),
            "correlation": self.correlation.tolist(),
            **({"fit_range": self.fit_range.to_dict()} if self.fit_range is not None else {}),
            **({"bias_range": self.bias_range.tolist()} if self.bias_range is not None else {}),
            **({"log_std_range": self.log_std_range.tolist()}
               if self.log_std_range is not None else {}),
        }


def _fit_log_std(X: FloatArray, r: FloatArray, ridge: float, max_iter: int = 100) -> FloatArray:
    """Newton's method for ``min sum(theta + r^2 exp(-2 theta) / 2) + ridge/2 |beta|^2``.

    ``theta = X beta``; the objective is convex in beta. The intercept is not penalised.
    """
    n, p = X.shape
    beta = np.zeros(p)
    beta[0] = 0.5 * np.log(max(float(np.mean(r**2)), 1e-12))
    pen = np.full(p, ridge * n)
    pen[0] = 0.0
    r2 = r**2

    def objective(b: FloatArray) -> float:
        t = X @ b
        return float(np.sum(t + 0.5 * r2 * np.exp(-2 * t)) + 0.5 * np.sum(pen * b**2))

    current = objective(beta)
    for _ in range(max_iter):
        t = X @ beta
        q = r2 * np.exp(-2 * t)
        grad = X.T @ (1.0 - q) + pen * beta
        hess = (X * (2.0 * q)[:, None]).T @ X + np.diag(pen) + 1e-9 * np.eye(p)
        step = np.linalg.solve(hess, grad)
        size = 1.0
        while size > 1e-6:
            cand = beta - size * step
            value = objective(cand)
            if value <= current:
                break
            size *= 0.5
        else:
            break
        gain = current - value
        beta, current = cand, value
        if gain < 1e-10 * max(abs(current), 1.0):
            break
    return beta


def fit_model(
    features: FloatArray, errors: FloatArray, boxes: FloatArray, *, ridge: float = 1e-3
) -> HeteroscedasticModel:
    """Fit the heteroscedastic model from matched detections.

    Parameters
    ----------
    features : ndarray of float64, shape (K, F)
        :func:`~.features.detection_features` rows of the matched detections.
    errors : ndarray of float64, shape (K, 4)
        ``gt - det`` corner errors in pixels.
    boxes : ndarray of float64, shape (K, 4)
        The matched detection boxes (for the size normalisation).
    ridge : float, keyword-only
        Ridge penalty per sample on the (standardised) non-intercept coefficients.

    Returns
    -------
    HeteroscedasticModel
        With its :class:`~.domain.FitRange` computed from `features`.

    Raises
    ------
    UtrackError
        With fewer matched pairs than ``4 * (F + 1)``, or non-finite inputs.
    """
    k, f = features.shape
    if errors.shape != (k, 4) or boxes.shape != (k, 4):
        raise UtrackError(
            f"need errors and boxes of shape ({k}, 4), got {errors.shape}, {boxes.shape}"
        )
    if k < 4 * (f + 1):
        raise UtrackError(f"need at least {4 * (f + 1)} matched detections to fit, got {k}")
    if not (np.isfinite(features).all() and np.isfinite(errors).all()):
        raise UtrackError("features and errors must be finite")
    mean = features.mean(axis=0)
    std = features.std(axis=0)
    std = np.where(std > 1e-9, std, 1.0)
    X = np.column_stack([np.ones(k), (features - mean) / std])
    r = errors / _size_scale(boxes)
    pen = np.full(f + 1, ridge * k)
    pen[0] = 0.0
    alpha = np.linalg.solve(X.T @ X + np.diag(pen) + 1e-9 * np.eye(f + 1), X.T @ r)
    fitted_mu = X @ alpha
    resid = r - fitted_mu
    beta = np.column_stack([_fit_log_std(X, resid[:, j], ridge) for j in range(4)])
    fitted_log_std = X @ beta  # also the range predictions are clipped to
    zs = resid / np.exp(fitted_log_std)
    corr = np.corrcoef(zs.T)
    corr = 0.5 * (corr + corr.T)
    np.fill_diagonal(corr, 1.0)
    evals, evecs = np.linalg.eigh(corr)
    corr = (evecs * np.maximum(evals, 1e-6)) @ evecs.T  # keep it positive definite
    dn = np.sqrt(np.diag(corr))
    corr = corr / dn[:, None] / dn[None, :]
    return HeteroscedasticModel(
        feature_names=FEATURE_NAMES,
        feature_mean=mean,
        feature_std=std,
        alpha=alpha,
        beta=beta,
        correlation=corr,
        fit_range=FitRange.from_features(features),
        bias_range=np.stack([fitted_mu.min(axis=0), fitted_mu.max(axis=0)]),
        log_std_range=np.stack([fitted_log_std.min(axis=0), fitted_log_std.max(axis=0)]),
    )


def load_model(path: str | os.PathLike[str]) -> CovarianceModel:
    """Read a model written by :meth:`CovarianceModel.save`.

    Parameters
    ----------
    path : str or PathLike
        A JSON model file.

    Returns
    -------
    CovarianceModel
        A :class:`HeteroscedasticModel`, :class:`ConstantCovarianceModel` or
        :class:`SizeProportionalModel`.

    Raises
    ------
    UtrackError
        When the file is not a model file of a known version, or is malformed.
    """
    p = os.fspath(path)
    doc = _read_document(p)
    kind = doc.get("kind")
    if kind == ConstantCovarianceModel.kind:
        return ConstantCovarianceModel(_read_psd(doc, "covariance", p))
    if kind == SizeProportionalModel.kind:
        return SizeProportionalModel(_read_psd(doc, "normalised_covariance", p))
    if kind == HeteroscedasticModel.kind:
        names = doc.get("feature_names")
        if names != list(FEATURE_NAMES):
            raise UtrackError(
                f"{p}: feature_names {names!r} differ from this version's {list(FEATURE_NAMES)}"
            )
        f = len(FEATURE_NAMES)
        std = read_array(doc, "feature_std", (f,), p)
        if not (std > 0).all():  # a zero would give inf features and NaN covariances
            raise UtrackError(f"{p}: 'feature_std' must be positive, got {std.min():g}")
        return HeteroscedasticModel(
            feature_names=FEATURE_NAMES,
            feature_mean=read_array(doc, "feature_mean", (f,), p),
            feature_std=std,
            alpha=read_array(doc, "alpha", (f + 1, 4), p),
            beta=read_array(doc, "beta", (f + 1, 4), p),
            correlation=_read_psd(doc, "correlation", p),
            fit_range=FitRange.from_dict(doc["fit_range"], p) if "fit_range" in doc else None,
            bias_range=_read_range(doc, "bias_range", p),
            log_std_range=_read_range(doc, "log_std_range", p),
        )
    raise UtrackError(f"{p}: unknown model kind {kind!r}")


def _read_range(doc: dict[str, Any], key: str, path: str) -> FloatArray | None:
    """Read an optional (2, 4) ``[low; high]`` entry; None when the file has none."""
    if key not in doc:
        return None
    arr = read_array(doc, key, (2, 4), path)
    if not (arr[0] <= arr[1]).all():
        raise UtrackError(f"{path}: {key!r} must have row 0 (low) <= row 1 (high)")
    return arr


def fitted_min_score(path: str | os.PathLike[str]) -> float | None:
    """Return the score threshold a model file was fitted with (``metadata.min_score``).

    ``utrack calibrate fit`` records it; the fit never saw lower-scoring detections, so
    ``apply`` uses it as its default ``--min-score``.

    Parameters
    ----------
    path : str or PathLike
        A JSON model file.

    Returns
    -------
    float or None
        In [0, 1]; None when the file records none (a model saved by the library without
        metadata, or by hand).

    Raises
    ------
    UtrackError
        When the file is not a model file, or its ``min_score`` is not a number in [0, 1].
    """
    p = os.fspath(path)
    meta = _read_document(p).get("metadata")
    if not isinstance(meta, dict) or meta.get("min_score") is None:
        return None
    value = meta["min_score"]
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= 1:
        raise UtrackError(f"{p}: metadata 'min_score' must be a number in [0, 1], got {value!r}")
    return float(value)


def _read_document(p: str) -> dict[str, Any]:
    """Read a model file's JSON object, its format and version checked."""
    try:
        with open(p, encoding="utf-8") as fh:
            doc = json.load(fh)
    except OSError as exc:
        hint = " (write one with `utrack calibrate fit`)" if exc.errno == errno.ENOENT else ""
        raise UtrackError(
            f"{p}: cannot read a covariance model: {os_error_reason(exc)}{hint}"
        ) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UtrackError(f"{p}: cannot read a covariance model: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != MODEL_FORMAT:
        raise UtrackError(f"{p}: not a {MODEL_FORMAT} file")
    if doc.get("version") != MODEL_VERSION:
        raise UtrackError(
            f"{p}: unsupported model version {doc.get('version')!r} (expected {MODEL_VERSION})"
        )
    return doc


#: Relative tolerance of the symmetry and eigenvalue checks of a model file's 4x4 matrices.
PSD_TOLERANCE = 1e-9


def _read_psd(doc: dict[str, Any], key: str, p: str) -> FloatArray:
    """``doc[key]`` as a symmetric positive semi-definite 4x4 matrix, else a UtrackError.

    Checked at load so that a hand-edited file is refused naming itself, not later as an
    invalid covariance of some detection.
    """
    m = read_array(doc, key, (4, 4), p)
    scale = max(float(np.abs(m).max()), 1e-300)
    smallest = float(np.linalg.eigvalsh(0.5 * (m + m.T)).min())
    if np.abs(m - m.T).max() > PSD_TOLERANCE * scale or smallest < -PSD_TOLERANCE * scale:
        raise UtrackError(
            f"{p}: {key!r} must be a symmetric positive semi-definite 4x4 matrix (smallest "
            f"eigenvalue {smallest:.3g}); refit the model with utrack calibrate fit"
        )
    return m
