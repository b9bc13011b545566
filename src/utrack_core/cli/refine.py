"""``utrack refine``: offline refinement of result files that are already written."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..errors import UtrackError
from ._camera_motion import INNOVATIONS, add_camera_motion_argument, refine_warps
from ._common import CommandError, say
from .conventions import prepare_output_dir, prepare_output_file
from .track import SPLITS

EXAMPLES = """examples:
  utrack refine --results results/ --output refined/                 # the recommended steps
  utrack refine --results res/MOT17-09.txt --output ref/MOT17-09.txt --steps stitch,interpolate
  utrack refine --results res/ --output ref/ --steps smooth --format native  # with covariances
  utrack refine --results res/ --output ref/ --camera-motion MOT17/gmc \\
      --gt MOT17/train --split second-half         # tracks of `utrack track --split second-half`
"""


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    from ..refine import RECOMMENDED_STEPS, STEPS

    p = sub.add_parser(
        "refine",
        help="refine finished tracks (stitch, interpolate, smooth) of written result files",
        description="Apply the offline refinement of `utrack track --offline` to result files "
        "already written: MOTChallenge results or native results with covariances "
        "(docs/offline.md). A MOTChallenge file has no covariances; the steps then use "
        "ByteTrack's motion-model noise.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--results", required=True, type=Path,
                   help="a result file, or a folder of <seq>.txt (MOTChallenge or native)")
    p.add_argument("--output", required=True, type=Path,
                   help="the refined file, or a folder (one <seq>.txt per input file)")
    p.add_argument("--steps", default=",".join(RECOMMENDED_STEPS),
                   help=f"comma-separated, in this order: {','.join(STEPS)} (default: the "
                   f"recommended {','.join(RECOMMENDED_STEPS)})")
    p.add_argument("--format", choices=["mot", "native"], default="mot",
                   help="mot: frame,id,x,y,w,h,score,-1,-1,-1; native: utrack-detections v1 "
                   "with extra:id, extra:score, extra:filled and the box covariances")
    p.add_argument("--decimals", default="1,2", metavar="BOX[,SCORE]",
                   help="digits of the written MOT boxes and scores (default 1,2; 'full': exact)")
    add_camera_motion_argument(p, refine=True)
    p.add_argument("--gt", type=Path,
                   help="folder of <seq>/seqinfo.ini, for --camera-motion: the number of lines "
                   "a GMC file must have, the image size of --camera-motion-min-shift and the "
                   "first frame of --split")
    p.add_argument("--split", choices=sorted(SPLITS), default="all",
                   help="the split the result files were tracked on (`utrack track --split`; "
                   "their frames start from 1 at the split's first frame); needs --gt")
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def _jobs(src: Path, out: Path, overwrite: bool) -> list[tuple[Path, Path]]:
    if not src.exists():
        raise CommandError(f"--results {src}: no such file or folder")
    if src.is_file():
        prepare_output_file(out, overwrite=overwrite)
        return [(src, out)]
    files = sorted(p for p in src.iterdir() if p.is_file() and p.suffix == ".txt")
    if not files:
        raise CommandError(f"--results {src}: no <seq>.txt result files in this folder")
    prepare_output_dir(out, why="a folder of results is refined file by file")
    if out.resolve() == src.resolve():
        raise CommandError(f"--output {out}: the same folder as --results; choose another")
    jobs = [(f, out / f.name) for f in files]
    existing = [o for _, o in jobs if o.exists()]
    if existing and not overwrite:
        raise CommandError(
            f"--output {existing[0]}: exists ({len(existing)} of {len(jobs)} outputs); pass "
            "--overwrite to replace them"
        )
    return jobs


def run(args: argparse.Namespace) -> int:
    """Execute ``utrack refine``."""
    from ..io import write_mot_results
    from ..refine import parse_steps, refine_tracks
    from ..refine.native import read_track_results, write_track_results
    from .track import parse_decimals

    try:
        steps = parse_steps(args.steps)
    except UtrackError as exc:
        raise CommandError(f"--steps: {exc}", 2) from None
    box, score = parse_decimals(args.decimals)
    jobs = _jobs(args.results, args.output, args.overwrite)
    _check_camera_motion(args)
    loaded = [(src, dst, read_track_results(src)) for src, dst in jobs]  # all checked first
    warps = [_warps_of(args, src, before) for src, _, before in loaded]
    for (src, dst, before), cam in zip(loaded, warps, strict=True):
        try:
            refined = refine_tracks(before, steps=steps, camera_motion=cam)
        except UtrackError as exc:
            raise CommandError(f"{src}: --camera-motion: {exc}") from None
        if args.format == "native":
            write_track_results(dst, refined)
        else:
            write_mot_results(dst, refined.to_frames(), decimals=box, score_decimals=score)
        say(f"{src.name}: {len(before)} rows, {len(before.track_ids())} tracks -> "
            f"{len(refined)} rows, {len(refined.track_ids())} tracks ({','.join(steps)}) -> "
            f"{dst}", quiet=args.quiet)
    return 0


def _check_camera_motion(args: argparse.Namespace) -> None:
    """Refuse what --camera-motion, --gt and --split cannot do, before any file is read."""
    from ._camera_motion import check_camera_motion_option

    if args.split != "all" and args.gt is None:
        raise CommandError("--split needs --gt (the folder of <seq>/seqinfo.ini)", 2)
    if args.gt is not None and not args.gt.is_dir():
        raise CommandError(f"--gt {args.gt}: not a folder (it must hold <seq>/seqinfo.ini)")
    if args.camera_motion == INNOVATIONS:
        raise CommandError(
            "--camera-motion innovations: utrack refine has no tracker matches to estimate it "
            "from; give the GMC file (or folder) the tracks were tracked with", 2
        )
    if args.camera_motion is None and args.split != "all":
        raise CommandError("--split only places the --camera-motion lines; give "
                           "--camera-motion too (or leave --split out)", 2)
    check_camera_motion_option(args.camera_motion, args.camera_motion_min_shift, args.results,
                               "mot")


def _warps_of(args: argparse.Namespace, src: Path, results: Any) -> Any:
    """Return the camera warps of one result file (None without --camera-motion)."""
    if args.camera_motion is None or not len(results):
        return None
    ini = None
    if args.gt is not None:
        from ..io import gt_sequence_name

        ini = args.gt / gt_sequence_name(args.gt, src.stem) / "seqinfo.ini"
        if not ini.is_file():
            raise CommandError(f"{ini}: missing, needed for the --camera-motion lines of {src} "
                               "(--gt must hold <seq>/seqinfo.ini for each result file)")
    return refine_warps(args.camera_motion, src, args.camera_motion_min_shift, ini,
                        SPLITS[args.split], int(results.frames.max()))
