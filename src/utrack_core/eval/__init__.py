"""Evaluation: TrackEval scores, the MOT17 half-val split, probabilistic detection quality.

Not imported by ``utrack_core`` itself; ``import utrack_core.eval`` needs only NumPy.
Whether one tracker beats another beyond what the choice of sequences explains:
:func:`paired_bootstrap`. The tracking scores (:func:`evaluate_mot_challenge`,
:func:`evaluate_bdd100k`) need the
optional extra ``pip install 'utrack-core[eval]'`` (TrackEval and SciPy), imported when
they are called. See ``docs/evaluation.md``.
"""

from __future__ import annotations

from .half_split import (
    FrameSplit,
    half_split_range,
    sequence_length,
    slice_frames,
    slice_mot_file,
    write_half_split_gt,
)
from .probabilistic import (
    CornerCoverage,
    ProbabilisticQuality,
    corner_coverage,
    energy_score,
    gaussian_nll,
    match_boxes_by_iou,
    probabilistic_quality,
)
from .ranking import auroc, midranks, partial_spearman, stratified_auroc
from .results import (
    DEFAULT_COLUMNS,
    ClassResult,
    EvaluationResult,
    TrackingScores,
    format_table,
    relative_change,
)
from .significance import BOOTSTRAP_METRICS, PairedDifference, paired_bootstrap, recombine
from .tracking import (
    BDD100K_CLASSES,
    BDD100KClass,
    MOTBenchmark,
    evaluate_bdd100k,
    evaluate_mot_challenge,
)

__all__ = [
    "BDD100K_CLASSES",
    "BOOTSTRAP_METRICS",
    "DEFAULT_COLUMNS",
    "BDD100KClass",
    "ClassResult",
    "CornerCoverage",
    "EvaluationResult",
    "FrameSplit",
    "MOTBenchmark",
    "PairedDifference",
    "ProbabilisticQuality",
    "TrackingScores",
    "auroc",
    "corner_coverage",
    "energy_score",
    "evaluate_bdd100k",
    "evaluate_mot_challenge",
    "format_table",
    "gaussian_nll",
    "half_split_range",
    "match_boxes_by_iou",
    "midranks",
    "paired_bootstrap",
    "partial_spearman",
    "probabilistic_quality",
    "recombine",
    "relative_change",
    "sequence_length",
    "slice_frames",
    "slice_mot_file",
    "stratified_auroc",
    "write_half_split_gt",
]
