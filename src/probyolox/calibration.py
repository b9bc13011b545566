"""Post-hoc covariance calibration: variance scales fitted on matched detections.

A detector's covariances can be right in shape but wrong in size (the Sample-IoU term
pulls them narrow, errors are heavier-tailed than a Gaussian). The fix that needs no
retraining is a scale: ``C' = D C D`` with ``D = diag(sqrt(s_x1), sqrt(s_y1), sqrt(s_x2),
sqrt(s_y2))``, fitted once on training frames (detections matched to their ground truth),
stored in the checkpoint (``metadata["covariance_calibration"]``) and applied to every
output covariance by :class:`~probyolox.Detector` (``PostprocessConfig.covariance_scale``).
Box means and scores are untouched, so AP does not change.

Fitting methods (:func:`fit_covariance_calibration`), with residuals ``r = target - mean``
and precisions ``P = C^-1``:

* ``"nll"``: maximum likelihood. One scale: ``s = mean(r' P r) / 4`` exactly. Per
  coordinate: with ``u = 1 / sqrt(s)`` the Gaussian NLL is ``-N sum log u_i + u' A u / 2``
  plus constants, ``A = sum_n (r_n r_n') * P_n`` (element-wise product), which is convex in
  ``u > 0``; Newton's method solves ``A u = N / u``.
* ``"coverage"``: the scale that puts a fraction `prob` of the fitted ground-truth corners
  inside their `prob` ellipses (the quantile of the corner Mahalanobis distances over the
  chi-square quantile with 2 degrees of freedom, ``-2 log(1 - prob)``); per coordinate, the
  same with each coordinate's 1-D standardised residual (chi-square, 1 degree of freedom).

Scaling every member of a fusion cluster by the same ``D`` does not commute with the fusion
of the means, so the scale is applied to the *output* covariances (after fusion and the
rescale to the original image, which is diagonal too and commutes with ``D``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .errors import CheckpointError, ConfigError

__all__ = [
    "CALIBRATION_KEY",
    "CalibrationMethod",
    "CovarianceCalibration",
    "check_covariance_scale",
    "fit_covariance_calibration",
]

#: Checkpoint metadata entry holding a :class:`CovarianceCalibration`.
CALIBRATION_KEY = "covariance_calibration"

#: How a covariance scale is fitted: maximum likelihood (NLL) or matching the 95 % coverage.
CalibrationMethod = Literal["nll", "coverage"]
_NEWTON_STEPS = 50


def check_covariance_scale(value: Any, where: str) -> tuple[float, float, float, float]:
    """Four finite positive variance multipliers, or a :class:`ConfigError` naming `where`."""
    try:
        scale = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"{where} must be 4 positive numbers, got {value!r}") from None
    if len(scale) != 4 or not all(math.isfinite(v) and v > 0 for v in scale):
        raise ConfigError(f"{where} must be 4 finite numbers > 0, got {value!r}")
    return scale


@dataclass(frozen=True)
class CovarianceCalibration:
    """Variance multipliers of the output covariances.

    Attributes
    ----------
    scale : (float, float, float, float)
        Multipliers ``s`` of the variances of ``(x1, y1, x2, y2)``; covariances become
        ``C_ij sqrt(s_i s_j)``. Four equal values for a single scale.
    method : {"nll", "coverage"}
        How it was fitted.
    per_coordinate : bool
        Four scales (True) or one.
    num_pairs : int
        Matched (detection, ground truth) pairs it was fitted on.
    prob : float
        Ellipse mass of the ``"coverage"`` method (recorded for both).
    fitted_on : str
        Free-text provenance (sequence, frames, model).
    """

    scale: tuple[float, float, float, float]
    method: CalibrationMethod
    per_coordinate: bool
    num_pairs: int
    prob: float = 0.95
    fitted_on: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", check_covariance_scale(self.scale, "scale"))
        if self.method not in ("nll", "coverage"):
            raise ConfigError(f"method must be 'nll' or 'coverage', got {self.method!r}")

    def apply(self, covariances: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Scaled copies of covariances of shape ``(N, 4, 4)`` (pixels squared)."""
        cov = np.asarray(covariances, dtype=np.float64)
        if cov.ndim != 3 or cov.shape[1:] != (4, 4):
            raise ValueError(f"covariances must have shape (N, 4, 4), got {cov.shape}")
        d = np.sqrt(np.asarray(self.scale, dtype=np.float64))
        out: npt.NDArray[np.float64] = cov * (d[:, None] * d[None, :])
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-like mapping (what the checkpoint stores)."""
        return {
            "scale": list(self.scale),
            "method": self.method,
            "per_coordinate": self.per_coordinate,
            "num_pairs": self.num_pairs,
            "prob": self.prob,
            "fitted_on": self.fitted_on,
        }

    @classmethod
    def from_mapping(cls, data: Any, where: str = "checkpoint") -> CovarianceCalibration:
        """Read :meth:`to_dict` output back; a malformed entry raises CheckpointError."""
        if not isinstance(data, Mapping):
            raise CheckpointError(f"{where}: {CALIBRATION_KEY} must be a mapping, got {data!r}")
        try:
            return cls(
                scale=data["scale"],
                method=data["method"],
                per_coordinate=bool(data["per_coordinate"]),
                num_pairs=int(data["num_pairs"]),
                prob=float(data.get("prob", 0.95)),
                fitted_on=str(data.get("fitted_on", "")),
            )
        except KeyError as exc:
            raise CheckpointError(f"{where}: {CALIBRATION_KEY} lacks {exc}") from None
        except (ConfigError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{where}: {CALIBRATION_KEY}: {exc}") from None


def _inputs(
    means: npt.ArrayLike, covariances: npt.ArrayLike, targets: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    mu = np.asarray(means, dtype=np.float64)
    cov = np.asarray(covariances, dtype=np.float64)
    z = np.asarray(targets, dtype=np.float64)
    n = mu.shape[0] if mu.ndim == 2 else -1
    if mu.shape != (n, 4) or z.shape != (n, 4) or cov.shape != (n, 4, 4):
        raise ValueError(
            "means and targets must have shape (N, 4) and covariances (N, 4, 4), got "
            f"{mu.shape}, {z.shape}, {cov.shape}"
        )
    if n < 1:
        raise ValueError("no matched pairs to fit a calibration on")
    for name, arr in (("means", mu), ("covariances", cov), ("targets", z)):
        bad = ~np.isfinite(arr.reshape(n, -1)).all(axis=1)
        if bad.any():
            raise ValueError(f"{name} row {int(np.flatnonzero(bad)[0])} is not finite")
    return z - mu, cov


def fit_covariance_calibration(
    means: npt.ArrayLike,
    covariances: npt.ArrayLike,
    targets: npt.ArrayLike,
    *,
    method: CalibrationMethod = "nll",
    per_coordinate: bool = False,
    prob: float = 0.95,
    fitted_on: str = "",
) -> CovarianceCalibration:
    """Fit variance multipliers on matched detections.

    Parameters
    ----------
    means : array_like, shape (N, 4)
        Predicted mean boxes, xyxy pixels.
    covariances : array_like, shape (N, 4, 4)
        Their covariances, pixels squared, positive definite.
    targets : array_like, shape (N, 4)
        The matched ground-truth boxes, xyxy pixels.
    method : {"nll", "coverage"}
        Maximum likelihood, or the `prob` quantile (see the module docstring).
    per_coordinate : bool
        Four multipliers (x1, y1, x2, y2) instead of one.
    prob : float
        Ellipse mass for ``"coverage"``.
    fitted_on : str
        Provenance recorded in the result.

    Returns
    -------
    CovarianceCalibration

    Raises
    ------
    ValueError
        Wrong shapes, no pairs, a non-finite row (its index is named), or a covariance
        that is not positive definite.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> cov = np.broadcast_to(np.eye(4), (20000, 4, 4))
    >>> r = rng.normal(size=(20000, 4)) * 2.0          # errors twice the predicted sd
    >>> cal = fit_covariance_calibration(np.zeros((20000, 4)), cov, r)
    >>> round(cal.scale[0], 1)
    4.0
    """
    if method not in ("nll", "coverage"):
        raise ConfigError(f"method must be 'nll' or 'coverage', got {method!r}")
    if not 0 < prob < 1:
        raise ConfigError(f"prob must lie in (0, 1), got {prob!r}")
    r, cov = _inputs(means, covariances, targets)
    n = r.shape[0]
    try:
        precision = np.linalg.inv(np.linalg.cholesky(cov))  # L^-1, P = L^-T L^-1
    except np.linalg.LinAlgError:
        raise ValueError("a covariance is not positive definite") from None
    precision = np.swapaxes(precision, 1, 2) @ precision
    scale: npt.NDArray[np.float64]
    if method == "nll" and not per_coordinate:
        m2 = np.einsum("ni,nij,nj->n", r, precision, r)
        scale = np.full(4, float(m2.mean()) / 4.0)
    elif method == "nll":
        a = np.einsum("ni,nj,nij->ij", r, r, precision)
        u = np.full(4, math.sqrt(4.0 * n / float(a.sum())))  # the single-scale optimum
        for _ in range(_NEWTON_STEPS):
            grad = a @ u - n / u
            step = np.linalg.solve(a + np.diag(n / u**2), grad)
            # stay inside u > 0 (the objective is convex there)
            while np.any(u - step <= 0):
                step = step / 2
            u = u - step
            if np.max(np.abs(step) / u) < 1e-12:
                break
        scale = 1.0 / u**2
    elif not per_coordinate:
        chi2 = -2.0 * math.log(1.0 - prob)
        m2 = np.concatenate(
            [
                np.einsum("ni,nij,nj->n", r[:, s], np.linalg.inv(cov[:, s, s]), r[:, s])
                for s in (np.s_[0:2], np.s_[2:4])
            ]
        )
        scale = np.full(4, float(np.quantile(m2, prob)) / chi2)
    else:
        chi2 = NormalDist().inv_cdf(0.5 + prob / 2.0) ** 2
        z2 = r**2 / np.diagonal(cov, axis1=1, axis2=2)
        scale = np.quantile(z2, prob, axis=0) / chi2
    if not np.all(np.isfinite(scale) & (scale > 0)):
        raise ValueError(f"the fit gave invalid scales {scale.tolist()} (all residuals zero?)")
    return CovarianceCalibration(
        scale=tuple(float(v) for v in scale),  # type: ignore[arg-type]
        method=method,
        per_coordinate=per_coordinate,
        num_pairs=n,
        prob=prob,
        fitted_on=fitted_on,
    )
