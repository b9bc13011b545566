"""Training data for covariance models: detections matched to ground truth, by split.

A *sequence* is a detection file (MOTChallenge ``det.txt`` rows or ``utrack-detections``)
plus a MOTChallenge ground-truth folder ``<seq>/gt/gt.txt`` with ``<seq>/seqinfo.ini``.
Only the ground-truth frames of the requested split are used (``frames=`` of the reader),
so a fit never depends on ground truth outside its split.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._typing import FloatArray, IntArray
from ..detections import Detections
from ..errors import UtrackError
from ..eval.half_split import FrameSplit, half_split_range
from ..eval.probabilistic import match_boxes_by_iou
from ..io import ScoreMode, read_detections, read_mot_ground_truth, read_seqinfo
from .features import FEATURE_NAMES, detection_features

__all__ = [
    "MatchedDetections",
    "SequenceSource",
    "collect_matches",
    "find_sequences",
    "split_frames",
]

#: MOT17 pedestrian class in the gt class column.
PEDESTRIAN = 1


@dataclass(frozen=True)
class SequenceSource:
    """Where a sequence's detections and ground truth are.

    Attributes
    ----------
    name : str
        Sequence name (e.g. ``MOT17-09-FRCNN``).
    detections : Path
        Detection file.
    gt_dir : Path
        Folder holding ``gt/gt.txt`` and ``seqinfo.ini``.
    """

    name: str
    detections: Path
    gt_dir: Path


@dataclass(frozen=True)
class MatchedDetections:
    """Detections matched one-to-one to ground truth (IoU >= threshold), all frames stacked.

    Attributes
    ----------
    features : ndarray of float64, shape (K, F)
        :func:`~.features.detection_features` of each matched detection (computed with
        every detection of its frame).
    boxes : ndarray of float64, shape (K, 4)
        Detection boxes, xyxy pixels.
    gt_boxes : ndarray of float64, shape (K, 4)
        Matched ground-truth boxes, xyxy pixels.
    scores : ndarray of float64, shape (K,)
    sequence : ndarray of int64, shape (K,)
        Index into `sequence_names`.
    frames : ndarray of int64, shape (K,)
        Original frame numbers.
    sequence_names : tuple of str
    """

    features: FloatArray
    boxes: FloatArray
    gt_boxes: FloatArray
    scores: FloatArray
    sequence: IntArray
    frames: IntArray
    sequence_names: tuple[str, ...]

    @property
    def errors(self) -> FloatArray:
        """``gt - det`` corner errors (K, 4) in pixels."""
        return self.gt_boxes - self.boxes

    def __len__(self) -> int:
        return int(self.boxes.shape[0])

    @staticmethod
    def concatenate(parts: Sequence[MatchedDetections]) -> MatchedDetections:
        """Stack several sets (sequence indices are renumbered)."""
        names: list[str] = []
        seq = []
        for p in parts:
            seq.append(p.sequence + len(names))
            names.extend(p.sequence_names)
        f = len(FEATURE_NAMES)
        cat = np.concatenate
        return MatchedDetections(
            features=cat([p.features for p in parts]) if parts else np.zeros((0, f)),
            boxes=cat([p.boxes for p in parts]) if parts else np.zeros((0, 4)),
            gt_boxes=cat([p.gt_boxes for p in parts]) if parts else np.zeros((0, 4)),
            scores=cat([p.scores for p in parts]) if parts else np.zeros(0),
            sequence=cat(seq).astype(np.int64) if parts else np.zeros(0, dtype=np.int64),
            frames=cat([p.frames for p in parts]) if parts else np.zeros(0, dtype=np.int64),
            sequence_names=tuple(names),
        )


def split_frames(gt_dir: str | os.PathLike[str], split: FrameSplit) -> range:
    """Original frame numbers of a split of the sequence in `gt_dir` (from its seqinfo.ini).

    Parameters
    ----------
    gt_dir : str or PathLike
        Sequence folder with ``seqinfo.ini``.
    split : {"all", "first_half", "second_half"}
        The MOT17 half-val protocol (see :func:`~utrack_core.eval.half_split.half_split_range`).

    Returns
    -------
    range
        Inclusive frame range as a Python range.
    """
    info = read_seqinfo(Path(gt_dir) / "seqinfo.ini")
    first, last = half_split_range(info.seq_length, split)
    return range(first, last + 1)


def find_sequences(
    detections_dir: str | os.PathLike[str],
    gt_dir: str | os.PathLike[str],
    *,
    exclude: Iterable[str] = (),
) -> list[SequenceSource]:
    """Pair detection files ``<seq>.txt`` with ground-truth folders ``<seq>/`` by name.

    A detection file also pairs with a gt folder whose name differs only in a
    MOT17 detector suffix (``MOT17-02-SDP.txt`` with ``MOT17-02-FRCNN/``): the gt is the
    same for every detector copy of a MOT17 sequence.

    Parameters
    ----------
    detections_dir : str or PathLike
        Folder of ``<seq>.txt``, ``<seq>/det/det.txt`` or ``<seq>/det.txt`` detection files
        (:func:`~utrack_core.io.find_detection_files`), or one detection file.
    gt_dir : str or PathLike
        Folder of ``<seq>/gt/gt.txt`` + ``<seq>/seqinfo.ini``.
    exclude : iterable of str
        Sequence names (either spelling) to leave out; a name that matches no sequence
        is an error (a typo would otherwise exclude nothing).

    Returns
    -------
    list of SequenceSource
        Sorted by name.

    Raises
    ------
    UtrackError
        When a folder is missing, an `exclude` name is unknown, or no pair is found.
    """
    import difflib

    from ..io import find_detection_files, sequence_name

    ddir, gdir = Path(detections_dir), Path(gt_dir)
    if not gdir.is_dir():
        what = "is a file" if gdir.exists() else "does not exist"
        raise UtrackError(f"ground-truth folder {gdir} {what}; expected <seq>/gt/gt.txt folders")
    files = [(sequence_name(ddir), ddir)] if ddir.is_file() else find_detection_files(ddir)
    gts = {p.name: p for p in gdir.iterdir() if (p / "gt" / "gt.txt").is_file()}

    def stem(name: str) -> str:
        for suffix in ("-FRCNN", "-SDP", "-DPM"):
            if name.endswith(suffix):
                return name[: -len(suffix)]
        return name

    by_stem = {stem(k): v for k, v in gts.items()}
    exclude = list(exclude)
    known = {n for name, _ in files for n in (name, stem(name))} | set(gts) | set(by_stem)
    unknown = [e for e in exclude if e not in known and stem(e) not in known]
    if unknown:
        close = difflib.get_close_matches(unknown[0], sorted(known), n=2, cutoff=0.6)
        hint = f"; did you mean {' or '.join(close)}?" if close else ""
        raise UtrackError(
            f"exclude names no sequence: {', '.join(unknown)}{hint} (sequences: "
            f"{', '.join(sorted({stem(n) for n, _ in files}))})"
        )
    skip = set(exclude) | {stem(e) for e in exclude}
    out = []
    for name, det in files:
        gt = gts.get(name) or by_stem.get(stem(name))
        if gt is None or name in skip or gt.name in skip or stem(name) in skip:
            continue
        out.append(SequenceSource(gt.name, det, gt))
    if not out:
        left = " after --exclude" if exclude else ""
        raise UtrackError(
            f"no detection file in {ddir} pairs with a gt folder in {gdir}{left} (detections: "
            f"{', '.join(n for n, _ in files[:8])}; gt: {', '.join(sorted(gts)[:8]) or 'none'})"
        )
    return out


def collect_matches(
    source: SequenceSource,
    frames: range,
    *,
    iou_threshold: float = 0.5,
    min_score: float = 0.1,
    min_visibility: float = 0.0,
    scores: ScoreMode = "strict",
) -> MatchedDetections:
    """Match one sequence's detections to its ground truth on the given frames.

    Parameters
    ----------
    source : SequenceSource
        The sequence.
    frames : range
        Original frame numbers to use (a split from :func:`split_frames`).
    iou_threshold : float, keyword-only
        A detection matches a gt box when their IoU is at least this (greedy by IoU).
    min_score : float, keyword-only
        Detections with a lower score are ignored (0.1: the trackers' lowest threshold).
    min_visibility : float, keyword-only
        Ground-truth boxes less visible than this are ignored (MOT17 visibility column;
        rows without a visibility, e.g. MOT15's, are kept).
    scores : {"strict", "clip", "rescale"}, keyword-only
        Scores outside [0, 1] in a MOTChallenge file (see
        :func:`~utrack_core.io.read_mot_detections`).

    Returns
    -------
    MatchedDetections
        Pedestrian ground truth only (class 1 where the file has classes; rows with
        ``conf == 0`` are never used).
    """
    info = read_seqinfo(source.gt_dir / "seqinfo.ini")
    size = (float(info.im_width), float(info.im_height))
    gt = dict(read_mot_ground_truth(source.gt_dir / "gt" / "gt.txt", frames=frames))
    rows = read_detections(source.detections, frames=frames, scores=scores)
    feats, boxes, gts, kept_scores, fr = [], [], [], [], []
    for frame, dets in rows:
        keep = dets.scores >= min_score
        d: Detections = dets[keep]
        if len(d) == 0 or frame not in gt:
            continue
        g = gt[frame]
        # MOT15 has no visibility column (-1): the threshold applies only where it is known
        use = ~g.ignore & ((g.visibility < 0) | (g.visibility >= min_visibility))
        if (g.labels >= 0).any():
            use &= g.labels == PEDESTRIAN
        gb = g.boxes[use]
        if len(gb) == 0:
            continue
        pairs = match_boxes_by_iou(d.boxes, gb, iou_threshold=iou_threshold)
        if len(pairs) == 0:
            continue
        f = detection_features(d.boxes, d.scores, size)
        feats.append(f[pairs[:, 0]])
        boxes.append(d.boxes[pairs[:, 0]])
        gts.append(gb[pairs[:, 1]])
        kept_scores.append(d.scores[pairs[:, 0]])
        fr.append(np.full(len(pairs), frame, dtype=np.int64))
    k = sum(len(b) for b in boxes)
    return MatchedDetections(
        features=np.concatenate(feats) if feats else np.zeros((0, len(FEATURE_NAMES))),
        boxes=np.concatenate(boxes) if boxes else np.zeros((0, 4)),
        gt_boxes=np.concatenate(gts) if gts else np.zeros((0, 4)),
        scores=np.concatenate(kept_scores) if kept_scores else np.zeros(0),
        sequence=np.zeros(k, dtype=np.int64),
        frames=np.concatenate(fr) if fr else np.zeros(0, dtype=np.int64),
        sequence_names=(source.name,),
    )
