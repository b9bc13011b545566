"""Is a tracker really better than another? A paired bootstrap over sequences.

A benchmark score is one draw: the same tracker on other sequences of the same kind would
score differently, and at a few tenths of a point the sequences decide more than the
tracker does. :func:`paired_bootstrap` resamples the *sequences* of two evaluations of
the same benchmark (the same resample for both trackers, so what the sequences have in
common cancels) and recombines each resample's scores the way TrackEval combines
sequences. It returns, per metric, the observed difference, a percentile confidence
interval, the share of resamples in which the candidate is better, and how many
sequences each tracker wins.

The sequence is the unit because frames and tracks within a sequence are strongly
dependent; with few sequences (MOT17 half-val has 7) the interval is wide and honest.

Recombination per resample (sums over the drawn sequences, a sequence drawn twice counted
twice):

- counts (``IDs``, ``FP``, ``FN``, ``Frag``, ``IDTP``, ``IDFP``, ``IDFN``, ``TP``): their
  sums, exactly as TrackEval's ``COMBINED_SEQ``;
- ``MOTA = 1 - (FN + FP + IDs) / GT_Dets``; ``IDF1 = 2 IDTP / (2 IDTP + IDFP + IDFN)``,
  ``IDP``, ``IDR``: exact, from the summed counts;
- ``DetA``, ``AssA``, ``HOTA``: TrackEval combines them per localisation threshold
  ``alpha`` before averaging, and a :class:`~utrack_core.eval.TrackingScores` holds only
  the alpha-averaged values. They are recombined from those: ``DetA = TP / (GT + Dets -
  TP)`` as the mean of the sequences' DetA weighted by that denominator, ``AssA`` weighted
  by the true positives (``TP = DetRe * GT_Dets``), ``HOTA = sqrt(DetA * AssA)``. This is
  an approximation, flagged ``approximate`` in the result: on the MOT17 half-val scores
  of ByteTrack and OC-SORT it is within 0.15 of TrackEval's combined HOTA and within
  0.01 of its differences between trackers (docs/results_mot17.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .._typing import FloatArray
from ..errors import UtrackError
from .results import ClassResult, EvaluationResult, TrackingScores

__all__ = ["BOOTSTRAP_METRICS", "PairedDifference", "paired_bootstrap", "recombine"]

#: Metrics :func:`paired_bootstrap` recombines; ``True`` where lower is better.
BOOTSTRAP_METRICS: Mapping[str, bool] = MappingProxyType({
    "HOTA": False, "DetA": False, "AssA": False, "MOTA": False, "IDF1": False,
    "IDP": False, "IDR": False, "IDs": True, "FP": True, "FN": True, "Frag": True,
    "TP": False, "IDTP": False, "IDFP": True, "IDFN": True,
})
_APPROXIMATE = frozenset({"HOTA", "DetA", "AssA"})
_COUNTS = ("TP", "FP", "FN", "IDs", "Frag", "IDTP", "IDFP", "IDFN", "GT_Dets")


@dataclass(frozen=True, slots=True, kw_only=True)
class PairedDifference:
    """Candidate minus baseline for one metric, with its sampling uncertainty.

    Attributes
    ----------
    metric : str
        Metric name (percent for rates, a count for counts).
    difference : float
        Candidate minus baseline of TrackEval's combined scores (the numbers a results
        table shows).
    ci_low, ci_high : float
        Percentile bootstrap interval of the difference at `confidence`.
    confidence : float
        Coverage of the interval, e.g. 0.95.
    prob_better : float
        Share of resamples in which the candidate is strictly better (higher, or lower for
        the metrics where lower is better); ties count half.
    lower_is_better : bool
        Whether a negative difference favours the candidate (IDs, FP, FN, ...).
    per_sequence : mapping of str to float
        Candidate minus baseline on each sequence.
    sequences_better, sequences_worse : int
        Sequences on which the candidate is strictly better / worse.
    approximate : bool
        The interval comes from the alpha-averaged recombination (HOTA, DetA, AssA).
    n_resamples, seed : int
        Bootstrap size and the seed of its generator (NumPy ``default_rng``).
    """

    metric: str
    difference: float
    ci_low: float
    ci_high: float
    confidence: float
    prob_better: float
    lower_is_better: bool
    per_sequence: Mapping[str, float]
    sequences_better: int
    sequences_worse: int
    approximate: bool
    n_resamples: int
    seed: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "per_sequence", MappingProxyType(dict(self.per_sequence)))

    def describe(self) -> str:
        """One line: ``HOTA +0.20 [-0.05, +0.41] 95 %, better in 87 % of resamples, 5/7 seq``."""
        n = len(self.per_sequence)
        return (
            f"{self.metric} {self.difference:+.2f} [{self.ci_low:+.2f}, {self.ci_high:+.2f}] "
            f"{100 * self.confidence:.0f} %, candidate better in {100 * self.prob_better:.0f} % "
            f"of resamples, better on {self.sequences_better}/{n} sequences "
            f"(worse on {self.sequences_worse})"
            + (" (HOTA family: approximate recombination)" if self.approximate else "")
        )


def _class_result(result: EvaluationResult, class_name: str | None, what: str) -> ClassResult:
    """Return the compared class of `result` (its only class when `class_name` is None)."""
    if class_name is None:
        if len(result.per_class) != 1:
            raise UtrackError(
                f"{what} has classes {sorted(result.per_class)}: name one with class_name="
            )
        class_name = next(iter(result.per_class))
    if class_name not in result.per_class:
        raise UtrackError(
            f"{what} has no class {class_name!r} (classes: {sorted(result.per_class)})"
        )
    return result.per_class[class_name]


def _arrays(seqs: Sequence[TrackingScores]) -> dict[str, FloatArray]:
    out = {k: np.array([float(getattr(s, k)) for s in seqs]) for k in _COUNTS}
    gt = out["GT_Dets"]
    dets = np.array([float(s.Dets) for s in seqs])
    # HOTA's alpha-averaged true positives; DetA = TP / (GT + Dets - TP) combines as a
    # mean weighted by its denominator, AssA as a mean weighted by the true positives.
    tp_h = np.array([s.DetRe for s in seqs]) / 100.0 * gt
    den = gt + dets - tp_h
    out["det_w"] = den
    out["det_x"] = np.array([s.DetA for s in seqs]) / 100.0 * den
    out["ass_w"] = tp_h
    out["ass_x"] = np.array([s.AssA for s in seqs]) / 100.0 * tp_h
    return out


def _ratio(num: FloatArray, den: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)


def _combine(metric: str, s: Mapping[str, FloatArray]) -> FloatArray:
    """`metric` from the summed per-sequence quantities `s` (arrays over resamples)."""
    if metric in ("TP", "FP", "FN", "IDs", "Frag", "IDTP", "IDFP", "IDFN"):
        return s[metric]
    if metric == "MOTA":
        return 100.0 * (1.0 - _ratio(s["FN"] + s["FP"] + s["IDs"], s["GT_Dets"]))
    if metric == "IDF1":
        return 100.0 * _ratio(2 * s["IDTP"], 2 * s["IDTP"] + s["IDFP"] + s["IDFN"])
    if metric == "IDP":
        return 100.0 * _ratio(s["IDTP"], s["IDTP"] + s["IDFP"])
    if metric == "IDR":
        return 100.0 * _ratio(s["IDTP"], s["IDTP"] + s["IDFN"])
    det_a = _ratio(s["det_x"], s["det_w"])
    ass_a = _ratio(s["ass_x"], s["ass_w"])
    if metric == "DetA":
        return 100.0 * det_a
    if metric == "AssA":
        return 100.0 * ass_a
    return 100.0 * np.sqrt(det_a * ass_a)  # HOTA


def recombine(
    scores: Sequence[TrackingScores], metric: str, weights: FloatArray | None = None
) -> FloatArray:
    """`metric` of sequences combined with integer `weights` (B, S) (None: each once).

    Parameters
    ----------
    scores : sequence of TrackingScores
        One per sequence (S).
    metric : str
        A name in :data:`BOOTSTRAP_METRICS`.
    weights : ndarray, shape (B, S), optional
        How many times each sequence counts in each of B combinations.

    Returns
    -------
    ndarray of float64, shape (B,)
        The combined metric of each combination (B = 1 without `weights`).
    """
    if metric not in BOOTSTRAP_METRICS:
        raise UtrackError(f"unknown metric {metric!r}; choose from {', '.join(BOOTSTRAP_METRICS)}")
    if len(scores) == 0:
        raise UtrackError("recombine needs the scores of at least one sequence")
    w = np.ones((1, len(scores))) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != len(scores):
        raise UtrackError(
            f"weights must have shape (B, {len(scores)}) (one column per sequence), "
            f"got {w.shape}"
        )
    arr = _arrays(scores)
    return _combine(metric, {k: w @ v for k, v in arr.items()})


def paired_bootstrap(
    candidate: EvaluationResult,
    baseline: EvaluationResult,
    *,
    metrics: Sequence[str] = ("HOTA", "IDF1", "MOTA", "IDs"),
    class_name: str | None = None,
    n_resamples: int = 10_000,
    confidence: float = 0.95,
    seed: int = 0,
) -> dict[str, PairedDifference]:
    """Paired sequence bootstrap of ``candidate - baseline`` (see the module notes).

    Parameters
    ----------
    candidate, baseline : EvaluationResult
        Two evaluations of the same sequences (e.g. from
        :func:`~utrack_core.eval.evaluate_mot_challenge`), at least two sequences.
    metrics : sequence of str, default ("HOTA", "IDF1", "MOTA", "IDs")
        Names in :data:`BOOTSTRAP_METRICS`.
    class_name : str, optional
        Class to compare; required when the results hold several classes.
    n_resamples : int, default 10000
        Bootstrap resamples (at least 100).
    confidence : float, default 0.95
        Interval coverage, in (0, 1).
    seed : int, default 0
        Seed of the resampling generator: the same seed gives the same intervals.

    Returns
    -------
    dict of str to PairedDifference
        One entry per metric, in the order given.

    Raises
    ------
    UtrackError
        If the sequences differ between the two results (named), fewer than two are
        given, a metric is unknown, or an argument is out of range.
    """
    for name in metrics:
        if name not in BOOTSTRAP_METRICS:
            raise UtrackError(
                f"unknown metric {name!r}; choose from {', '.join(BOOTSTRAP_METRICS)}"
            )
    if isinstance(n_resamples, bool) or not isinstance(n_resamples, int) or n_resamples < 100:
        raise UtrackError(f"n_resamples must be an integer >= 100, got {n_resamples!r}")
    if not (isinstance(confidence, float | int) and 0.0 < float(confidence) < 1.0):
        raise UtrackError(f"confidence must lie in (0, 1), got {confidence!r}")
    cand_class = _class_result(candidate, class_name, "candidate")
    base_class = _class_result(baseline, class_name, "baseline")
    cand, base = dict(cand_class.sequences), dict(base_class.sequences)
    if set(cand) != set(base):
        only_c = sorted(set(cand) - set(base))
        only_b = sorted(set(base) - set(cand))
        raise UtrackError(
            "the two results cover different sequences: only in the candidate "
            f"{only_c or 'none'}, only in the baseline {only_b or 'none'}"
        )
    names = sorted(cand)
    if len(names) < 2:
        raise UtrackError(f"a sequence bootstrap needs at least 2 sequences, got {names}")
    c_seq = [cand[n] for n in names]
    b_seq = [base[n] for n in names]
    n_seq = len(names)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, n_seq, size=(n_resamples, n_seq))
    flat = (draws + n_seq * np.arange(n_resamples)[:, None]).ravel()
    weights = np.bincount(flat, minlength=n_resamples * n_seq).reshape(n_resamples, n_seq)
    c_arr, b_arr = _arrays(c_seq), _arrays(b_seq)
    c_sum = {k: weights @ v for k, v in c_arr.items()}
    b_sum = {k: weights @ v for k, v in b_arr.items()}
    alpha = (1.0 - float(confidence)) / 2.0
    out: dict[str, PairedDifference] = {}
    for name in metrics:
        lower = BOOTSTRAP_METRICS[name]
        delta = _combine(name, c_sum) - _combine(name, b_sum)
        gain = -delta if lower else delta
        per = {n: float(getattr(c, name)) - float(getattr(b, name))
               for n, c, b in zip(names, c_seq, b_seq, strict=True)}
        per_gain = np.array([-v if lower else v for v in per.values()])
        lo, hi = np.quantile(delta, [alpha, 1.0 - alpha])
        out[name] = PairedDifference(
            metric=name,
            difference=float(getattr(cand_class.combined, name))
            - float(getattr(base_class.combined, name)),
            ci_low=float(lo),
            ci_high=float(hi),
            confidence=float(confidence),
            prob_better=float(np.mean(gain > 0) + 0.5 * np.mean(gain == 0)),
            lower_is_better=lower,
            per_sequence=per,
            sequences_better=int((per_gain > 0).sum()),
            sequences_worse=int((per_gain < 0).sum()),
            approximate=name in _APPROXIMATE,
            n_resamples=n_resamples,
            seed=seed,
        )
    return out
