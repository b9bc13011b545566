"""Detection, ground-truth and result files (NumPy and the standard library only).

Formats (specified in ``docs/formats.md``):

* ``utrack-detections`` v1, our versioned text format for per-frame detections with box
  covariances: :func:`read_detections`, :func:`write_detections`,
  :class:`DetectionWriter`;
* MOTChallenge ``det.txt``, ``gt.txt``, tracker results and ``seqinfo.ini``:
  :func:`read_mot_detections`, :func:`read_mot_ground_truth`, :func:`read_mot_results`,
  :func:`write_mot_results`, :func:`read_seqinfo`;
* BDD100K box tracking (Scalabel JSON): :func:`read_bdd100k`, :func:`write_bdd100k`.

Conventions: frames count from 1; boxes are xyxy pixels; frames without rows are absent
from what the readers return (:func:`iter_frames` fills them in); every writer is atomic
(:func:`~utrack_core.io.atomic.atomic_write`); every malformed input raises
:class:`~utrack_core.errors.FormatError` whose message starts with ``path:line:``.
"""

from __future__ import annotations

from ..errors import FormatError
from .annotations import UNKNOWN, Annotations
from .atomic import atomic_write
from .bdd100k import (
    BDD100K_CLASS_IDS,
    BDD100K_DISTRACTOR_CLASSES,
    BDD100K_TRACKING_CLASSES,
    read_bdd100k,
    write_bdd100k,
)
from .frames import iter_frames
from .layout import (
    DetectionFileSummary,
    find_detection_files,
    gt_sequence_name,
    sequence_name,
    summarize_detection_file,
)
from .mot import (
    ScoreMode,
    read_mot_detections,
    read_mot_ground_truth,
    read_mot_ground_truth_rows,
    read_mot_results,
    write_mot_results,
)
from .native import FORMAT_VERSION, DetectionWriter, read_detections, write_detections
from .seqinfo import SeqInfo, read_seqinfo

__all__ = [
    "BDD100K_CLASS_IDS",
    "BDD100K_DISTRACTOR_CLASSES",
    "BDD100K_TRACKING_CLASSES",
    "FORMAT_VERSION",
    "UNKNOWN",
    "Annotations",
    "DetectionFileSummary",
    "DetectionWriter",
    "FormatError",
    "ScoreMode",
    "SeqInfo",
    "atomic_write",
    "find_detection_files",
    "gt_sequence_name",
    "iter_frames",
    "read_bdd100k",
    "read_detections",
    "read_mot_detections",
    "read_mot_ground_truth",
    "read_mot_ground_truth_rows",
    "read_mot_results",
    "read_seqinfo",
    "sequence_name",
    "summarize_detection_file",
    "write_bdd100k",
    "write_detections",
    "write_mot_results",
]
