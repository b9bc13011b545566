"""Camera-motion files in BoT-SORT's GMC format (docs/camera_motion.md).

One line per frame of the full sequence, tab- (or space-) separated::

    frame  a11  a12  tx  a21  a22  ty

``frame`` counts from 0 and line ``k`` (0-based) is the warp from 0-based frame ``k - 1``
to frame ``k`` (previous-frame pixels to current-frame pixels); line 0 is the identity.
BoT-SORT (``tracker/gmc.py``, ``GMC.applyFile``, MIT) reads one line per processed frame,
from its first; with MOTChallenge's 1-based frame numbers, **MOT frame f is entered with
line f - 1** (the line whose first column is ``f - 1``), so a half split that starts at
frame ``f0`` uses lines ``f0 - 1`` onwards (its first warp moves no track: nothing is
tracked before ``f0``). BoT-SORT's own half-split files (``MOT17_ablation``) start at the
split instead; the files read here are always those of the full sequence.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._typing import FloatArray
from ..camera_motion import as_camera_warp
from ..errors import FormatError, UtrackError
from .atomic import atomic_write
from .layout import MOT17_DETECTOR_SUFFIXES

__all__ = ["find_gmc_file", "gmc_file_name", "read_gmc", "warp_into_frame", "write_gmc"]

_COLUMNS = 7


def gmc_file_name(sequence: str) -> str:
    """``GMC-<sequence>.txt`` with any MOT17 detector suffix removed.

    Examples
    --------
    >>> gmc_file_name("MOT17-09-SDP"), gmc_file_name("PETS09-S2L1")
    ('GMC-MOT17-09.txt', 'GMC-PETS09-S2L1.txt')
    """
    for suffix in MOT17_DETECTOR_SUFFIXES:
        if sequence.endswith(suffix):
            sequence = sequence[: -len(suffix)]
            break
    return f"GMC-{sequence}.txt"


def find_gmc_file(folder: str | os.PathLike[str], sequence: str) -> Path:
    """Return the camera-motion file of `sequence` in `folder`.

    ``GMC-<sequence>.txt`` when it exists, else the name without the MOT17 detector
    suffix (``MOT17-09-SDP`` and ``MOT17-09-FRCNN`` both find ``GMC-MOT17-09.txt``).

    Raises
    ------
    UtrackError
        When neither exists; the message lists what the folder holds.
    """
    folder = Path(folder)
    for name in (f"GMC-{sequence}.txt", gmc_file_name(sequence)):
        path = folder / name
        if path.is_file():
            return path
    held = sorted(p.name for p in folder.glob("GMC-*.txt"))
    shown = ", ".join(held[:8]) + (" ..." if len(held) > 8 else "") if held else "none"
    raise UtrackError(
        f"{folder}: no camera-motion file for sequence {sequence} (looked for "
        f"{gmc_file_name(sequence)}; GMC files there: {shown}); name it "
        f"{gmc_file_name(sequence)} or estimate one with `utrack camera-motion`"
    )


def read_gmc(path: str | os.PathLike[str], *, frames: int | None = None) -> FloatArray:
    """Read a GMC file into warps (N, 2, 3): ``warps[k]`` is line k, into 0-based frame k.

    Parameters
    ----------
    path : str or PathLike
        The file.
    frames : int, optional, keyword-only
        Frames of the sequence (``seqLength``); the file must have exactly that many
        lines.

    Returns
    -------
    ndarray of float64, shape (N, 2, 3)
        MOT frame ``f`` (1-based) is entered with ``warps[f - 1]``
        (:func:`warp_into_frame`).

    Raises
    ------
    FormatError
        ``path:line: ...`` for a line without 7 numbers, a frame column that is not the
        0-based line index (a missing or repeated frame), NaN or inf, a non-invertible
        warp, or a wrong number of lines.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise FormatError(os.fspath(path), None, f"not UTF-8 text ({exc.reason}); a GMC file is "
                          "lines of 'frame a11 a12 tx a21 a22 ty'") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise FormatError(os.fspath(path), None, "empty; a GMC file has one line "
                          "'frame a11 a12 tx a21 a22 ty' per frame")
    warps = np.empty((len(lines), 2, 3))
    for k, line in enumerate(lines):
        warps[k] = _parse_line(path, k, line)
    if frames is not None and len(lines) != frames:
        raise FormatError(
            os.fspath(path), len(lines),
            f"{len(lines)} lines for a sequence of {frames} frames (seqinfo.ini); a GMC file "
            "has one line per frame of the full sequence, 0 to seqLength - 1",
        )
    return warps


def _parse_line(path: str | os.PathLike[str], k: int, line: str) -> FloatArray:
    """Return the warp of 0-based line `k` (errors name 1-based line k + 1)."""
    tokens = line.split()
    if len(tokens) != _COLUMNS:
        raise FormatError(os.fspath(path), k + 1, f"{len(tokens)} fields, expected {_COLUMNS}: "
                          "frame a11 a12 tx a21 a22 ty")
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise FormatError(os.fspath(path), k + 1, f"{bad!r} is not a number") from None
    if values[0] != k:
        raise FormatError(
            os.fspath(path), k + 1,
            f"frame {tokens[0]} where frame {k} was expected (frames count from 0, one line "
            "each, in order: a frame is missing or repeated above)",
        )
    try:
        return as_camera_warp(np.array(values[1:]).reshape(2, 3), "the warp")
    except UtrackError as exc:
        raise FormatError(os.fspath(path), k + 1, str(exc).replace(
            "; pass None or the identity for 'no camera motion'", "")) from None


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def warp_into_frame(
    warps: FloatArray, frame: int, path: str | os.PathLike[str] = "camera motion"
) -> FloatArray:
    """Return the warp (2, 3) into MOT frame `frame` (1-based): line ``frame - 1``.

    Raises
    ------
    FormatError
        When the file has no line for that frame.

    Examples
    --------
    >>> warps = np.stack([np.eye(2, 3), [[1., 0., 5.], [0., 1., 0.]]])
    >>> warp_into_frame(warps, 2)[0, 2]
    np.float64(5.0)
    """
    if not 1 <= frame <= len(warps):
        raise FormatError(
            os.fspath(path), None,
            f"{len(warps)} lines (frames 0-{len(warps) - 1}), no line for MOT frame {frame} "
            f"(line {frame - 1}); the file must cover every tracked frame of the full sequence",
        )
    out: FloatArray = warps[frame - 1]
    return out


def write_gmc(path: str | os.PathLike[str], warps: Sequence[FloatArray] | FloatArray) -> None:
    """Write warps (N, 2, 3) as a GMC file (line k = warp into 0-based frame k), atomically."""
    with atomic_write(path) as fh:
        for k, A in enumerate(np.asarray(warps, dtype=np.float64)):
            fh.write(f"{k}\t" + "\t".join(f"{v:.6f}" for v in A.reshape(6)) + "\t\n")
