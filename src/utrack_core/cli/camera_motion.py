"""``utrack camera-motion``: estimate a GMC file from a video (docs/camera_motion.md)."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..errors import UtrackError
from ._common import CommandError, Progress, say
from .conventions import file_digest, prepare_output_file, warn

__all__ = ["add_parser", "partial_paths", "residuals_path", "run"]

EXAMPLES = """examples:
  # the camera warps of a video, boxes of the detections left out of the fit
  utrack camera-motion --video MOT17-05.mp4 --detections det/det.txt --output GMC-MOT17-05.txt
  # a MOTChallenge image folder, then tracking with the estimate
  utrack camera-motion --video MOT17/train/MOT17-05-FRCNN/img1 --output gmc/GMC-MOT17-05.txt
  utrack track --detections dets/MOT17-05.txt --camera-motion gmc/ --output out/

output: BoT-SORT's GMC format (one line 'frame a11 a12 tx a21 a22 ty' per frame, frame 0
first with the identity; MOT frame f is entered with line f-1), and beside it
<name>.residuals.csv: per line the RANSAC inliers and the RMS of their residuals (px),
the warp's own uncertainty. An interrupted run (Ctrl-C, a killed job) resumes from its
last complete line when rerun with the same inputs and settings.
"""

_PARTIAL_FIELDS = 9  # frame, a11 a12 tx a21 a22 ty, inliers, rms


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    from ..viz.camera_motion import DOWNSCALE, MIN_INLIERS

    p = sub.add_parser(
        "camera-motion",
        help="estimate the camera's motion from a video into a GMC file",
        description="Estimate the camera warp between consecutive frames of a video or "
        "image folder (BoT-SORT's sparse optical flow: corners of the downscaled previous "
        "frame followed by pyramidal Lucas-Kanade, a RANSAC similarity fit), leaving out "
        "the detection boxes, and write it as a GMC file for `utrack track --camera-motion`.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--video", type=Path, required=True, metavar="VIDEO|IMAGE_DIR",
                   help="a video file (.avi, .mp4, ...) or a folder of images in file-name "
                   "order (MOTChallenge img1/); video frame index i is MOT frame i + 1")
    p.add_argument("--detections", type=Path, metavar="FILE",
                   help="MOT det.txt or utrack-detections file of this video: corners inside "
                   "its boxes (moving objects) are not used; frames must not exceed the video's")
    p.add_argument("--scores", choices=["strict", "clip", "rescale"], default="strict",
                   help="scores outside [0, 1] in a MOT det.txt: reject (default), clip or "
                   "rescale (every box is left out whatever its score)")
    p.add_argument("--output", type=Path, required=True, metavar="FILE",
                   help="the GMC file to write (GMC-<sequence>.txt for a --camera-motion "
                   "folder); <stem>.residuals.csv is written beside it")
    p.add_argument("--downscale", type=float, default=DOWNSCALE, metavar="S",
                   help=f"shrink frames by S before finding corners (default {DOWNSCALE:g}, "
                   "as BoT-SORT)")
    p.add_argument("--min-inliers", type=int, default=MIN_INLIERS, metavar="N",
                   help="fewer RANSAC inliers than N give the identity for that frame "
                   f"(default {MIN_INLIERS})")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing output file")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def residuals_path(output: Path) -> Path:
    """Return the sidecar of `output`: ``gmc.txt`` -> ``gmc.residuals.csv``."""
    return output.with_name(f"{output.stem}.residuals.csv")


def partial_paths(output: Path) -> tuple[Path, Path]:
    """Return the unfinished lines and their settings record: ``.<name>.partial`` and ``.json``."""
    lines = output.with_name(f".{output.name}.partial")
    return lines, lines.with_name(lines.name + ".json")


# ------------------------------------------------------------------------------- inputs
def _open_video(path: Path) -> Any:
    from ..viz import ImageFolderFrames, VideoFrames

    try:
        source = ImageFolderFrames(path) if path.is_dir() else VideoFrames(path)
    except UtrackError as exc:  # e.g. a det.txt given as the video
        raise CommandError(f"--video {exc}") from None
    if source.length is None or source.length < 1:
        source.close()
        raise CommandError(f"--video {path}: the video does not say how many frames it has; "
                           "extract its frames into a folder of images and give that")
    return source


def _read_boxes(path: Path | None, scores: str, frames: int, video: Path) -> dict[int, Any]:
    """Boxes per 0-based frame index; refuses detections beyond the video's frames."""
    if path is None:
        return {}
    if not path.is_file():
        raise CommandError(f"--detections {path}: no such file")
    from .show import _read_detections

    dets = _read_detections(path, scores)
    last = max(dets, default=0)
    if last > frames:
        raise CommandError(
            f"--detections {path}: has frame {last}, but {video} has {frames} frames (MOT "
            f"frames 1-{frames}); give the detections of this video"
        )
    if dets and last < frames // 2:
        warn(f"--detections {path}: its last frame is {last} of the video's {frames}; are "
             "these the detections of this video?")
    return {f - 1: d.boxes for f, d in dets.items()}


def _settings(args: argparse.Namespace, frames: int) -> dict[str, Any]:
    """Return what the lines depend on (a partial run resumes only when all is equal)."""
    video = args.video.resolve()
    if video.is_dir():  # an image folder: its file names and sizes stand for the content
        listing = sorted((p.name, p.stat().st_size) for p in video.iterdir() if p.is_file())
        video_id = {"folder": os.fspath(video), "files": len(listing),
                    "listing": _text_digest(json.dumps(listing))}
    else:
        video_id = {"file": os.fspath(video), "sha256": file_digest(video)}
    dets = args.detections
    return {
        "command": "utrack camera-motion",
        "video": video_id,
        "frames": frames,
        "detections": None if dets is None else {"file": os.fspath(dets.resolve()),
                                                  "sha256": file_digest(dets)},
        "scores": args.scores,
        "downscale": args.downscale,
        "min_inliers": args.min_inliers,
    }


def _text_digest(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# ------------------------------------------------------------------------------- resume
def _resume_lines(output: Path, settings: dict[str, Any], quiet: bool) -> list[list[float]]:
    """Return the complete lines of an unfinished run of these settings ([]: afresh)."""
    lines_path, record_path = partial_paths(output)
    if not lines_path.is_file():
        return []
    try:
        stored = json.loads(record_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        stored = None
    if stored != json.loads(json.dumps(settings)):
        warn(f"{lines_path}: an unfinished run of other inputs or settings; starting again")
        return []
    rows: list[list[float]] = []
    for line in lines_path.read_text(encoding="utf-8").split("\n")[:-1]:  # last: incomplete
        try:
            values = [float(t) for t in line.split("\t")]
        except ValueError:
            break
        if len(values) != _PARTIAL_FIELDS or values[0] != len(rows):
            break
        rows.append(values)
    if rows:
        say(f"resuming {output} at frame index {len(rows)} (MOT frame {len(rows) + 1})",
            quiet=quiet)
    return rows


def _start_partial(output: Path, settings: dict[str, Any], rows: list[list[float]]) -> TextIO:
    """Rewrite the partial file with `rows` and open it for appending lines."""
    from ..io.atomic import atomic_write

    lines_path, record_path = partial_paths(output)
    with atomic_write(record_path) as fh:
        json.dump(settings, fh)
    with atomic_write(lines_path) as fh:
        fh.writelines(_partial_line(r) for r in rows)
    return open(lines_path, "a", encoding="utf-8")  # closed by the caller


def _partial_line(values: list[float]) -> str:
    k, *warp, inliers, rms = values
    # repr keeps every bit, so a resumed run writes the same file as an uninterrupted one
    return "\t".join([str(int(k)), *(repr(float(v)) for v in warp), str(int(inliers)),
                      repr(float(rms))]) + "\n"


# ------------------------------------------------------------------------------- run
def run(args: argparse.Namespace) -> int:
    """Execute ``utrack camera-motion``."""
    from ..viz.camera_motion import SparseFlowEstimator

    if not (np.isfinite(args.downscale) and args.downscale >= 1):
        raise CommandError(f"--downscale must be a number >= 1, got {args.downscale}", 2)
    if args.min_inliers < 3:
        raise CommandError(f"--min-inliers must be >= 3, got {args.min_inliers}", 2)
    if not args.video.exists():
        raise CommandError(f"--video {args.video}: no such file or folder")
    output: Path = args.output
    prepare_output_file(output, overwrite=args.overwrite)
    prepare_output_file(residuals_path(output), overwrite=args.overwrite)
    with contextlib.closing(_open_video(args.video)) as source:
        n = int(source.length)
        boxes = _read_boxes(args.detections, args.scores, n, args.video)
        settings = _settings(args, n)
        rows = _resume_lines(output, settings, args.quiet)
        say(f"estimating camera motion: {source.describe()}, {n} frames", quiet=args.quiet)
        est = SparseFlowEstimator(downscale=args.downscale, min_inliers=args.min_inliers)
        if rows:  # the estimator's only state is the previous frame
            est.step(source.read(len(rows) - 1), boxes.get(len(rows) - 1))
        bar = Progress(n, "camera motion", quiet=args.quiet)
        bar.step(len(rows))
        with _start_partial(output, settings, rows) as partial:
            for k in range(len(rows), n):
                A, rms, inliers = est.step(source.read(k), boxes.get(k))
                row = [float(k), *A.reshape(6).tolist(), float(inliers), rms]
                partial.write(_partial_line(row))
                partial.flush()
                rows.append(row)
                bar.step()
        bar.close()
    _finish(output, np.asarray(rows, dtype=np.float64), args.quiet)
    return 0


def _finish(output: Path, rows: Any, quiet: bool) -> None:
    """Write the GMC file and its sidecar atomically, then drop the partial run."""
    from ..io.atomic import atomic_write
    from ..io.gmc import write_gmc

    write_gmc(output, rows[:, 1:7].reshape(-1, 2, 3))
    with atomic_write(residuals_path(output)) as fh:
        fh.write("frame,inliers,rms_px\n")
        for row in rows:
            rms = "nan" if np.isnan(row[8]) else f"{row[8]:.4f}"
            fh.write(f"{int(row[0])},{int(row[7])},{rms}\n")
    for path in partial_paths(output):
        path.unlink(missing_ok=True)
    failed = int((rows[1:, 7] == 0).sum())
    if failed:
        warn(f"{failed} of {len(rows) - 1} frames had too few tracked corners: their warp is "
             f"the identity (inliers 0 in {residuals_path(output).name})")
    fitted = rows[rows[:, 7] > 0]
    summary = (f"median RMS {np.median(fitted[:, 8]):.3f} px, median inliers "
               f"{np.median(fitted[:, 7]):.0f}") if len(fitted) else "no warp fitted"
    say(f"wrote {output} ({len(rows)} lines; {summary}) and {residuals_path(output).name}",
        quiet=quiet)
