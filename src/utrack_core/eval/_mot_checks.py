"""Checks of MOTChallenge gt and result files before TrackEval sees them (private).

TrackEval's ``MotChallenge2DBox`` refuses bad data with messages that name no file or line
(``invalid gt classes -11 -9 -4``, a list of every frame beyond ``seqLength``) or, worse,
scores data of the wrong benchmark without a word (MOT17 ground truth under the MOT15 rules
counts distractors). Each check here mirrors one of its rules and names the file, the line
and the fix; what passes is what TrackEval accepts, so its own refusals are not reached.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import FormatError, UtrackError
from ..io._lines import fmt

__all__ = [
    "MOT_CLASS_IDS",
    "check_gt_file",
    "check_gt_frames",
    "check_result_file",
    "cli_split",
]

#: The class ids of TrackEval's MOTChallenge rules: 1 pedestrian, 2 person on vehicle, 3 car,
#: 4 bicycle, 5 motorbike, 6 non-motorised vehicle, 7 static person, 8 distractor, 9 occluder,
#: 10 occluder on the ground, 11 occluder full, 12 reflection, 13 crowd.
MOT_CLASS_IDS = frozenset(range(1, 14))
#: Column count of each gt layout (io.mot): MOT16/17/20 with class and visibility,
#: MOT15 with the world coordinates X, Y, Z.
_CLASS_LAYOUT, _MOT15_LAYOUT = 9, 10


def cli_split(split: str) -> str:
    """Return the command-line spelling of a split (``second_half`` -> ``second-half``)."""
    return split.replace("_", "-")


def check_gt_file(
    path: Path, seq_length: int, ini: Path, *, benchmark: str, preprocess: bool
) -> None:
    """Check a ``gt.txt`` against its ``seqLength`` and the benchmark's class rules.

    Raises
    ------
    FormatError
        ``path:line: ...`` for a malformed row (as :func:`~utrack_core.io.read_mot_ground_truth`),
        a frame beyond `seq_length`, a layout of another benchmark, a class TrackEval does not
        know, or a negative id on a row TrackEval keeps.
    """
    from ..io import read_mot_ground_truth_rows

    rows, lines = read_mot_ground_truth_rows(path)
    if not len(rows):
        return
    check_gt_frames(path, rows, lines, seq_length, ini_path=ini)
    if preprocess:
        _check_layout(path, rows, lines, benchmark)
    _check_gt_ids(path, rows, lines, pedestrians_only=preprocess and benchmark != "MOT15")


def check_gt_frames(
    path: Path, rows: np.ndarray, lines: np.ndarray, seq_length: int, *, ini_path: Path
) -> None:
    """Refuse gt rows beyond ``seqLength`` (TrackEval lists every such frame, naming no line)."""
    frames = rows[:, 0]
    beyond = np.flatnonzero(frames > seq_length)
    if beyond.size:
        k = int(beyond[0])
        raise FormatError(
            path,
            int(lines[k]),
            f"frame {fmt(frames[k])} is beyond seqLength={seq_length} of {ini_path} (the "
            f"ground truth runs to frame {fmt(frames.max())}); gt.txt and seqinfo.ini must "
            "describe the same sequence: fix one of them (the ground truth of a half split "
            "is written by `utrack gt split`, with seqLength set to the half's length)",
        )


def _check_layout(path: Path, rows: np.ndarray, lines: np.ndarray, benchmark: str) -> None:
    """Refuse a gt layout (columns) of another benchmark than the one whose rules score it."""
    ncols = rows.shape[1]
    if benchmark == "MOT15" and ncols == _CLASS_LAYOUT:
        raise FormatError(
            path,
            int(lines[0]),
            "9 columns frame,id,x,y,w,h,conf,class,visibility: MOT16/17/20 ground truth, but "
            "the MOT15 rules ignore the class column, so distractors (static people, "
            "reflections, people on vehicles) and non-pedestrian rows would count and change "
            "the scores; use --benchmark MOT17 (benchmark='MOT17'; MOT16 or MOT20 for those)",
        )
    if benchmark != "MOT15" and ncols == _MOT15_LAYOUT:
        raise FormatError(
            path,
            int(lines[0]),
            f"10 columns frame,id,x,y,w,h,conf,X,Y,Z: MOT15 ground truth, which has no class "
            f"column, but the {benchmark} rules read column 8 (X) as the class; use "
            "--benchmark MOT15 (benchmark='MOT15')",
        )
    if ncols == _CLASS_LAYOUT:
        classes = rows[:, 7]
        bad = np.flatnonzero(~np.isin(classes, sorted(MOT_CLASS_IDS)))
        if bad.size:
            k = int(bad[0])
            raise FormatError(
                path,
                int(lines[k]),
                f"class {fmt(classes[k])} is not a MOTChallenge class (1 pedestrian ... 12 "
                f"reflection, 13 crowd), which the {benchmark} rules need in column 8; fix the "
                "row, or for ground truth without classes use --benchmark MOT15",
            )


def _check_gt_ids(
    path: Path, rows: np.ndarray, lines: np.ndarray, *, pedestrians_only: bool
) -> None:
    """Name the first negative track id among the ground-truth rows TrackEval keeps.

    TrackEval indexes its id maps by id, so a negative one crashes it or wraps around; it
    drops zero-marked rows (``conf == 0``) and, with `pedestrians_only` (its preprocessing,
    MOT16/17/20), rows of other classes before building them, so those may carry any id.
    """
    kept = rows[:, 6] != 0
    if pedestrians_only and rows.shape[1] == _CLASS_LAYOUT:
        kept &= rows[:, 7] == 1
    bad = np.flatnonzero(kept & (rows[:, 1] < 0))
    if bad.size:
        k = int(bad[0])
        raise FormatError(
            path,
            int(lines[k]),
            f"track id must be >= 0, got {fmt(rows[k, 1])} (TrackEval indexes its id maps by "
            "id; a negative one crashes it or wraps around)",
        )


def check_result_file(path: Path, num_frames: int, where: str, hint: str) -> None:
    """Validate a result file (path:line errors) and its frames and class column.

    `num_frames` is the length of what it is scored against (``seqLength``, or the split's
    length), `where` says where that length comes from and `hint` what to do when a frame
    lies beyond it.
    """
    from ..io import read_mot_results

    frames = [f for f, _ in read_mot_results(path)]
    if frames and frames[-1] > num_frames:
        raise UtrackError(f"{path}: has frame {frames[-1]}, beyond {where}; {hint}")
    _check_result_classes(path)


def _check_result_classes(path: Path) -> None:
    """TrackEval reads column 8 of a result row as its class and refuses any above 1."""
    with open(path, "rb") as fh:
        for number, raw in enumerate(fh, start=1):
            parts = raw.split(b",")
            if len(parts) < 8:
                continue
            text = parts[7].decode(errors="replace").strip()
            try:
                value = float(text)
            except ValueError:
                continue  # read_mot_results judged the row; TrackEval fails on it elsewhere
            if math.isfinite(value) and int(value) > 1:
                raise FormatError(
                    path,
                    number,
                    f"column 8 is {text}, which TrackEval reads as class {int(value)}, and it "
                    "scores pedestrians only; MOTChallenge results hold -1 there "
                    "(frame,id,x,y,w,h,score,-1,-1,-1; 1 is accepted too): rewrite the column",
                )
