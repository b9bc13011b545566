"""``--camera-motion FILE|DIR|innovations`` of ``utrack track`` (docs/camera_motion.md)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from ..errors import UtrackError
from ._common import CommandError

INNOVATIONS = "innovations"

HELP = (
    "camera-motion compensation: a GMC file (BoT-SORT's 'frame a11 a12 tx a21 a22 ty', "
    "one line per frame of the full sequence from frame 0; MOT frame f uses line f-1), a "
    "folder of GMC-<sequence>.txt (MOT17-09-SDP finds GMC-MOT17-09.txt), or 'innovations' "
    "(estimated from the tracker's own matches, no images); default: none. "
    "`utrack camera-motion --video V --output GMC.txt` writes such a file from a video"
)


REFINE_HELP = (
    "move every step with the camera: the GMC file the tracks were tracked with (one line "
    "per frame of the full sequence from frame 0; MOT frame f uses line f-1; with --split "
    "the result files' frame 1 is the split's first frame, as `utrack track --split` writes "
    "them), or a folder of GMC-<sequence>.txt named after each result file; default: none "
    "(the steps work in image pixels)"
)


def add_camera_motion_argument(parser: Any, *, refine: bool = False) -> None:
    """Register ``--camera-motion`` on a subcommand's parser (`refine`: files only)."""
    from ..camera_motion import MIN_WARP_SHIFT_PX

    parser.add_argument("--camera-motion", metavar="FILE|DIR" if refine else
                        "FILE|DIR|innovations", help=REFINE_HELP if refine else HELP)
    parser.add_argument(
        "--camera-motion-min-shift", type=float, default=MIN_WARP_SHIFT_PX, metavar="PX",
        help="use warps of a --camera-motion file that move no image corner (seqinfo.ini's "
        f"size) by PX pixels as the identity: estimation noise of a still camera (default "
        f"{MIN_WARP_SHIFT_PX:g}; 0 applies every warp as given)",
    )


def check_camera_motion_option(
    value: str | None, min_shift: float, detections: Path, fmt: str
) -> None:
    """Refuse a missing path, and one FILE for a folder of sequences, before any work."""
    if value is None:
        return
    if not min_shift >= 0:
        raise CommandError(f"--camera-motion-min-shift must be >= 0, got {min_shift}", 2)
    if fmt != "mot":
        raise CommandError("--camera-motion works with --format mot (MOT frame numbers)", 2)
    if value == INNOVATIONS:
        return
    path = Path(value)
    if not path.exists():
        raise CommandError(
            f"--camera-motion {value}: no such file or folder (give a GMC file, a folder of "
            f"GMC-<sequence>.txt, or '{INNOVATIONS}')"
        )
    if path.is_file() and detections.is_dir():
        raise CommandError(
            f"--camera-motion {value}: one file for a folder of sequences; give the folder "
            "that holds GMC-<sequence>.txt for each", 2,
        )


def camera_motion_of(
    value: str | None, sequence: str, det_stem: str, frames: int | None, last_frame: int | None
) -> str | None:
    """Resolve and check the camera motion of one sequence; a path string, the mode, or None.

    `frames` is the sequence's ``seqLength`` when a seqinfo.ini is known (the file must
    have that many lines), else `last_frame` (the last frame tracked) must have a line.
    """
    if value is None or value == INNOVATIONS:
        return value
    from ..io.gmc import find_gmc_file, read_gmc, warp_into_frame

    path = Path(value)
    try:
        if path.is_dir():
            try:
                path = find_gmc_file(path, sequence)
            except UtrackError:
                if det_stem == sequence:
                    raise
                path = find_gmc_file(path, det_stem)
        warps = read_gmc(path, frames=frames)
        if frames is None and last_frame is not None:
            warp_into_frame(warps, last_frame, path)
    except (UtrackError, OSError) as exc:
        raise CommandError(f"--camera-motion: {exc}") from None
    return os.fspath(path)


def refine_warps(
    value: str, result: Path, min_shift: float, ini: Path | None, split: str, last_frame: int
) -> Any:
    """Return the warps (N, 2, 3) of one ``utrack refine`` result file (frame 1: its first).

    `split` is a ``half_split_range`` name; with it (and `ini`, the sequence's seqinfo.ini)
    the result's frame 1 is the split's first frame, so its warps start at line
    ``first - 1`` of the full sequence's file, as ``utrack track --split`` enters them.
    """
    from ..eval.half_split import half_split_range
    from ..io import read_seqinfo
    from ..io.runner import _camera_motion_warps

    info = None if ini is None else read_seqinfo(ini)
    first = 1 if info is None else half_split_range(info.seq_length, split)[0]  # type: ignore[arg-type]
    name = result.stem
    path = camera_motion_of(value, name, name, None if info is None else info.seq_length,
                            last_frame + first - 1)
    size = None if info is None else (float(info.im_width), float(info.im_height))
    try:
        warps = _camera_motion_warps(path, min_shift, size)
    except (UtrackError, OSError) as exc:
        raise CommandError(f"--camera-motion: {exc}") from None
    return None if warps is None else warps[first - 1:]
