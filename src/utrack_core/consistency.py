"""Filter consistency without labels: NIS of matched pairs and a self-calibrating R scale.

A Kalman filter is consistent when the normalised innovation squared (NIS) of a correct
match, ``z^T S^-1 z`` with ``z`` the innovation and ``S = H P H^T + R``, is chi-square with
``m`` degrees of freedom (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to
Tracking and Navigation*, 2001, sec. 5.4). A covariance model fitted on another detector,
or an over- or under-confident probabilistic detector, gives R of the wrong scale; the
tracker sees it in its own innovations, with no labels.

:class:`OnlineNoiseScale` estimates one factor ``c`` for the detector's R from confident
matches, causally: per match it solves ``z^T (H P H^T + c R)^-1 z = q`` for ``c`` exactly
(so the process noise inside ``P`` is not mistaken for R), takes the median over the frame's
matches and smooths its logarithm over time. With ``q`` the chi-square *median* the
frame's median is the ``c`` at which half the matches' NIS lie below the median of
chi2(m) (each NIS falls monotonically in ``c``): robust to the few wrong matches, which
have huge NIS. The filter's ``P`` itself depends on ``c`` (it was updated with ``c R``), so
this is a fixed-point iteration; it settles because ``c`` changes slowly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ._typing import FloatArray
from .errors import UtrackError

__all__ = [
    "CHI2_4DOF_MEDIAN",
    "GUARD",
    "OnlineNoiseScale",
    "SelfCalibrationConfig",
    "nees",
    "nis",
    "solve_noise_scale",
]

#: Median of chi-square with 4 degrees of freedom, the solution ``x`` of
#: ``exp(-x/2) (1 + x/2) = 1/2`` (scipy.stats.chi2.ppf(0.5, 4) = 3.356694).
CHI2_4DOF_MEDIAN = 3.3566939800333224

#: ``covariance_scale="guarded"``'s :attr:`SelfCalibrationConfig.guard`: the reading a
#: calibrated R may give, ``2 (1 - rho)`` for MOT17's box-error persistence rho = 0.87
#: (0.26; the in-domain estimate there is 0.255), rounded to 1/4. Chosen on MOT17 only.
GUARD = 0.25


def nis(z: FloatArray, S: FloatArray) -> FloatArray:
    """Normalised innovation squared ``z^T S^-1 z`` of each pair.

    Parameters
    ----------
    z : ndarray, shape (K, m)
        Innovations (measurement minus predicted measurement).
    S : ndarray, shape (K, m, m)
        Innovation covariances ``H P H^T + R``, symmetric positive definite.

    Returns
    -------
    ndarray, shape (K,)
        ``z_k^T S_k^-1 z_k``; chi2(m) for a consistent filter.

    Examples
    --------
    >>> nis(np.array([[2.0, 0.0]]), np.array([np.eye(2) * 4.0])).tolist()
    [1.0]
    """
    z = np.asarray(z, dtype=np.float64)
    sol = np.linalg.solve(S, z[..., None])[..., 0]
    out: FloatArray = np.einsum("ki,ki->k", z, sol)
    return out


def nees(estimate: FloatArray, covariance: FloatArray, truth: FloatArray) -> FloatArray:
    """Normalised estimation error squared ``e^T P^-1 e``, ``e = truth - estimate``, per pair.

    With ground truth, the filter's *posterior* is consistent when the NEES of its state
    estimates is chi2(m) (Bar-Shalom et al., sec. 5.4): for a tracked box, the track's
    posterior box (xyxy, pixels) and its covariance (over ``x1, y1, x2, y2``, pixels²)
    against the ground-truth box it matches, chi2(4).

    Parameters
    ----------
    estimate : ndarray, shape (K, m)
        Estimated states (e.g. :attr:`Tracks.boxes <utrack_core.tracks.Tracks.boxes>`).
    covariance : ndarray, shape (K, m, m)
        Their covariances, symmetric positive definite, in the squared units of `estimate`.
    truth : ndarray, shape (K, m)
        The true states, same units.

    Returns
    -------
    ndarray, shape (K,)
        ``e_k^T P_k^-1 e_k``, dimensionless.

    Examples
    --------
    >>> nees(np.zeros((1, 2)), np.array([np.diag([1.0, 4.0])]), np.array([[1.0, 2.0]])).tolist()
    [2.0]
    """
    estimate = np.asarray(estimate, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if truth.shape != estimate.shape:
        raise UtrackError(
            f"truth must have the shape of estimate {estimate.shape}, got {truth.shape}"
        )
    return nis(truth - estimate, np.asarray(covariance, dtype=np.float64))


def solve_noise_scale(
    z: FloatArray,
    prior: FloatArray,
    R: FloatArray,
    target: float = CHI2_4DOF_MEDIAN,
    bounds: tuple[float, float] = (1e-3, 1e3),
) -> FloatArray:
    """Per pair, the ``c`` with ``z^T (prior + c R)^-1 z = target``, clipped to `bounds`.

    With ``L L^T = R`` and ``L^-1 prior L^-T = U diag(lam) U^T`` the NIS is
    ``sum_i w_i^2 / (lam_i + c)`` with ``w = U^T L^-1 z``: decreasing in ``c``, solved by
    bisection on ``log c`` (vectorised over pairs). A pair whose NIS is below `target`
    even at the lower bound gets the lower bound, above it at the upper bound the upper.

    Parameters
    ----------
    z : ndarray, shape (K, m)
        Innovations.
    prior : ndarray, shape (K, m, m)
        Predicted measurement covariances ``H P H^T`` (PSD).
    R : ndarray, shape (K, m, m)
        Measurement noise to be scaled (positive definite).
    target : float
        The NIS each pair is solved to (chi2(m) median by default).
    bounds : (float, float)
        ``(c_min, c_max)``.

    Returns
    -------
    ndarray, shape (K,)
        The scale of each pair.

    Examples
    --------
    >>> c = solve_noise_scale(np.array([[2.0, 0.0]]), np.zeros((1, 2, 2)),
    ...                       np.array([np.eye(2)]), target=1.0)
    >>> np.round(c, 6).tolist()
    [4.0]
    """
    z = np.asarray(z, dtype=np.float64)
    if len(z) == 0:
        return np.zeros(0)
    L = np.linalg.cholesky(R)
    Linv = np.linalg.inv(L)
    A = Linv @ prior @ np.swapaxes(Linv, -1, -2)
    lam, U = np.linalg.eigh(0.5 * (A + np.swapaxes(A, -1, -2)))
    lam = np.maximum(lam, 0.0)
    w2 = np.square(np.einsum("kji,kj->ki", U, np.einsum("kij,kj->ki", Linv, z)))
    lo = np.full(len(z), math.log(bounds[0]))
    hi = np.full(len(z), math.log(bounds[1]))
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        above = (w2 / (lam + np.exp(mid)[:, None])).sum(axis=1) > target
        lo = np.where(above, mid, lo)  # NIS too large: c must grow
        hi = np.where(above, hi, mid)
    c: FloatArray = np.exp(0.5 * (lo + hi))
    return c


#: Bisection steps of :func:`solve_noise_scale`: the log-range of 1e-3..1e3 (13.8) halved
#: 40 times leaves 1e-11 in log c, far below any effect on a track.
_BISECTIONS = 40


@dataclass(frozen=True, slots=True, kw_only=True)
class SelfCalibrationConfig:
    """Settings of :class:`OnlineNoiseScale` (``UncertaintyConfig.covariance_scale="online"``).

    Parameters
    ----------
    min_score : float
        Only matches with a detection score above this count (0.6: ByteTrack's high-score
        threshold, the detections the covariance model is fitted on).
    min_iou : float
        ... and whose detection overlaps the track's predicted box by at least this IoU
        (0.5: the ground-truth match rule of the fit), so that wrong matches are rare.
    memory : float
        Matches over which the log-scale forgets (``1 - exp(-n / memory)`` per frame of
        ``n`` matches): 500, about 20 MOT17 frames, long against the frame-to-frame noise
        of a median of ~25 values, short against a sequence. Until that many matches have
        been seen the weight is ``n / matches`` instead when larger (a running mean of the
        frames' medians): the start value 1 gets no weight, so a model k times off is
        corrected from its first matches on (the tracks are scale-equivariant from then,
        not only once a slow average has forgotten its start; on PETS09, ~5 matches a
        frame, that took ~100 frames).
    bounds : (float, float)
        Clip of the scale (1e-3, 1e3): six decades around the given covariance.
    target : float
        The NIS median the scale aims at (:data:`CHI2_4DOF_MEDIAN`).
    statistic : {"innovation", "measurement"}
        ``"innovation"``: the textbook NIS under ``H P H^T + c R`` (the prior's process
        noise counted). ``"measurement"``: ``z^T (c R)^-1 z``, the prior left out, so
        ``c`` is exactly equivariant (R times k gives c over k) even where the prior
        alone already explains the innovations (ByteTrack's process noise: then no
        ``c > 0`` reaches `target` and ``"innovation"`` sits at the lower bound).
    guard : float or None
        None: the estimate ``c`` is the factor applied. A value ``b`` in (0, 1]: the factor
        applied is ``min(1, c / b)``, so R is never enlarged and is shrunk only when the
        estimate lies below ``b``, the reading a *calibrated* R may give. The measurement
        statistic reads a calibrated R low, because a box error persists from frame to
        frame and the prediction carries most of it (``~2 (1 - rho)`` for lag-1
        correlation ``rho``; MOT17: rho = 0.87, 0.26), and it reads any R high where the
        motion model errs (fast motion), so only a reading far below 1 is evidence, and it
        is evidence of an under-confident R, the direction that costs (docs/calibration.md,
        "A covariance model of the wrong scale"). ``covariance_scale="guarded"`` uses 1/4.
    """

    min_score: float = 0.6
    min_iou: float = 0.5
    memory: float = 500.0
    bounds: tuple[float, float] = (1e-3, 1e3)
    target: float = CHI2_4DOF_MEDIAN
    statistic: Literal["innovation", "measurement"] = "innovation"
    guard: float | None = None

    def __post_init__(self) -> None:
        if self.guard is not None and not (0.0 < self.guard <= 1.0):
            raise UtrackError(f"guard must lie in (0, 1] or be None, got {self.guard!r}")
        lo, hi = self.bounds
        if not (0.0 < lo <= 1.0 <= hi < math.inf):
            raise UtrackError(f"bounds must satisfy 0 < low <= 1 <= high, got {self.bounds!r}")
        for name in ("memory", "target"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise UtrackError(f"{name} must be a finite positive number, got {v!r}")
        if self.statistic not in ("innovation", "measurement"):
            raise UtrackError(
                f"statistic must be 'innovation' or 'measurement', got {self.statistic!r}"
            )
        for name in ("min_score", "min_iou"):
            v = getattr(self, name)
            if not (0.0 <= v <= 1.0):
                raise UtrackError(f"{name} must lie in [0, 1], got {v!r}")


class OnlineNoiseScale:
    """A causal estimate of the factor for the detector's R from the filter's own innovations.

    Parameters
    ----------
    config : SelfCalibrationConfig, optional
        Thresholds and memory.

    Examples
    --------
    >>> est = OnlineNoiseScale()
    >>> est.scale
    1.0
    >>> rng = np.random.default_rng(0)
    >>> z = rng.normal(size=(400, 4)) * 3.0  # innovations 3x the stated std
    >>> for _ in range(20):
    ...     _ = est.observe(z, np.zeros((400, 4, 4)), np.tile(np.eye(4), (400, 1, 1)))
    >>> round(est.scale, 1)
    8.7
    """

    def __init__(self, config: SelfCalibrationConfig | None = None) -> None:
        self.config = SelfCalibrationConfig() if config is None else config
        self._log_scale = 0.0
        self.matches = 0  # confident matches seen

    @property
    def estimate(self) -> float:
        """The current estimate ``c`` (1 before any match), before the `guard`."""
        return math.exp(self._log_scale)

    @property
    def scale(self) -> float:
        """The current factor for R: :attr:`estimate`, or ``min(1, c / guard)``."""
        guard = self.config.guard
        return self.estimate if guard is None else min(1.0, self.estimate / guard)

    def observe(self, z: FloatArray, prior: FloatArray, R: FloatArray) -> float:
        """Fold one frame's confident matches in; return the new scale.

        Parameters
        ----------
        z : ndarray, shape (K, m)
            Innovations of the frame's confident matches, before their update.
        prior : ndarray, shape (K, m, m)
            ``H P H^T`` of the matched tracks' predictions.
        R : ndarray, shape (K, m, m)
            The detections' measurement noise *before* this scale.

        Returns
        -------
        float
            :attr:`scale` after the frame (unchanged when K = 0).
        """
        n = len(z)
        if n == 0:
            return self.scale
        cfg = self.config
        if cfg.statistic == "measurement":
            c = np.clip(nis(z, R) / cfg.target, *cfg.bounds)
        else:
            c = solve_noise_scale(z, prior, R, cfg.target, cfg.bounds)
        self.matches += n
        alpha = max(1.0 - math.exp(-n / cfg.memory), n / self.matches)  # (warm start)
        self._log_scale += alpha * (math.log(float(np.median(c))) - self._log_scale)
        return self.scale
