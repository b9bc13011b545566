"""Result objects of the tracking evaluation, their JSON shape, and a table formatter.

Scores are in percent, as TrackEval prints them: ``HOTA`` is ``100 * mean`` over TrackEval's
19 localisation thresholds ``alpha = 0.05 ... 0.95``, ``MOTA``/``IDF1`` are ``100 *`` the
fraction. Counts are plain integers. ``IDs`` is the number of identity switches (TrackEval's
``IDSW``), as the papers' tables call it; the number of predicted track ids is ``Track_IDs``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from ..errors import UtrackError

__all__ = [
    "DEFAULT_COLUMNS",
    "ClassResult",
    "EvaluationResult",
    "TrackingScores",
    "format_table",
    "relative_change",
]

#: Columns of :func:`format_table` and of the ``combined`` entry that the CLI guarantees.
DEFAULT_COLUMNS: tuple[str, ...] = ("HOTA", "DetA", "AssA", "MOTA", "IDF1", "FP", "FN", "IDs")


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackingScores:
    """TrackEval scores of one sequence, one class, or a combination.

    Attributes
    ----------
    HOTA, DetA, AssA, DetRe, DetPr, AssRe, AssPr, LocA : float
        HOTA family (Luiten et al., IJCV 2021), percent, averaged over ``alpha``.
    MOTA, MOTP : float
        CLEAR MOT accuracy and precision (MOTP: mean IoU of matches), percent.
    IDF1, IDP, IDR : float
        Identity F1, precision and recall (Ristani et al., 2016), percent.
    TP, FP, FN : int
        CLEAR true positives, false positives, false negatives (boxes, IoU >= 0.5).
    IDs : int
        Identity switches (TrackEval ``IDSW``).
    Frag, MT, PT, ML : int
        Fragmentations; mostly tracked, partially tracked, mostly lost gt tracks.
    IDTP, IDFP, IDFN : int
        Identity true positives, false positives, false negatives.
    GT_Dets, Dets : int
        Ground-truth boxes and predicted boxes counted after preprocessing.
    GT_IDs, Track_IDs : int
        Distinct ground-truth ids and predicted track ids after preprocessing.
    """

    HOTA: float
    DetA: float
    AssA: float
    DetRe: float
    DetPr: float
    AssRe: float
    AssPr: float
    LocA: float
    MOTA: float
    MOTP: float
    IDF1: float
    IDP: float
    IDR: float
    TP: int
    FP: int
    FN: int
    IDs: int
    Frag: int
    MT: int
    PT: int
    ML: int
    IDTP: int
    IDFP: int
    IDFN: int
    GT_Dets: int
    Dets: int
    GT_IDs: int
    Track_IDs: int

    def to_dict(self) -> dict[str, float | int]:
        """All scores as a flat ``{name: value}`` dict (floats in percent, ints as counts).

        Returns
        -------
        dict of str to float or int
            Keys in attribute order, starting with ``HOTA``.
        """
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


_SCORE_NAMES: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(TrackingScores))
_FLOAT_NAMES: frozenset[str] = frozenset(
    f.name for f in dataclasses.fields(TrackingScores) if f.type in (float, "float")
)


@dataclass(frozen=True, slots=True, kw_only=True)
class ClassResult:
    """Scores of one class: combined over sequences, and per sequence.

    Attributes
    ----------
    combined : TrackingScores
        TrackEval's ``COMBINED_SEQ`` for this class (sums of counts, HOTA recombined).
    sequences : mapping of str to TrackingScores
        One entry per sequence, in evaluation (sorted) order.
    """

    combined: TrackingScores
    sequences: Mapping[str, TrackingScores]

    def __post_init__(self) -> None:
        object.__setattr__(self, "sequences", MappingProxyType(dict(self.sequences)))

    def to_dict(self) -> dict[str, Any]:
        """Return ``{"combined": {...}, "sequences": {name: {...}}}``.

        Returns
        -------
        dict
            JSON-serialisable nested dict.
        """
        return {
            "combined": self.combined.to_dict(),
            "sequences": {name: s.to_dict() for name, s in self.sequences.items()},
        }


@dataclass(frozen=True, slots=True, kw_only=True)
class EvaluationResult:
    """TrackEval scores of one tracker on one benchmark.

    Attributes
    ----------
    benchmark : str
        ``"MOT17"``, ``"MOT20"``, ..., or ``"BDD100K"``.
    classes : tuple of str
        Evaluated classes, in TrackEval's order.
    combined : TrackingScores
        The headline row. With one class, that class combined over sequences. With
        several classes, the class mean over `averaged_classes` (the ``m`` metrics of
        BDD100K: ``combined.HOTA`` is mHOTA, ``combined.MOTA`` mMOTA, ``combined.IDF1``
        mIDF1; counts such as FP are summed over those classes), as TrackEval's
        ``combine_classes_class_averaged``.
    sequences : mapping of str to TrackingScores
        Per sequence, combined over classes the same way as `combined`.
    per_class : mapping of str to ClassResult
        Per class, combined over sequences and per sequence.
    averaged_classes : tuple of str
        Classes that entered the class mean (all of `classes`, or the non-empty ones).
    detection_averaged : TrackingScores or None
        Several classes only: all classes pooled as one (TrackEval's
        ``combine_classes_det_averaged``, its ``cls_comb_det_av``); else None.
    """

    benchmark: str
    classes: tuple[str, ...]
    combined: TrackingScores
    sequences: Mapping[str, TrackingScores]
    per_class: Mapping[str, ClassResult]
    averaged_classes: tuple[str, ...]
    detection_averaged: TrackingScores | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "sequences", MappingProxyType(dict(self.sequences)))
        object.__setattr__(self, "per_class", MappingProxyType(dict(self.per_class)))

    @property
    def is_multiclass(self) -> bool:
        """Whether more than one class was evaluated (then `combined` is a class mean)."""
        return len(self.classes) > 1

    def m_metrics(self) -> dict[str, float]:
        """Return the class means under the names of the BDD100K tables.

        Returns
        -------
        dict of str to float
            ``{"mHOTA", "mMOTA", "mIDF1"}`` in percent (equal to the single class's
            HOTA, MOTA, IDF1 when one class was evaluated).
        """
        return {
            "mHOTA": self.combined.HOTA,
            "mMOTA": self.combined.MOTA,
            "mIDF1": self.combined.IDF1,
        }

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON shape that ``utrack eval --json`` writes.

        Returns
        -------
        dict
            ``{"benchmark", "classes", "averaged_classes", "combined": {HOTA, DetA, AssA,
            MOTA, IDF1, FP, FN, IDs, ...}, "sequences": {name: {...}}, "per_class":
            {class: {"combined", "sequences"}}}``, plus ``"m_metrics"`` and
            ``"detection_averaged"`` when several classes were evaluated. Scores in
            percent, counts as ints; JSON-serialisable.
        """
        out: dict[str, Any] = {
            "benchmark": self.benchmark,
            "classes": list(self.classes),
            "averaged_classes": list(self.averaged_classes),
            "combined": self.combined.to_dict(),
            "sequences": {name: s.to_dict() for name, s in self.sequences.items()},
            "per_class": {name: c.to_dict() for name, c in self.per_class.items()},
        }
        if self.is_multiclass:
            out["m_metrics"] = self.m_metrics()
            if self.detection_averaged is not None:
                out["detection_averaged"] = self.detection_averaged.to_dict()
        return out

    def format_table(
        self,
        *,
        columns: Sequence[str] = DEFAULT_COLUMNS,
        precision: int = 2,
        markdown: bool = False,
    ) -> str:
        """Shortcut for :func:`format_table` on this result.

        Parameters
        ----------
        columns : sequence of str, default DEFAULT_COLUMNS
            Score names (attributes of :class:`TrackingScores`).
        precision : int, default 2
            Decimals of the percent scores.
        markdown : bool, default False
            Markdown pipe table instead of aligned plain text.

        Returns
        -------
        str
            The table, one line per row, no trailing newline.
        """
        return format_table(self, columns=columns, precision=precision, markdown=markdown)


def _check_columns(columns: Sequence[str]) -> list[str]:
    cols = list(columns)
    unknown = [c for c in cols if c not in _SCORE_NAMES]
    if unknown or not cols:
        raise UtrackError(
            f"columns must be non-empty names from {list(_SCORE_NAMES)}, got unknown {unknown}"
            if unknown
            else "columns must name at least one score"
        )
    return cols


def format_table(
    result: EvaluationResult,
    *,
    columns: Sequence[str] = DEFAULT_COLUMNS,
    precision: int = 2,
    markdown: bool = False,
) -> str:
    """Format a result as a table, one row per sequence (or per class) plus the combination.

    Parameters
    ----------
    result : EvaluationResult
        What :func:`~utrack_core.eval.evaluate_mot_challenge` or
        :func:`~utrack_core.eval.evaluate_bdd100k` returned.
    columns : sequence of str, default DEFAULT_COLUMNS
        Score names, attributes of :class:`TrackingScores`.
    precision : int, default 2
        Decimals of the percent scores (counts are printed as integers).
    markdown : bool, default False
        A markdown pipe table instead of aligned plain text.

    Returns
    -------
    str
        With one class: a row per sequence, then ``COMBINED``. With several classes: a
        row per class (combined over sequences), then ``CLASS MEAN`` (the ``m`` metrics)
        and ``ALL DETECTIONS`` (classes pooled). No trailing newline.

    Raises
    ------
    UtrackError
        On an unknown column name or a negative `precision`.
    """
    cols = _check_columns(columns)
    if isinstance(precision, bool) or not isinstance(precision, int) or precision < 0:
        raise UtrackError(f"precision must be an int >= 0, got {precision!r}")
    rows: list[tuple[str, TrackingScores]]
    if result.is_multiclass:
        first = "class"
        rows = [(name, c.combined) for name, c in result.per_class.items()]
        rows.append(("CLASS MEAN", result.combined))
        if result.detection_averaged is not None:
            rows.append(("ALL DETECTIONS", result.detection_averaged))
    else:
        first = "sequence"
        rows = [*result.sequences.items(), ("COMBINED", result.combined)]

    def cell(name: str, scores: TrackingScores) -> str:
        value = getattr(scores, name)
        if name in _FLOAT_NAMES:
            return "nan" if math.isnan(value) else f"{value:.{precision}f}"
        return str(value)

    table = [[first, *cols]] + [[label, *(cell(c, s) for c in cols)] for label, s in rows]
    if markdown:
        lines = ["| " + " | ".join(table[0]) + " |", "| --- |" + " ---: |" * len(cols)]
        lines += ["| " + " | ".join(r) + " |" for r in table[1:]]
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in table) for i in range(len(table[0]))]
    return "\n".join(
        "  ".join(
            [r[0].ljust(widths[0]), *(v.rjust(w) for v, w in zip(r[1:], widths[1:], strict=True))]
        )
        for r in table
    )


def relative_change(
    result: EvaluationResult, baseline: EvaluationResult, *, metric: str = "IDs"
) -> float:
    """Relative change of a combined score against a baseline, in percent.

    The paper's Table I reports the identity switches of each method with their change
    relative to the baseline tracker, e.g. ``IDs 150 (-10.2 %)`` against 167.

    Parameters
    ----------
    result, baseline : EvaluationResult
        The method and the baseline, evaluated on the same data.
    metric : str, default "IDs"
        A :class:`TrackingScores` attribute.

    Returns
    -------
    float
        ``100 * (result - baseline) / baseline`` of ``combined.<metric>``.

    Raises
    ------
    UtrackError
        On an unknown `metric` or a baseline value of 0.

    Examples
    --------
    >>> from dataclasses import replace
    >>> s = TrackingScores(**dict.fromkeys(TrackingScores.__dataclass_fields__, 0))
    >>> base = EvaluationResult(benchmark="MOT17", classes=("pedestrian",), sequences={},
    ...     per_class={}, averaged_classes=("pedestrian",), combined=replace(s, IDs=200))
    >>> new = replace(base, combined=replace(s, IDs=150))
    >>> relative_change(new, base)
    -25.0
    """
    _check_columns([metric])
    ref = getattr(baseline.combined, metric)
    if ref == 0:
        raise UtrackError(f"the baseline's {metric} is 0; a relative change is undefined")
    return float(100.0 * (getattr(result.combined, metric) - ref) / ref)
