"""Where detection files sit: the folder layouts the command line accepts.

A folder of sequences may hold, per sequence, any of

* ``<seq>.txt`` (one file per sequence, e.g. the YOLOX-X ablation detections);
* ``<seq>/det/det.txt`` (the MOTChallenge layout, e.g. ``MOT17/train``);
* ``<seq>/det.txt`` (the same without the ``det`` folder, e.g. SORT's data folder).

A single file named ``det.txt`` takes its sequence name from its folders
(``MOT15/train/PETS09-S2L1/det/det.txt`` is ``PETS09-S2L1``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..errors import UtrackError

__all__ = [
    "DetectionFileSummary",
    "find_detection_files",
    "gt_sequence_name",
    "sequence_name",
    "summarize_detection_file",
]

#: Files in a sequence folder that are not detections.
_NOT_DETECTIONS = {"seqmap.txt"}


def sequence_name(path: str | os.PathLike[str]) -> str:
    """Return the sequence name of a detection file.

    Examples
    --------
    >>> sequence_name("MOT15/train/PETS09-S2L1/det/det.txt"), sequence_name("x/MOT17-09-SDP.txt")
    ('PETS09-S2L1', 'MOT17-09-SDP')
    >>> sequence_name("sort/ADL-Rundle-6/det.txt")
    'ADL-Rundle-6'
    """
    p = Path(path)
    if p.name != "det.txt":
        return p.stem
    parent = p.parent.resolve() if not p.parent.name else p.parent
    if parent.name == "det":
        parent = parent.parent.resolve() if not parent.parent.name else parent.parent
    return parent.name or p.stem


#: MOT17 detector suffixes: the copies of a sequence share one ground truth.
MOT17_DETECTOR_SUFFIXES = ("-FRCNN", "-SDP", "-DPM")


def gt_sequence_name(gt_dir: str | os.PathLike[str] | None, name: str) -> str:
    """Return the ground-truth folder name of a sequence (MOT17 detector suffixes match).

    ``MOT17-09-SDP`` names ``MOT17-09-FRCNN/`` when only that folder exists in `gt_dir`;
    a name with a folder of its own (or `gt_dir` None) is returned unchanged.
    """
    if gt_dir is None or (Path(gt_dir) / name).is_dir():
        return name
    for suffix in MOT17_DETECTOR_SUFFIXES:
        if name.endswith(suffix):
            base = name[: -len(suffix)]
            for alt in MOT17_DETECTOR_SUFFIXES:
                if (Path(gt_dir) / (base + alt)).is_dir():
                    return base + alt
    return name


def find_detection_files(folder: str | os.PathLike[str]) -> list[tuple[str, Path]]:
    """List the sequences of a detection folder, in any of the accepted layouts.

    Parameters
    ----------
    folder : str or PathLike
        A folder of ``<seq>.txt``, ``<seq>/det/det.txt`` or ``<seq>/det.txt``.

    Returns
    -------
    list of (str, Path)
        ``(sequence name, detection file)``, sorted by name.

    Raises
    ------
    UtrackError
        If `folder` is not a folder, holds none of the layouts, or names one sequence
        twice.
    """
    root = Path(folder)
    if not root.is_dir():
        what = "is a file" if root.exists() else "does not exist"
        raise UtrackError(
            f"{root}: {what}; expected a folder of <seq>.txt, <seq>/det/det.txt or "
            "<seq>/det.txt detection files"
        )
    found: dict[str, Path] = {}
    for p in sorted(root.iterdir()):
        if p.is_file() and p.suffix == ".txt" and p.name not in _NOT_DETECTIONS:
            candidates = [(p.stem, p)]
        elif p.is_dir():
            layouts = (p / "det" / "det.txt", p / "det.txt")
            candidates = [(p.name, c) for c in layouts if c.is_file()][:1]
        else:
            continue
        for name, path in candidates:
            if name in found:
                raise UtrackError(
                    f"{root}: sequence {name} has two detection files, {found[name]} and "
                    f"{path}; keep one"
                )
            found[name] = path
    if not found:
        raise UtrackError(
            f"{root}: no detection files (expected <seq>.txt, <seq>/det/det.txt or "
            "<seq>/det.txt)"
        )
    return sorted(found.items())


@dataclass(frozen=True)
class DetectionFileSummary:
    """What a quick scan of a detection file tells (no validation: the readers do that).

    Attributes
    ----------
    first_frame, last_frame : int or None
        Smallest and largest frame number (None for a file without rows).
    rows : int
        Data rows.
    other_lines : int
        Non-blank lines that are neither data rows nor a header (malformed; the readers
        report them).
    covariances : bool
        Whether the file is a ``utrack-detections`` file with covariance columns.
    """

    first_frame: int | None
    last_frame: int | None
    rows: int
    covariances: bool
    other_lines: int = 0

    def describe(self) -> str:
        """``"frames A-B"`` or ``"no detections"``."""
        if self.first_frame is None:
            return "no detections"
        return f"frames {self.first_frame}-{self.last_frame}"


def summarize_detection_file(path: str | os.PathLike[str]) -> DetectionFileSummary:
    """Scan the frame column of a detection file (MOT ``det.txt`` or ``utrack-detections``).

    Lines that do not start with a number (headers, comments, malformed rows) are passed
    over; reading the file with :func:`~utrack_core.io.read_detections` reports those.

    Raises
    ------
    OSError
        When the file cannot be read.
    """
    first: int | None = None
    last: int | None = None
    rows = other = 0
    covariances = False
    with open(path, encoding="utf-8", errors="replace") as fh:
        for i, line in enumerate(fh):
            if i < 2 and line.startswith("frame,"):
                covariances = ",c00," in line
                continue
            head = line.split(",", 1)[0].strip()
            try:
                frame = int(float(head))
            except ValueError:
                other += bool(line.strip()) and not line.startswith("#")
                continue
            rows += 1
            first = frame if first is None or frame < first else first
            last = frame if last is None or frame > last else last
    return DetectionFileSummary(first, last, rows, covariances, other)
