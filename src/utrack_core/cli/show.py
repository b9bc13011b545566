"""``utrack show``: pictures of detections, ellipses, relaxed boxes, tracks and errors."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
from pathlib import Path
from typing import Any

from ..errors import UtrackError
from ._common import CommandError, Progress, say
from .conventions import parse_frames, prepare_output_file, warn

__all__ = ["add_parser", "parse_frames", "run"]

EXAMPLES = """examples:
  # one frame of a video, with detections, their 95 % corner ellipses, tracks and errors
  utrack show --video vtest.avi --detections dets.txt --results pets.txt \\
      --gt MOT15/train/PETS09-S2L1/gt/gt.txt --frames 120 --output frame120.png
  # a blank canvas (size from seqinfo.ini), relaxed boxes, frames 1-50 as an .mp4
  utrack show --detections dets.txt --seqinfo seqinfo.ini --relaxed --frames 1:50 \\
      --output dets.mp4
  # the uncertainty plot alone: ellipse size against the actual corner error
  utrack show --detections dets.txt --gt gt/gt.txt --plot uncertainty.png

frames: --frames uses the files' frame numbers (from 1): A, A:B (inclusive), A: or :B.
Video frame index i (from 0) shows file frame i + 1 - K with --frame-offset K (default
0: video frame 0 is file frame 1, as for MOTChallenge img1/000001.jpg); --images DIR
maps its sorted files the same way.

output: a .png file (one frame), an .mp4 / .avi file (a video, via OpenCV), or any other
path: a folder of <frame>.png files. Needs `pip install 'utrack-core[draw]'`.
"""

#: Frames per second of a video output when neither the video nor seqinfo.ini says.
DEFAULT_FPS = 10.0
#: Blank canvas margin beyond the largest box coordinate when no size is known (pixels).
CANVAS_MARGIN = 16
_VIDEO_ENDINGS = (".mp4", ".avi")


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "show",
        help="draw detections, uncertainty and tracks on frames",
        description="Draw detections with their 95 % corner ellipses and relaxed boxes, "
        "tracks with ids and trails, and the CLEAR errors of results against ground truth "
        "(FN, FP, ID switches) on video frames, images or a blank canvas; plot ellipse size "
        "against the actual corner error.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    data = p.add_argument_group("what to draw")
    data.add_argument("--detections", type=Path, metavar="PATH",
                      help="utrack-detections file (with covariances: ellipses) or MOT det.txt")
    data.add_argument("--scores", choices=["strict", "clip", "rescale"], default="strict",
                      help="scores outside [0, 1] in a MOT det.txt: reject (default), clip, or "
                      "rescale the file's range to [0, 1]")
    data.add_argument("--min-score", type=float, default=0.0, metavar="S",
                      help="draw only detections scoring at least S (default 0: all; boxes "
                      "are drawn brighter the higher their score, dashed below 0.6)")
    data.add_argument("--results", type=Path, metavar="PATH",
                      help="MOTChallenge tracker results (frame,id,x,y,w,h,score,...)")
    data.add_argument("--gt", type=Path, metavar="PATH",
                      help="MOTChallenge gt.txt; with --results: colour the CLEAR errors")
    data.add_argument("--no-preprocess", action="store_true",
                      help="error colouring without the MOTChallenge preprocessing (ignoring "
                      "tracks on distractor gt classes 2, 7, 8, 12 and non-pedestrian gt)")
    data.add_argument("--ellipses", action=argparse.BooleanOptionalAction, default=True,
                      help="draw the 95 %% corner ellipses of detections with covariances")
    data.add_argument("--relaxed", action="store_true",
                      help="draw the relaxed boxes (enlarged to the ellipse extremities)")
    data.add_argument("--trails", type=int, default=10, metavar="N",
                      help="draw the last N centres of every track (0: none; default 10)")
    data.add_argument("--legend", action=argparse.BooleanOptionalAction, default=True,
                      help="draw a legend")
    frames = p.add_argument_group("frames")
    src = frames.add_mutually_exclusive_group()
    src.add_argument("--video", type=Path, metavar="PATH",
                     help="video to draw on (OpenCV; a known video ending such as .avi or .mp4 "
                     "whose first frame decodes, so a detection file is refused)")
    src.add_argument("--images", type=Path, metavar="DIR",
                     help="folder of images to draw on (sorted by name)")
    frames.add_argument("--size", type=int, nargs=2, metavar=("W", "H"),
                        help="blank canvas size (default: --seqinfo, the seqinfo.ini beside "
                        "--gt's folder, else the extent of the boxes)")
    frames.add_argument("--seqinfo", type=Path, metavar="PATH",
                        help="seqinfo.ini: canvas size and frame rate")
    frames.add_argument("--frame-offset", type=int, default=0, metavar="K",
                        help="video/image index = file frame - 1 + K (default 0)")
    frames.add_argument("--frames", metavar="A:B",
                        help="file frames to draw: A, A:B (inclusive), A: or :B (default: "
                        "all frames with data; the first one for a .png output)")
    out = p.add_argument_group("output")
    out.add_argument("--output", type=Path, metavar="PATH",
                     help="a .png (one frame), an .mp4/.avi video, or a folder of PNGs")
    out.add_argument("--plot", type=Path, metavar="PATH",
                     help="write the uncertainty plot (PNG): ellipse size vs corner error of "
                     "detections matched to --gt")
    out.add_argument("--scale", type=float, default=1.0, help="resize the pictures by this factor")
    out.add_argument("--fps", type=float,
                     help=f"video output frame rate (default: the source's, else {DEFAULT_FPS:g})")
    out.add_argument("--overwrite", action="store_true",
                     help="replace existing pictures, video or plot (default: refuse)")
    out.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


# ---------------------------------------------------------------------------- helpers
def _need_file(path: Path, option: str) -> None:
    if path.is_dir():
        raise CommandError(f"{option} {path}: is a folder; give one file (one sequence)")
    if not path.is_file():
        raise CommandError(f"{option} {path}: no such file")


def _read_detections(path: Path, scores: str) -> dict[int, Any]:
    from ..io import read_detections, read_mot_detections

    with open(path, "rb") as fh:
        head = fh.read(64)
    if scores != "strict" and not head.lstrip().startswith(b"# utrack-detections"):
        return dict(read_mot_detections(path, scores=scores))  # type: ignore[arg-type]
    return dict(read_detections(path))


def _output_kind(path: Path) -> str:
    ext = path.suffix.lower()
    if ext == ".png":
        return "png"
    if ext in _VIDEO_ENDINGS:
        return "video"
    if path.is_dir() or not ext:
        return "folder"
    raise CommandError(
        f"--output {path}: unsupported ending {ext!r}; give a .png file, an .mp4 or .avi "
        "video, or a folder", 2
    )


def _canvas_size(args: argparse.Namespace, layers: list[dict[int, Any]]) -> tuple[int, int, str]:
    from ..io import read_seqinfo

    if args.size:
        w, h = args.size
        if w < 1 or h < 1:
            raise CommandError(f"--size must be positive, got {w} {h}", 2)
        return int(w), int(h), "--size"
    info = _seqinfo_path(args)
    if info is not None:
        si = read_seqinfo(info)
        return si.im_width, si.im_height, os.fspath(info)
    x = y = 0.0
    for layer in layers:
        for item in layer.values():
            if len(item):
                x = max(x, float(item.boxes[:, 2].max()))
                y = max(y, float(item.boxes[:, 3].max()))
    if x <= 0 or y <= 0:
        raise CommandError("cannot size the blank canvas from empty inputs; pass --size W H", 2)
    return (math.ceil(x) + CANVAS_MARGIN, math.ceil(y) + CANVAS_MARGIN,
            "the extent of the boxes (pass --size or --seqinfo to be exact)")


def _seqinfo_path(args: argparse.Namespace) -> Path | None:
    if args.seqinfo is not None:
        _need_file(args.seqinfo, "--seqinfo")
        path: Path = args.seqinfo
        return path
    if args.gt is not None:
        beside = Path(args.gt).resolve().parent.parent / "seqinfo.ini"  # <seq>/gt/gt.txt
        if beside.is_file():
            return beside
    return None


def _open_source(args: argparse.Namespace, layers: list[dict[int, Any]], quiet: bool) -> Any:
    from ..viz import BlankFrames, ImageFolderFrames, VideoFrames

    if args.video is not None:
        _need_file(args.video, "--video")
        try:
            return VideoFrames(args.video)
        except UtrackError as exc:  # e.g. a det.txt given as the video
            raise CommandError(f"--video {exc}; leave --video out for a blank canvas") from None
    if args.images is not None:
        if not args.images.is_dir():
            raise CommandError(f"--images {args.images}: no such folder")
        return ImageFolderFrames(args.images)
    w, h, origin = _canvas_size(args, layers)
    say(f"blank {w}x{h} canvas (size from {origin})", quiet=quiet)
    return BlankFrames(w, h)


def _frame_range(
    args: argparse.Namespace, layers: list[dict[int, Any]], kind: str | None
) -> list[int]:
    """File frames to draw: ``--frames``, else every frame with data (one for a .png)."""
    present = sorted(set().union(*(layer.keys() for layer in layers)))
    if args.frames is None:
        first = present[0] if present else 1
        last = first if kind == "png" or not present else present[-1]
        return list(range(first, last + 1))
    start, stop = parse_frames(args.frames)
    first = 1 if start is None else start
    last = stop if stop is not None else max(present[-1] if present else first, first)
    return list(range(first, last + 1))


def _check_indices(source: Any, frames: list[int], offset: int) -> None:
    if source.length is None or not frames:
        return
    for f in (frames[0], frames[-1]):
        i = f - 1 + offset
        if not 0 <= i < source.length:
            raise CommandError(
                f"frame {f} is {source.describe()} index {i}, but it has indices "
                f"0..{source.length - 1}; check --frames and --frame-offset"
            )


# ------------------------------------------------------------------------------- run
def run(args: argparse.Namespace) -> int:
    """Execute ``utrack show``."""
    quiet = bool(args.quiet)
    if args.detections is None and args.results is None and args.gt is None:
        raise CommandError("nothing to draw: give --detections, --results and/or --gt", 2)
    if args.output is None and args.plot is None:
        raise CommandError("give --output (pictures) and/or --plot (uncertainty plot)", 2)
    if args.trails < 0:
        raise CommandError(f"--trails must be >= 0, got {args.trails}", 2)
    if not (math.isfinite(args.scale) and args.scale > 0):
        raise CommandError(f"--scale must be a positive number, got {args.scale}", 2)
    if args.fps is not None and not (math.isfinite(args.fps) and args.fps > 0):
        raise CommandError(f"--fps must be a positive number, got {args.fps}", 2)
    if args.plot is not None and args.plot.suffix.lower() != ".png":
        raise CommandError(f"--plot {args.plot}: the plot is written as a .png file", 2)
    if args.plot is not None and (args.detections is None or args.gt is None):
        raise CommandError("--plot needs --detections (with covariances) and --gt", 2)
    kind = _output_kind(args.output) if args.output is not None else None
    for path, option in ((args.detections, "--detections"), (args.results, "--results"),
                         (args.gt, "--gt")):
        if path is not None:
            _need_file(path, option)

    from ..io import read_mot_ground_truth, read_mot_results

    if not (math.isfinite(args.min_score) and 0.0 <= args.min_score <= 1.0):
        raise CommandError(f"--min-score must lie in [0, 1], got {args.min_score}", 2)
    if args.output is not None and kind != "folder":
        prepare_output_file(args.output, overwrite=args.overwrite)
    if args.plot is not None:
        prepare_output_file(args.plot, overwrite=args.overwrite, option="--plot")
    detections = _read_detections(args.detections, args.scores) if args.detections else {}
    if args.min_score > 0:
        detections = {f: d[d.scores >= args.min_score] for f, d in detections.items()}
    results = dict(read_mot_results(args.results)) if args.results else {}
    gt = dict(read_mot_ground_truth(args.gt)) if args.gt else {}
    layers = [layer for layer in (detections, results, gt) if layer]
    frames = _frame_range(args, [detections, results, gt], kind)
    for layer, option in ((detections, "--detections"), (results, "--results"), (gt, "--gt")):
        path = getattr(args, option[2:])
        if path is None:
            continue
        if not any(len(layer.get(f, ())) for f in frames):
            have = sorted(f for f, a in layer.items() if len(a))
            where = f"it has frames {have[0]}-{have[-1]}" if have else "it is empty"
            shown = f"{frames[0]}-{frames[-1]}" if len(frames) > 1 else f"{frames[0]}"
            warn(f"{option} {path}: nothing to draw in frame(s) {shown} ({where})")

    if args.plot is not None:
        _write_plot(args, detections, gt, frames, quiet)
    if args.output is None:
        return 0
    _write_pictures(args, kind, frames, detections, results, gt, layers, quiet)
    return 0


def _write_plot(
    args: argparse.Namespace, detections: dict[int, Any], gt: dict[int, Any],
    frames: list[int], quiet: bool,
) -> None:
    from ..viz import plot_uncertainty, uncertainty_points, write_png

    if not any(d.covariances is not None for d in detections.values()):
        raise CommandError(
            f"--plot: {args.detections} has no covariances (a utrack-detections file with "
            "the c00..c33 columns; `utrack calibrate apply` can add them)"
        )
    points = uncertainty_points(detections, gt, frames=set(frames) if args.frames else None)
    _parent(args.plot)
    write_png(args.plot, plot_uncertainty(points))
    say(f"uncertainty plot of {len(points.ellipse_size)} matched detections -> {args.plot}",
        quiet=quiet)


def _parent(path: Path) -> None:
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)


def _write_pictures(
    args: argparse.Namespace, kind: str | None, frames: list[int],
    detections: dict[int, Any], results: dict[int, Any], gt: dict[int, Any],
    layers: list[dict[int, Any]], quiet: bool,
) -> None:
    from ..viz import (
        VideoWriter,
        clear_frame_errors,
        count_errors,
        render_frame,
        resize_image,
        track_trails,
        write_png,
    )

    errors: dict[int, Any] = {}
    if results and gt:
        upto = frames[-1]
        per_frame = clear_frame_errors(
            {f: a for f, a in gt.items() if f <= upto},
            {f: a for f, a in results.items() if f <= upto},
            preprocess=not args.no_preprocess,
        )
        errors = {e.frame: e for e in per_frame}
        c = count_errors(e for e in per_frame if frames[0] <= e.frame)
        say(f"frames {frames[0]}-{frames[-1]}: {c.tp} matches, {c.fn} FN, {c.fp} FP, "
            f"{c.idsw} IDSW (per-frame CLEAR matching, IoU >= 0.5)", quiet=quiet)
    elif args.results and not args.gt:
        say("no --gt: tracks drawn without error colouring", quiet=quiet)
    output: Path = args.output
    if kind == "png" and len(frames) != 1:
        raise CommandError(
            f"--output {output} is one .png but --frames selects {len(frames)} frames; "
            "give one frame, or a folder / .mp4 output", 2
        )
    with contextlib.ExitStack() as stack:
        source = stack.enter_context(_open_source(args, layers, quiet))
        _check_indices(source, frames, args.frame_offset)
        _check_extent(source, layers, frames)
        writer: Any = None
        if kind == "folder":
            if output.exists() and not output.is_dir():
                raise CommandError(f"--output {output}: exists and is not a folder")
            for f in frames:
                prepare_output_file(output / f"{f:06d}.png", overwrite=args.overwrite)
        else:
            _parent(output)
        if kind == "video":
            fps = args.fps or source.frame_rate or _seqinfo_rate(args) or DEFAULT_FPS
            w, h = source.width, source.height
            if args.scale != 1.0:
                w, h = max(1, round(w * args.scale)), max(1, round(h * args.scale))
            writer = stack.enter_context(VideoWriter(output, w, h, fps))
        bar = Progress(len(frames), "drawing", quiet=quiet or len(frames) == 1)
        for f in frames:
            index = f - 1 + args.frame_offset
            image = source.read(index)
            where = "" if source.length is None else f" (index {index})"
            picture = render_frame(
                image,
                detections=detections.get(f),
                errors=errors.get(f) if errors else None,
                tracks=None if errors else results.get(f),
                gt=None if errors else gt.get(f),
                trails=track_trails(results, f, args.trails) if results else None,
                ellipses=args.ellipses,
                relaxed=args.relaxed,
                legend=args.legend,
                caption=f"frame {f}{where}",
            )
            if args.scale != 1.0:
                picture = resize_image(picture, args.scale)
            if kind == "png":
                write_png(output, picture)
            elif kind == "folder":
                write_png(output / f"{f:06d}.png", picture)
            else:
                writer.write(picture)
            bar.step()
        bar.close()
    say(f"{len(frames)} frame(s) {frames[0]}-{frames[-1]} -> {output}", quiet=quiet)


#: Share of the drawn boxes whose centre may lie outside the picture before `show` warns
#: that the boxes probably belong to another video (detectors do return a few boxes that
#: stick out at the border, hardly ever centred outside it).
OUTSIDE_TOLERANCE = 0.05


def _check_extent(
    source: Any, layers: list[dict[int, Any]], frames: list[int]
) -> None:
    """Warn when many drawn boxes are centred outside the picture they are drawn on."""
    import numpy as np

    boxes = [item.boxes for layer in layers for f in frames if len(item := layer.get(f, ()))]
    if not boxes:
        return
    b = np.concatenate(boxes)
    cx, cy = (b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2
    w, h = source.width, source.height
    outside = (cx < 0) | (cy < 0) | (cx > w) | (cy > h)
    if outside.mean() > OUTSIDE_TOLERANCE:
        warn(
            f"{int(outside.sum())} of {len(b)} boxes drawn are centred outside "
            f"{source.describe()} ({w}x{h}; they reach x={b[:, 2].max():.0f}, "
            f"y={b[:, 3].max():.0f}): they probably belong to another video or image size; "
            "check --video / --images / --size"
        )


def _seqinfo_rate(args: argparse.Namespace) -> float | None:
    from ..io import read_seqinfo

    info = _seqinfo_path(args)
    return None if info is None else float(read_seqinfo(info).frame_rate)
