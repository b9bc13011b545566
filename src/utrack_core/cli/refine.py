"""``utrack refine``: offline refinement of result files that are already written."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..errors import UtrackError
from ._common import CommandError, say
from .conventions import prepare_output_dir, prepare_output_file

EXAMPLES = """examples:
  utrack refine --results results/ --output refined/                 # the recommended steps
  utrack refine --results res/MOT17-09.txt --output ref/MOT17-09.txt --steps stitch,interpolate
  utrack refine --results res/ --output ref/ --steps smooth --format native  # with covariances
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
    loaded = [(src, dst, read_track_results(src)) for src, dst in jobs]  # all checked first
    for src, dst, before in loaded:
        refined = refine_tracks(before, steps=steps)
        if args.format == "native":
            write_track_results(dst, refined)
        else:
            write_mot_results(dst, refined.to_frames(), decimals=box, score_decimals=score)
        say(f"{src.name}: {len(before)} rows, {len(before.track_ids())} tracks -> "
            f"{len(refined)} rows, {len(refined.track_ids())} tracks ({','.join(steps)}) -> "
            f"{dst}", quiet=args.quiet)
    return 0
