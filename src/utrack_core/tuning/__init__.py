"""Choose a tracker configuration on labelled sequences by cross-validation.

``utrack tune`` uses this: every candidate configuration is tracked once on every
sequence and scored per sequence with TrackEval; then, for each fold, the candidate with
the best objective on the *other* sequences is chosen and scored on the held-out ones.
The pooled score of those held-out choices is an honest estimate of what tuning buys on
new sequences, reported next to the fixed default under the same protocol. The
configuration to use (:attr:`CrossValidation.recommended`) is the one best on all
sequences where that estimate beats the default, and the default where it does not.

Pooling: counts (FP, FN, IDs, IDTP, IDFP, IDFN, GT_Dets) are summed, so MOTA and IDF1
are exact; HOTA is the mean of the sequences' HOTA weighted by their ground-truth
detections. That is *not* TrackEval's combined HOTA (which needs its per-threshold counts;
on MOT17 half-val the calibrated OC-SORT scores 64.93 this way, 66.48 combined): the folds
rank candidates with it. On all sequences TrackEval's combined scores can be passed
(``combined=``, what ``utrack tune`` does): the scores of every candidate and the choice
on all sequences then are the numbers ``utrack eval`` prints for the same results.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from ..config import ByteTrackConfig, OCSORTConfig
from ..errors import UtrackError
from ..eval.results import TrackingScores
from ..presets import uncertaintytrack

__all__ = [
    "OBJECTIVES",
    "Candidate",
    "CrossValidation",
    "calibrated_candidates",
    "cross_validate",
    "objective_value",
    "pool_scores",
]

Objective = Literal["hota+idf1", "mota+idf1", "hota", "idf1", "mota"]
#: Objectives :func:`cross_validate` maximises (sums are of percentages).
OBJECTIVES: tuple[str, ...] = ("hota+idf1", "mota+idf1", "hota", "idf1", "mota")
#: ``birth_max_uncertainty`` values tried by :func:`calibrated_candidates` (None = no gate).
BIRTH_GATES: tuple[float | None, ...] = (None, 1.25, 1.5, 1.75, 2.0, 2.5)


@dataclass(frozen=True, slots=True)
class Candidate:
    """A named configuration to try.

    Attributes
    ----------
    label : str
        Short name shown in reports (``"kf=jacobian gate=1.5"``).
    config : ByteTrackConfig or OCSORTConfig
        The full configuration.
    """

    label: str
    config: ByteTrackConfig | OCSORTConfig


def calibrated_candidates(
    tracker: Literal["bytetrack", "ocsort"], dataset: Literal["mot17", "bdd100k"] = "mot17"
) -> list[Candidate]:
    """List the calibrated variant's neighbourhood: birth gate x Kalman noise (x relaxation).

    Parameters
    ----------
    tracker : {"bytetrack", "ocsort"}
        Base tracker.
    dataset : {"mot17", "bdd100k"}
        Passed to :func:`utrack_core.presets.uncertaintytrack`.

    Returns
    -------
    list of Candidate
        The calibrated preset first (labelled ``"default"``), then every combination of
        ``birth_max_uncertainty`` in :data:`BIRTH_GATES`, ``measurement_noise`` in
        {"jacobian", "fixed"} and, for ByteTrack, the relaxation stage (high-score
        detections only, entropy-greedy) on or off.
    """
    preset = uncertaintytrack(tracker, dataset, variant="calibrated")
    unc = preset.uncertainty
    relax_options = (True, False) if tracker == "bytetrack" else (False,)
    out = [Candidate("default", preset)]
    for kf in ("jacobian", "fixed"):
        for relax in relax_options:
            for gate in BIRTH_GATES:
                u = dataclasses.replace(
                    unc, measurement_noise=kf, relaxation=relax, greedy_matching=relax,
                    relaxation_detections="high" if relax else unc.relaxation_detections,
                    birth_max_uncertainty=gate,
                )
                cfg = dataclasses.replace(preset, uncertainty=u)
                if cfg == preset:
                    continue
                label = f"kf={kf} gate={gate if gate is not None else 'off'}"
                if tracker == "bytetrack":
                    label += f" relax={'on' if relax else 'off'}"
                out.append(Candidate(label, cfg))
    return out


def pool_scores(scores: Sequence[TrackingScores]) -> dict[str, float]:
    """Pool per-sequence scores: HOTA (GT-weighted mean), MOTA, IDF1 and the counts.

    Parameters
    ----------
    scores : sequence of TrackingScores
        One per sequence (``EvaluationResult.sequences`` values).

    Returns
    -------
    dict
        ``HOTA``, ``MOTA``, ``IDF1`` (percent) and ``FP``, ``FN``, ``IDs``, ``GT_Dets``.
    """
    if not scores:
        raise UtrackError("pool_scores needs at least one sequence")
    gt = sum(s.GT_Dets for s in scores)
    fp, fn, ids = (sum(getattr(s, k) for s in scores) for k in ("FP", "FN", "IDs"))
    idtp = sum(s.IDTP for s in scores)
    id_den = 2 * idtp + sum(s.IDFP + s.IDFN for s in scores)
    hota = sum(s.HOTA * s.GT_Dets for s in scores) / gt if gt else 0.0
    return {
        "HOTA": hota,
        "MOTA": 100.0 * (1.0 - (fn + fp + ids) / gt) if gt else 0.0,
        "IDF1": 100.0 * 2 * idtp / id_den if id_den else 0.0,
        "FP": float(fp),
        "FN": float(fn),
        "IDs": float(ids),
        "GT_Dets": float(gt),
    }


def _headline(s: TrackingScores) -> dict[str, float]:
    """Return the keys of :func:`pool_scores` from one (combined) TrackingScores."""
    return {"HOTA": s.HOTA, "MOTA": s.MOTA, "IDF1": s.IDF1, "FP": float(s.FP),
            "FN": float(s.FN), "IDs": float(s.IDs), "GT_Dets": float(s.GT_Dets)}


def objective_value(pooled: Mapping[str, float], objective: str) -> float:
    """Value of `objective` (one of :data:`OBJECTIVES`) on :func:`pool_scores` output."""
    if objective not in OBJECTIVES:
        raise UtrackError(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    return sum(pooled[part.upper()] for part in objective.split("+"))


@dataclass(frozen=True, slots=True)
class CrossValidation:
    """What :func:`cross_validate` found.

    Attributes
    ----------
    chosen : str
        Label of the candidate best on all sequences.
    fold_choices : mapping of str to str
        Held-out sequence -> the label chosen without it.
    tuned : dict
        :func:`pool_scores` of the held-out sequences, each tracked with its fold's choice.
    default : dict
        The same for the default candidate (the first one) on the same sequences.
    all_sequences : mapping of str to dict
        Every candidate's scores on all sequences: TrackEval's combined ones where
        :func:`cross_validate` got them (``combined=``), else :func:`pool_scores`.
    default_label : str
        Label of the default candidate (the first).
    tuning_pays : bool
        Whether choosing by the objective beats the default on held-out sequences:
        the objective of `tuned` strictly above that of `default`. This is the
        cross-validated estimate of what the *procedure* (pick the best candidate) buys.
    """

    chosen: str
    fold_choices: Mapping[str, str]
    tuned: dict[str, float]
    default: dict[str, float]
    all_sequences: Mapping[str, dict[str, float]]
    default_label: str
    tuning_pays: bool

    @property
    def recommended(self) -> str:
        """`chosen` where tuning pays under cross-validation, else `default_label`.

        With a handful of sequences the best candidate on all of them often owes its
        lead to those sequences: when the held-out estimate says the selection does not
        beat the default, the default is the better bet for new sequences.
        """
        return self.chosen if self.tuning_pays else self.default_label

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON)."""
        return {
            "chosen": self.chosen,
            "recommended": self.recommended,
            "tuning_pays": self.tuning_pays,
            "default_label": self.default_label,
            "fold_choices": dict(self.fold_choices),
            "tuned": self.tuned,
            "default": self.default,
            "all_sequences": {k: dict(v) for k, v in self.all_sequences.items()},
        }


def cross_validate(
    scores: Mapping[str, Mapping[str, TrackingScores]],
    *,
    objective: str = "hota+idf1",
    folds: int | None = None,
    combined: Mapping[str, TrackingScores] | None = None,
) -> CrossValidation:
    """Choose among candidates by leave-one-sequence-out (or k-fold) cross-validation.

    Parameters
    ----------
    scores : mapping of str to mapping of str to TrackingScores
        Candidate label -> sequence name -> its scores. Every candidate must cover the
        same sequences; the first candidate is the default it is compared with.
    objective : str, keyword-only
        One of :data:`OBJECTIVES` (maximised).
    folds : int, optional, keyword-only
        None: one fold per sequence (leave one out). ``k``: the sorted sequences dealt
        into ``k`` folds round-robin (2 <= k <= number of sequences).
    combined : mapping of str to TrackingScores, optional, keyword-only
        Candidate label -> TrackEval's combined scores on all sequences
        (``EvaluationResult.combined``). Given, they are `all_sequences` and choose
        `chosen`, so both agree with ``utrack eval``; the folds still pool (a held-out
        subset has no combined score without re-running TrackEval).

    Returns
    -------
    CrossValidation

    Raises
    ------
    UtrackError
        Fewer than two sequences or candidates covering different sequences.
    """
    if not scores:
        raise UtrackError("cross_validate needs at least one candidate")
    labels = list(scores)
    names = sorted(scores[labels[0]])
    for label in labels:
        if sorted(scores[label]) != names:
            raise UtrackError(f"candidate {label!r} covers other sequences than {labels[0]!r}")
    if len(names) < 2:
        raise UtrackError("cross-validation needs at least two labelled sequences")
    objective_value({"HOTA": 0.0, "MOTA": 0.0, "IDF1": 0.0}, objective)  # validates the name
    k = len(names) if folds is None else folds
    if not (isinstance(k, int) and 2 <= k <= len(names)):
        raise UtrackError(f"folds must be an integer in [2, {len(names)}], got {folds!r}")
    groups = [names[i::k] for i in range(k)]

    def best(on: Sequence[str]) -> str:
        # Ties keep the earlier candidate (the default first).
        return max(labels, key=lambda lab: (
            objective_value(pool_scores([scores[lab][n] for n in on]), objective),
            -labels.index(lab),
        ))

    fold_choices: dict[str, str] = {}
    for group in groups:
        choice = best([n for n in names if n not in group])
        for n in group:
            fold_choices[n] = choice
    tuned = pool_scores([scores[fold_choices[n]][n] for n in names])
    default = pool_scores([scores[labels[0]][n] for n in names])
    if combined is None:
        everything = {lab: pool_scores([scores[lab][n] for n in names]) for lab in labels}
        chosen = best(names)
    else:
        missing = [lab for lab in labels if lab not in combined]
        if missing:
            raise UtrackError(f"combined has no scores for candidate(s) {missing}")
        everything = {lab: _headline(combined[lab]) for lab in labels}
        chosen = max(labels, key=lambda lab: (
            objective_value(everything[lab], objective), -labels.index(lab)
        ))
    return CrossValidation(
        chosen=chosen,
        fold_choices=fold_choices,
        tuned=tuned,
        default=default,
        all_sequences=everything,
        default_label=labels[0],
        tuning_pays=objective_value(tuned, objective) > objective_value(default, objective),
    )
