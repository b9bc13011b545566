"""The MOT17 half split used by ByteTrack and OC-SORT ("half-val"), and frame slicing.

Every MOT17 *train* sequence of ``n`` frames is cut in two at its middle:

* ``"first_half"`` (ByteTrack's ``train_half``): original frames ``1 ... n//2 + 1``;
* ``"second_half"`` (ByteTrack's ``val_half``, the ablation/validation set of both
  papers): original frames ``n//2 + 2 ... n``, renumbered from 1, so that val frame ``k``
  is original frame ``k + n//2 + 1``;
* ``"all"``: frames ``1 ... n``.

The two halves do not overlap and together cover every frame. ``n // 2 + 1`` frames go to
the first half, ``n - n // 2 - 1`` to the second (e.g. 301 and 299 of MOT17-02's 600).

The split follows ``tools/convert_mot17_to_coco.py`` of ifzhang/ByteTrack (MIT, (c) 2021
Yifu Zhang), whose ``image_range`` is ``[0, n//2]`` for ``train_half`` and
``[n//2 + 1, n - 1]`` (0-based) for ``val_half``. The ground-truth rows are written in the
same text format as its ``gt_{split}.txt`` files (integer columns, visibility ``%.6f``
after a float32 round trip), so :func:`write_half_split_gt` reproduces the reference
``gt_val_half`` folder byte for byte. Changes: our own code; one folder per sequence in the
layout TrackEval reads, with ``seqinfo.ini`` (``seqLength`` = split length) and a seqmap.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Literal, get_args

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray
from ..errors import FormatError, UtrackError
from ..io.atomic import atomic_write
from ..io.mot import read_mot_ground_truth_rows
from ._mot_checks import check_gt_frames
from ._seqinfo import SEQINFO_NAME, find_sequences, read_seqinfo, seqinfo_length, write_seqinfo

__all__ = [
    "FrameSplit",
    "half_split_range",
    "sequence_length",
    "slice_frames",
    "slice_mot_file",
    "write_half_split_gt",
]

#: Frames of a sequence: all, or the first / second half (MOT17 half-val protocol).
FrameSplit = Literal["all", "first_half", "second_half"]
_SPLITS: tuple[str, ...] = get_args(FrameSplit)

#: Columns of a MOTChallenge gt row that :func:`write_half_split_gt` needs:
#: frame, id, x, y, w, h, conf (0 = ignore), class, visibility.
_GT_COLUMNS = 9
#: Columns of a MOT15 gt row: frame, id, x, y, w, h, conf, X, Y, Z (world coordinates).
_MOT15_COLUMNS = 10
#: Name of the seqmap file written next to the sequence folders (TrackEval's format).
SEQMAP_NAME = "seqmap.txt"


def _check_split(split: str) -> None:
    if split not in _SPLITS:
        raise UtrackError(f"split must be one of {list(_SPLITS)}, got {split!r}")


def half_split_range(num_frames: int, split: FrameSplit) -> tuple[int, int]:
    """Original frame range of a split of a sequence.

    Parameters
    ----------
    num_frames : int
        Length ``n`` of the full sequence (``seqLength`` of its ``seqinfo.ini``), >= 1.
    split : {"all", "first_half", "second_half"}
        ``"first_half"``: frames ``1 ... n//2 + 1``; ``"second_half"``: frames
        ``n//2 + 2 ... n`` (the MOT17 half-val set); ``"all"``: ``1 ... n``.

    Returns
    -------
    tuple of int
        ``(first, last)``, 1-based original frame numbers, both inclusive. The split has
        ``last - first + 1`` frames; that is 0 for the second half of a 1- or 2-frame
        sequence (then ``last == first - 1``).

    Raises
    ------
    UtrackError
        If `num_frames` is not a positive integer or `split` is unknown.

    Examples
    --------
    >>> half_split_range(600, "first_half"), half_split_range(600, "second_half")
    ((1, 301), (302, 600))
    >>> half_split_range(525, "second_half")  # MOT17-09: 262 val frames
    (264, 525)
    """
    _check_split(split)
    if isinstance(num_frames, bool) or not isinstance(num_frames, int | np.integer):
        raise UtrackError(f"num_frames must be an int, got {type(num_frames).__name__}")
    n = int(num_frames)
    if n < 1:
        raise UtrackError(f"num_frames must be >= 1, got {n}")
    if split == "first_half":
        return 1, n // 2 + 1
    if split == "second_half":
        return n // 2 + 2, n
    return 1, n


def sequence_length(seq_dir: str | os.PathLike[str]) -> int:
    """Read the number of frames of a MOTChallenge sequence from its ``seqinfo.ini``.

    Parameters
    ----------
    seq_dir : str or PathLike
        The sequence folder (``.../MOT17-02-FRCNN``) that holds ``seqinfo.ini``.

    Returns
    -------
    int
        ``seqLength`` (>= 1).

    Raises
    ------
    UtrackError
        If ``seqinfo.ini`` is missing.
    FormatError
        If it has no ``[Sequence]`` section or no valid ``seqLength``.
    """
    path = Path(seq_dir) / SEQINFO_NAME
    return seqinfo_length(read_seqinfo(path), path)


def _frame_numbers(frames: FloatArray, num_frames: int, where: str) -> npt.NDArray[np.int64]:
    ok = np.isfinite(frames) & (frames == np.round(frames))
    if not ok.all():
        row = int(np.flatnonzero(~ok)[0])
        raise UtrackError(f"{where}: frame numbers must be integers (row {row}: {frames[row]!r})")
    out = frames.astype(np.int64)
    bad = (out < 1) | (out > num_frames)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise UtrackError(
            f"{where}: frame {int(out[row])} (row {row}) is outside 1..{num_frames}, "
            "the length of the sequence; pass the full sequence's seqLength as num_frames"
        )
    return out


def slice_frames(
    rows: npt.ArrayLike,
    *,
    num_frames: int,
    split: FrameSplit,
    renumber: bool = True,
) -> FloatArray:
    """Keep the rows of a MOTChallenge-style array that fall in a split.

    Parameters
    ----------
    rows : array_like, shape (N, C)
        One row per box, C >= 1, frame number (1-based, integral) in column 0, e.g. the
        ``frame, id, x, y, w, h, score, ...`` rows of a detection or result file.
    num_frames : int
        Length of the full sequence (its ``seqLength``).
    split : {"all", "first_half", "second_half"}
        See :func:`half_split_range`.
    renumber : bool, default True
        Renumber the frames of the split from 1 (as the half-val gt is numbered).
        With False the original frame numbers are kept.

    Returns
    -------
    ndarray of float64, shape (M, C)
        The rows in the split, in their original order, M <= N.

    Raises
    ------
    UtrackError
        If `rows` is not 2-d, or a frame is not an integer in ``1 ... num_frames``.

    Examples
    --------
    >>> rows = np.array([[1, 7, 0.9], [4, 7, 0.8], [5, 8, 0.7]])
    >>> slice_frames(rows, num_frames=5, split="second_half")  # frames 4..5 -> 1..2
    array([[1. , 7. , 0.8],
           [2. , 8. , 0.7]])
    """
    first, last = half_split_range(num_frames, split)
    arr = np.asarray(rows, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] < 1:
        raise UtrackError(f"rows must have shape (N, C) with C >= 1, got {arr.shape}")
    frames = _frame_numbers(arr[:, 0], int(num_frames), "rows")
    keep = (frames >= first) & (frames <= last)
    out = arr[keep].copy()
    if renumber:
        out[:, 0] -= first - 1
    return out


def slice_mot_file(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str],
    *,
    num_frames: int,
    split: FrameSplit,
    renumber: bool = True,
) -> int:
    """Write the lines of a MOTChallenge text file that fall in a split.

    Works on the text, so every column but the frame keeps its exact spelling
    (``889.700`` stays ``889.700``).

    Parameters
    ----------
    src : str or PathLike
        Comma-separated file with the 1-based frame number in the first column
        (``det.txt``, a result file ``<seq>.txt``, ``gt.txt``).
    dst : str or PathLike
        Output file; its parent folders are created. May not be `src`.
    num_frames : int
        Length of the full sequence (its ``seqLength``).
    split : {"all", "first_half", "second_half"}
        See :func:`half_split_range`.
    renumber : bool, default True
        Renumber the frames of the split from 1; with False the first column is
        copied unchanged.

    Returns
    -------
    int
        Number of lines written (blank lines of `src` are dropped).

    Raises
    ------
    UtrackError
        If `src` does not exist or `dst` is the same file.
    FormatError
        If a line's first field is not an integer frame in ``1 ... num_frames``
        (the message gives the line number).
    """
    first, last = half_split_range(num_frames, split)
    src_path, dst_path = Path(src), Path(dst)
    if not src_path.is_file():
        raise UtrackError(f"input file {src_path} does not exist")
    if dst_path.exists() and dst_path.resolve() == src_path.resolve():
        raise UtrackError(f"dst must differ from src, both are {src_path}")
    kept = _split_lines(src_path, num_frames, first, last, renumber=renumber)
    dst_path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(dst_path) as fh:
        fh.write("".join(kept))
    return len(kept)


def _split_lines(
    src_path: Path, num_frames: int, first: int, last: int, *, renumber: bool
) -> list[str]:
    """Return the lines of `src_path` whose frame lies in ``first ... last``, text as it is."""
    kept: list[str] = []
    with src_path.open(encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            text = line.strip()
            if not text:
                continue
            head, sep, rest = text.partition(",")
            try:
                value = float(head)
            except ValueError:
                raise FormatError(src_path, lineno, f"frame {head!r} is not a number") from None
            if not value.is_integer() or not 1 <= value <= num_frames:
                raise FormatError(
                    src_path, lineno, f"frame {head!r} is not an integer in 1..{num_frames}"
                )
            frame = int(value)
            if first <= frame <= last:
                if renumber:
                    text = f"{frame - first + 1}{sep}{rest}"
                kept.append(text + "\n")
    return kept


def _split_gt_text(
    gt_path: Path, rows: FloatArray, num_frames: int, first: int, last: int
) -> str:
    """Format the split's gt rows as ByteTrack's ``gt_{split}.txt`` does (MOT16/17/20).

    MOT15's 10 columns (``conf, X, Y, Z`` world coordinates after the box) have no class
    and visibility to write that way: their lines are kept as they are, frames renumbered.
    """
    if rows.shape[1] == _MOT15_COLUMNS:
        return "".join(_split_lines(gt_path, num_frames, first, last, renumber=True))
    text = gt_path.read_text(encoding="utf-8")
    if not text.strip():
        return ""
    try:
        # float32, as convert_mot17_to_coco.py loads it: the %.6f visibility depends on it.
        anns = np.loadtxt(io.StringIO(text), dtype=np.float32, delimiter=",", ndmin=2)
    except ValueError as exc:
        raise FormatError(gt_path, None, f"not a numeric comma-separated gt file ({exc})") from None
    if anns.shape[1] < _GT_COLUMNS:
        raise FormatError(
            gt_path,
            None,
            f"gt rows need {_GT_COLUMNS} columns (frame, id, x, y, w, h, conf, class, "
            f"visibility), got {anns.shape[1]}",
        )
    frames = anns[:, 0].astype(np.int64)
    out = anns[(frames >= first) & (frames <= last)]
    out[:, 0] -= first - 1
    return "".join(
        ",".join([*(str(int(v)) for v in row[:8]), f"{float(row[8]):.6f}"]) + "\n" for row in out
    )


def write_half_split_gt(
    mot_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    split: FrameSplit = "second_half",
    sequences: Sequence[str] | None = None,
) -> list[str]:
    """Build the ground truth of a split (default: MOT17 half-val) in TrackEval's layout.

    For each sequence ``<seq>`` of `mot_dir` (``<seq>/gt/gt.txt`` + ``<seq>/seqinfo.ini``,
    the MOTChallenge train layout) this writes

    * ``out_dir/<seq>/gt/gt.txt``: the gt rows whose frame lies in the split, in file
      order, frames renumbered from 1, as ``frame,id,x,y,w,h,conf,class,visibility`` with
      integer columns and ``%.6f`` visibility (ByteTrack's ``gt_val_half.txt`` format);
      MOT15's 10-column rows keep their text, but for the frame;
    * ``out_dir/<seq>/seqinfo.ini``: the original keys in order, ``seqLength`` replaced by
      the split length;
    * ``out_dir/seqmap.txt``: ``name`` then one sequence per line.

    Parameters
    ----------
    mot_dir : str or PathLike
        Folder of sequences, e.g. ``MOT17/train``.
    out_dir : str or PathLike
        Destination, created if needed; existing files of the same names are replaced,
        each atomically (:func:`~utrack_core.io.atomic.atomic_write`). Every input is
        read and checked before the first file is written.
    split : {"second_half", "first_half", "all"}, default "second_half"
        See :func:`half_split_range`. ``"second_half"`` gives ``gt_val_half``,
        ``"first_half"`` ByteTrack's ``gt_train_half``.
    sequences : sequence of str, optional
        Sequence folder names to convert, in this order; default every subfolder of
        `mot_dir` holding a ``seqinfo.ini`` or a ``gt/`` folder, sorted.

    Returns
    -------
    list of str
        The sequence names written, in seqmap order.

    Raises
    ------
    UtrackError
        If a folder, ``gt/gt.txt`` or ``seqinfo.ini`` is missing, or the split of a
        sequence is empty.
    FormatError
        If a ``seqinfo.ini`` cannot be parsed, or a ``gt.txt`` row is malformed or has a
        frame beyond ``seqLength`` (``path:line: ...``; such rows would silently drop out
        of the split).

    Notes
    -----
    ``gt.txt`` is parsed as float32, exactly like ByteTrack's converter, and the integer
    columns are truncated with ``int()``; MOT17 gt holds integers, so nothing changes.
    Rows of ignored classes and ``conf == 0`` are kept: TrackEval's preprocessing needs
    them to remove tracker boxes on distractors.
    """
    _check_split(split)
    root = Path(mot_dir)
    names = find_sequences(root, sequences)
    jobs: list[tuple[str, Path, dict[str, str], int, int, int]] = []
    for name in names:
        ini_path = root / name / SEQINFO_NAME
        info = read_seqinfo(ini_path)
        length = seqinfo_length(info, ini_path)
        first, last = half_split_range(length, split)
        if last < first:
            raise UtrackError(f"sequence {name}: the {split} split of its frames is empty")
        gt_path = root / name / "gt" / "gt.txt"
        if not gt_path.is_file():
            raise UtrackError(f"missing ground truth: {gt_path} does not exist")
        jobs.append((name, gt_path, info, length, first, last))
    texts = {}
    for name, gt_path, _, length, first, last in jobs:  # every input is read before any write
        rows, lines = read_mot_ground_truth_rows(gt_path)
        check_gt_frames(gt_path, rows, lines, length, ini_path=root / name / SEQINFO_NAME)
        texts[name] = _split_gt_text(gt_path, rows, length, first, last)
    out_root = Path(out_dir)
    for name, _, info, _, first, last in jobs:
        seq_out = out_root / name
        (seq_out / "gt").mkdir(parents=True, exist_ok=True)
        with atomic_write(seq_out / "gt" / "gt.txt") as fh:
            fh.write(texts[name])
        write_seqinfo(seq_out / SEQINFO_NAME, {**info, "seqLength": str(last - first + 1)})
    out_root.mkdir(parents=True, exist_ok=True)
    with atomic_write(out_root / SEQMAP_NAME) as fh:
        fh.write("name\n" + "".join(f"{name}\n" for name in names))
    return names
