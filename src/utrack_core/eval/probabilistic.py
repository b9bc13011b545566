"""Quality of probabilistic detections: NLL, Energy Score and corner calibration.

A probabilistic detection is a Gaussian ``N(mu, S)`` over its box ``(x1, y1, x2, y2)``
(pixels, y down; ``S`` in pixels squared). Matched to a ground-truth box ``z`` it is scored
with two proper scoring rules, as in the paper's Table III (lower is better for both):

* **NLL**, the negative log-likelihood ``-log N(z; mu, S)``, in nats;
* **Energy Score**, ``ES = E||X - z|| - 0.5 E||X - X'||`` with ``X, X'`` independent
  draws of ``N(mu, S)`` (Gneiting & Raftery, JASA 2007), in pixels. It has no closed form
  for a Gaussian, so it is estimated by Monte Carlo from an explicit random generator.

and a calibration summary: how often the gt corners fall inside the ``prob`` (95 %)
confidence ellipse of the predicted corner (``S_tl = S[0:2, 0:2]``, ``S_br = S[2:4, 2:4]``),
i.e. ``d^2 = (z_c - mu_c)^T S_c^{-1} (z_c - mu_c) <= -2 ln(1 - prob)``; a calibrated
detector gives a rate close to `prob`.

These follow the definitions used by Harakeh & Waslander (ICLR 2021, "Estimating and
evaluating regression predictive uncertainty in deep object detectors"), written from the
formulas. All of it is pure NumPy. Match detections to ground truth first, frame by frame,
with :func:`match_boxes_by_iou`. The scoring functions check shapes and finiteness but not
the corner order ``x1 <= x2``, which the scores do not need (vectors drawn from a box
Gaussian may cross).

Examples
--------
>>> rng = np.random.default_rng(0)
>>> mu = np.array([[10.0, 10.0, 50.0, 90.0]])
>>> cov = np.eye(4)[None] * 4.0
>>> q = probabilistic_quality(mu, cov, mu, rng=rng)  # gt at the mean
>>> round(q.nll, 4)  # 0.5 * (4 ln(2 pi) + ln det(4 I))
6.4483
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from .._typing import BoolArray, FloatArray, IntArray
from .._validation import as_boxes, as_covariances, as_labels
from ..boxes import _iou_trusted
from ..errors import UtrackError

__all__ = [
    "DEFAULT_ENERGY_SAMPLES",
    "MATCH_IOU_THRESHOLD",
    "CornerCoverage",
    "ProbabilisticQuality",
    "corner_coverage",
    "energy_score",
    "gaussian_nll",
    "match_boxes_by_iou",
    "probabilistic_quality",
]

#: IoU at which a detection counts as matched to a gt box (as TrackEval's CLEAR / COCO AP50).
MATCH_IOU_THRESHOLD = 0.5
#: Monte-Carlo draws per detection for the Energy Score (as Harakeh & Waslander use).
DEFAULT_ENERGY_SAMPLES = 1000
#: Upper bound on ``rows * samples`` drawn at once by :func:`energy_score` (memory).
_ENERGY_CHUNK = 1 << 18
#: Dimension of a box.
_D = 4


def match_boxes_by_iou(
    pred_boxes: npt.ArrayLike,
    gt_boxes: npt.ArrayLike,
    *,
    iou_threshold: float = MATCH_IOU_THRESHOLD,
    pred_labels: npt.ArrayLike | None = None,
    gt_labels: npt.ArrayLike | None = None,
    method: Literal["greedy", "hungarian"] = "greedy",
) -> IntArray:
    """One-to-one matching of the detections of one frame to its ground truth by IoU.

    Parameters
    ----------
    pred_boxes : array_like, shape (N, 4)
        Detected (mean) boxes, xyxy pixels.
    gt_boxes : array_like, shape (M, 4)
        Ground-truth boxes, xyxy pixels.
    iou_threshold : float, default 0.5
        A pair can match only when its IoU is ``>= iou_threshold``, in (0, 1].
    pred_labels, gt_labels : array_like of int, shape (N,) and (M,), optional
        Class ids; when both are given, only pairs of the same class can match.
    method : {"greedy", "hungarian"}, default "greedy"
        ``"greedy"`` (pure NumPy): repeatedly take the remaining pair with the largest
        IoU, ties broken by (pred row, gt row). ``"hungarian"``: maximise the summed IoU
        of the eligible pairs (needs SciPy).

    Returns
    -------
    ndarray of int64, shape (K, 2)
        Rows ``(pred_index, gt_index)``, sorted by `pred_index`, K <= min(N, M).

    Raises
    ------
    UtrackError
        On invalid boxes, a threshold outside (0, 1], labels of the wrong length, or an
        unknown `method`.
    ImportError
        For ``method="hungarian"`` without SciPy.

    Notes
    -----
    Greedy is the default because it is deterministic, dependency-free, and at IoU >= 0.5
    it rarely differs from the optimum: a box can only overlap two others by more than
    half when those two overlap each other heavily. Both methods return the same pairs
    whenever no detection or gt box has two eligible partners.

    Examples
    --------
    >>> pred = np.array([[0., 0., 10., 10.], [20., 0., 30., 10.], [50., 50., 60., 60.]])
    >>> gt = np.array([[21., 0., 31., 10.], [1., 0., 11., 10.]])
    >>> match_boxes_by_iou(pred, gt)
    array([[0, 1],
           [1, 0]])
    """
    pred = as_boxes(pred_boxes, "pred_boxes")
    gt = as_boxes(gt_boxes, "gt_boxes")
    threshold = float(iou_threshold)
    if not 0.0 < threshold <= 1.0:
        raise UtrackError(f"iou_threshold must lie in (0, 1], got {iou_threshold!r}")
    if method not in ("greedy", "hungarian"):
        raise UtrackError(f"method must be 'greedy' or 'hungarian', got {method!r}")
    iou = _iou_trusted(pred, gt)
    eligible = iou >= threshold
    if (pred_labels is None) != (gt_labels is None):
        raise UtrackError("give both pred_labels and gt_labels, or neither")
    if pred_labels is not None and gt_labels is not None:
        lp = as_labels(pred_labels, len(pred), "pred_labels")
        lg = as_labels(gt_labels, len(gt), "gt_labels")
        eligible &= lp[:, None] == lg[None, :]
    if method == "hungarian" and eligible.any():
        try:
            from scipy.optimize import linear_sum_assignment
        except ImportError as exc:
            raise ImportError(
                "match_boxes_by_iou(method='hungarian') needs SciPy; install it with "
                "pip install scipy, or use method='greedy'"
            ) from exc
        rows, cols = linear_sum_assignment(np.where(eligible, iou, 0.0), maximize=True)
        keep = eligible[rows, cols]
        pairs = np.stack([rows[keep], cols[keep]], axis=1).astype(np.int64)
    else:
        cand_r, cand_c = np.nonzero(eligible)
        order = np.lexsort((cand_c, cand_r, -iou[cand_r, cand_c]))
        used_r = np.zeros(len(pred), dtype=bool)
        used_c = np.zeros(len(gt), dtype=bool)
        chosen: list[tuple[int, int]] = []
        for k in order:
            r, c = int(cand_r[k]), int(cand_c[k])
            if not (used_r[r] or used_c[c]):
                used_r[r] = used_c[c] = True
                chosen.append((r, c))
        pairs = np.array(chosen, dtype=np.int64).reshape(-1, 2)
    return pairs[np.argsort(pairs[:, 0], kind="stable")]


def _as_box_vectors(value: npt.ArrayLike, name: str) -> FloatArray:
    """(N, 4) finite float64; unlike ``as_boxes`` the corner order is not checked."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise UtrackError(f"{name} must be a real numeric array of shape (N, 4): {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != _D:
        raise UtrackError(f"{name} must have shape (N, 4), got {arr.shape}")
    finite = np.isfinite(arr)
    if not finite.all():
        row = int(np.flatnonzero(~finite.all(axis=1))[0])
        raise UtrackError(f"{name} contains NaN or inf (row {row}: {arr[row].tolist()})")
    return arr


def _check_inputs(
    means: npt.ArrayLike, covariances: npt.ArrayLike, targets: npt.ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    mu = _as_box_vectors(means, "means")
    z = _as_box_vectors(targets, "targets")
    if z.shape != mu.shape:
        raise UtrackError(f"targets must have the shape of means {mu.shape}, got {z.shape}")
    cov = as_covariances(covariances, len(mu), "covariances")
    return mu, cov, z


def _cholesky(cov: FloatArray, what: str) -> FloatArray:
    try:
        chol = np.asarray(np.linalg.cholesky(cov), dtype=np.float64)
    except np.linalg.LinAlgError:
        evals = np.linalg.eigvalsh(cov)
        row = int(np.argmin(evals[:, 0]))
        raise UtrackError(
            f"covariances must be positive definite for {what} (row {row}: smallest "
            f"eigenvalue {evals[row, 0]:.6g}); a zero-variance coordinate has no density"
        ) from None
    return chol


def gaussian_nll(
    means: npt.ArrayLike, covariances: npt.ArrayLike, targets: npt.ArrayLike
) -> FloatArray:
    """Negative log-likelihood of the targets under the predicted box Gaussians.

    Parameters
    ----------
    means : array_like, shape (N, 4)
        Predicted mean boxes, xyxy pixels.
    covariances : array_like, shape (N, 4, 4) or (N, 4)
        Predicted covariances over ``(x1, y1, x2, y2)``, pixels squared, symmetric
        positive definite (or per-coordinate variances).
    targets : array_like, shape (N, 4)
        The matched ground-truth boxes, xyxy pixels, row i for detection i.

    Returns
    -------
    ndarray of float64, shape (N,)
        ``0.5 * (4 ln(2 pi) + ln det S + (z - mu)^T S^-1 (z - mu))`` in nats. Depends
        on the pixel scale: halving the image adds ``4 ln 2`` to the NLL.

    Raises
    ------
    UtrackError
        On invalid boxes or covariances, mismatched lengths, or a covariance that is not
        positive definite.

    Examples
    --------
    >>> mu = np.array([[0., 0., 10., 10.]])
    >>> float(gaussian_nll(mu, np.eye(4)[None], mu + 1.0)[0])  # 2 ln(2 pi) + 0.5 * 4
    5.675754132818691
    """
    return _nll(*_check_inputs(means, covariances, targets))


def _nll(mu: FloatArray, cov: FloatArray, z: FloatArray) -> FloatArray:
    if len(mu) == 0:
        return np.zeros(0)
    chol = _cholesky(cov, "the NLL")
    white = np.linalg.solve(chol, (z - mu)[..., None])[..., 0]  # L^-1 (z - mu)
    maha_sq = np.einsum("ni,ni->n", white, white)
    logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
    nll = 0.5 * (_D * np.log(2.0 * np.pi) + logdet + maha_sq)
    return np.asarray(nll, dtype=np.float64)


def _sample_factor(cov: FloatArray) -> FloatArray:
    """Return A with A A^T = cov for symmetric PSD cov (eigh: singular covariances work)."""
    evals, evecs = np.linalg.eigh(cov)
    factor: FloatArray = evecs * np.sqrt(np.clip(evals, 0.0, None))[:, None, :]
    return factor


def energy_score(
    means: npt.ArrayLike,
    covariances: npt.ArrayLike,
    targets: npt.ArrayLike,
    *,
    rng: np.random.Generator,
    num_samples: int = DEFAULT_ENERGY_SAMPLES,
) -> FloatArray:
    """Monte-Carlo Energy Score of the predicted box Gaussians at the targets.

    Parameters
    ----------
    means : array_like, shape (N, 4)
        Predicted mean boxes, xyxy pixels.
    covariances : array_like, shape (N, 4, 4) or (N, 4)
        Predicted covariances over ``(x1, y1, x2, y2)``, pixels squared, symmetric
        positive semi-definite (singular is fine; zero gives ``||mu - z||``).
    targets : array_like, shape (N, 4)
        The matched ground-truth boxes, xyxy pixels.
    rng : numpy.random.Generator
        Source of the draws, e.g. ``np.random.default_rng(0)``.
    num_samples : int, default 1000
        Draws M of ``X`` and of ``X'`` per detection, >= 1.

    Returns
    -------
    ndarray of float64, shape (N,)
        ``mean_m ||x_m - z|| - 0.5 * mean_m ||x_m - x'_m||`` with independent draws
        ``x_m, x'_m``: an unbiased estimate of ``E||X - z|| - 0.5 E||X - X'||``, pixels.
        Its Monte-Carlo standard error shrinks like ``1 / sqrt(M)``.

    Raises
    ------
    UtrackError
        On invalid inputs or ``num_samples < 1``.

    Examples
    --------
    >>> mu = np.array([[0., 0., 10., 10.]])
    >>> es = energy_score(mu, np.zeros((1, 4, 4)), mu + 3.0, rng=np.random.default_rng(0))
    >>> float(es[0])  # a point mass: ||mu - z|| = sqrt(4 * 9)
    6.0
    """
    mu, cov, z = _check_inputs(means, covariances, targets)
    return _energy(mu, cov, z, rng=rng, num_samples=num_samples)


def _energy(
    mu: FloatArray, cov: FloatArray, z: FloatArray, *, rng: np.random.Generator, num_samples: int
) -> FloatArray:
    if isinstance(num_samples, bool) or not isinstance(num_samples, int | np.integer):
        raise UtrackError(f"num_samples must be an int, got {type(num_samples).__name__}")
    m = int(num_samples)
    if m < 1:
        raise UtrackError(f"num_samples must be >= 1, got {m}")
    if not isinstance(rng, np.random.Generator):
        raise UtrackError(
            "rng must be a numpy.random.Generator (np.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    out = np.zeros(len(mu))
    if len(mu) == 0:
        return out
    factor = _sample_factor(cov)
    step = max(1, _ENERGY_CHUNK // m)
    for start in range(0, len(mu), step):
        sl = slice(start, start + step)
        n = len(mu[sl])
        eps = rng.standard_normal((2, n, m, _D))
        draws = mu[sl][None, :, None, :] + np.einsum("nij,knmj->knmi", factor[sl], eps)
        to_target = np.linalg.norm(draws[0] - z[sl][:, None, :], axis=-1).mean(axis=1)
        spread = np.linalg.norm(draws[0] - draws[1], axis=-1).mean(axis=1)
        out[sl] = to_target - 0.5 * spread
    return out


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class CornerCoverage:
    """How often ground-truth corners fall inside the predicted confidence ellipses.

    Attributes
    ----------
    prob : float
        Probability mass of the ellipses (0.95 for the 95 % ellipse).
    threshold_sq : float
        ``-2 ln(1 - prob)``, the chi-square(2) quantile a squared Mahalanobis distance is
        compared with (5.991... for 95 %).
    mahalanobis_sq : ndarray of float64, shape (N, 2)
        Squared Mahalanobis distance of the gt top-left (column 0) and bottom-right
        (column 1) corner under the predicted corner marginal.
    """

    prob: float
    threshold_sq: float
    mahalanobis_sq: FloatArray

    @property
    def inside(self) -> BoolArray:
        """Whether each gt corner is inside its ellipse, bool (N, 2): ``d^2 <= threshold_sq``."""
        inside: BoolArray = self.mahalanobis_sq <= self.threshold_sq
        return inside

    def _rate(self, values: BoolArray) -> float:
        return float(values.mean()) if values.size else float("nan")

    @property
    def top_left_rate(self) -> float:
        """Fraction of top-left gt corners inside their ellipse; NaN when N = 0."""
        return self._rate(self.inside[:, 0])

    @property
    def bottom_right_rate(self) -> float:
        """Fraction of bottom-right gt corners inside their ellipse; NaN when N = 0."""
        return self._rate(self.inside[:, 1])

    @property
    def corner_rate(self) -> float:
        """Fraction of all 2N corners inside (compare with `prob`); NaN when N = 0."""
        return self._rate(self.inside)

    @property
    def both_rate(self) -> float:
        """Fraction of detections with both corners inside (``~prob**2`` if independent)."""
        both: BoolArray = np.all(self.inside, axis=1)
        return self._rate(both)

    def to_dict(self) -> dict[str, float | int]:
        """Summary numbers (rates are fractions in [0, 1]).

        Returns
        -------
        dict of str to float or int
            ``prob``, ``n``, ``top_left_rate``, ``bottom_right_rate``, ``corner_rate``,
            ``both_rate``.
        """
        return {
            "prob": self.prob,
            "n": int(self.mahalanobis_sq.shape[0]),
            "top_left_rate": self.top_left_rate,
            "bottom_right_rate": self.bottom_right_rate,
            "corner_rate": self.corner_rate,
            "both_rate": self.both_rate,
        }


def corner_coverage(
    means: npt.ArrayLike,
    covariances: npt.ArrayLike,
    targets: npt.ArrayLike,
    *,
    prob: float = 0.95,
) -> CornerCoverage:
    """Calibration of the corner ellipses: which gt corners lie inside them.

    Parameters
    ----------
    means : array_like, shape (N, 4)
        Predicted mean boxes, xyxy pixels.
    covariances : array_like, shape (N, 4, 4) or (N, 4)
        Predicted covariances over ``(x1, y1, x2, y2)``, pixels squared, symmetric
        positive definite.
    targets : array_like, shape (N, 4)
        The matched ground-truth boxes, xyxy pixels.
    prob : float, default 0.95
        Probability mass of the ellipses, in (0, 1).

    Returns
    -------
    CornerCoverage
        Squared distances, the threshold ``-2 ln(1 - prob)`` and the rates.

    Raises
    ------
    UtrackError
        On invalid inputs, `prob` outside (0, 1), or a covariance that is not positive
        definite.

    Examples
    --------
    >>> mu = np.array([[0., 0., 10., 10.]])
    >>> cov = np.eye(4)[None]
    >>> c = corner_coverage(mu, cov, mu + [[1., 1., 2., 2.]])  # d^2 = 2 and 8
    >>> c.mahalanobis_sq.tolist(), c.top_left_rate, c.bottom_right_rate
    ([[2.0, 8.0]], 1.0, 0.0)
    """
    return _coverage(*_check_inputs(means, covariances, targets), prob=prob)


def _coverage(mu: FloatArray, cov: FloatArray, z: FloatArray, *, prob: float) -> CornerCoverage:
    value = float(prob)
    if not 0.0 < value < 1.0:
        raise UtrackError(f"prob must lie in (0, 1), got {prob!r}")
    threshold_sq = float(-2.0 * np.log1p(-value))  # chi-square(2) quantile, closed form
    if len(mu) == 0:
        return CornerCoverage(
            prob=value, threshold_sq=threshold_sq, mahalanobis_sq=np.zeros((0, 2))
        )
    _cholesky(cov, "the corner ellipses")  # the 2x2 corner blocks of a PD matrix are PD
    d2 = np.empty((len(mu), 2))
    for col, sl in enumerate((slice(0, 2), slice(2, 4))):
        diff = (z - mu)[:, sl]
        sol = np.linalg.solve(cov[:, sl, sl], diff[..., None])[..., 0]
        d2[:, col] = np.einsum("ni,ni->n", diff, sol)
    d2.setflags(write=False)
    return CornerCoverage(prob=value, threshold_sq=threshold_sq, mahalanobis_sq=d2)


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class ProbabilisticQuality:
    """Table III summary of matched probabilistic detections.

    Attributes
    ----------
    num_matched : int
        Number N of (detection, gt) pairs scored.
    nll : float
        Mean Gaussian NLL, nats; NaN when N = 0.
    energy_score : float
        Mean Energy Score, pixels; NaN when N = 0.
    coverage : CornerCoverage
        Corner calibration of the same pairs.
    """

    num_matched: int
    nll: float
    energy_score: float
    coverage: CornerCoverage

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable summary.

        Returns
        -------
        dict
            ``num_matched``, ``nll``, ``energy_score`` and ``coverage`` (a dict).
        """
        return {
            "num_matched": self.num_matched,
            "nll": self.nll,
            "energy_score": self.energy_score,
            "coverage": self.coverage.to_dict(),
        }


def probabilistic_quality(
    means: npt.ArrayLike,
    covariances: npt.ArrayLike,
    targets: npt.ArrayLike,
    *,
    rng: np.random.Generator,
    num_samples: int = DEFAULT_ENERGY_SAMPLES,
    prob: float = 0.95,
) -> ProbabilisticQuality:
    """Mean NLL, mean Energy Score and corner coverage of matched detections.

    Parameters
    ----------
    means : array_like, shape (N, 4)
        Predicted mean boxes of the matched detections, xyxy pixels (all frames
        concatenated, e.g. ``pred[pairs[:, 0]]`` per frame from
        :func:`match_boxes_by_iou`).
    covariances : array_like, shape (N, 4, 4) or (N, 4)
        Their covariances over ``(x1, y1, x2, y2)``, pixels squared, positive definite.
    targets : array_like, shape (N, 4)
        The matched ground-truth boxes, xyxy pixels.
    rng : numpy.random.Generator
        Source of the Energy Score draws.
    num_samples : int, default 1000
        Monte-Carlo draws per detection for the Energy Score.
    prob : float, default 0.95
        Mass of the calibration ellipses.

    Returns
    -------
    ProbabilisticQuality
        Means over the N pairs (NaN when N = 0) and the coverage.

    Raises
    ------
    UtrackError
        As :func:`gaussian_nll`, :func:`energy_score` and :func:`corner_coverage`.
    """
    mu, cov, z = _check_inputs(means, covariances, targets)
    coverage = _coverage(mu, cov, z, prob=prob)
    nll = _nll(mu, cov, z)
    es = _energy(mu, cov, z, rng=rng, num_samples=num_samples)
    n = len(nll)
    return ProbabilisticQuality(
        num_matched=n,
        nll=float(nll.mean()) if n else float("nan"),
        energy_score=float(es.mean()) if n else float("nan"),
        coverage=coverage,
    )
