"""``utrack gt split``: write the ground truth of a half split (MOT17 half-val) to score against."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ._common import CommandError, say
from .conventions import prepare_output_dir
from .track import SPLITS

EXAMPLES = """examples:
  utrack gt split --gt MOT17/train --split second-half --output gt_val_half/
  utrack eval --gt gt_val_half/ --results results/      # = utrack eval --gt MOT17/train \\
                                                        #     --split second-half --results results/
  utrack gt split --gt MOT17/train --split first-half --output gt_train_half/ \\
      --sequences MOT17-02-FRCNN MOT17-09-FRCNN

The split is that of `utrack track --split` (ByteTrack's tools/convert_mot17_to_coco.py): a
sequence of n frames keeps frames 1 .. n//2+1 in its first half and n//2+2 .. n, renumbered
from 1, in its second. Each <seq>/gt/gt.txt holds the rows of those frames in ByteTrack's
gt_{split}.txt format, <seq>/seqinfo.ini the split's seqLength, and seqmap.txt the
sequences; second-half of MOT17/train equals ByteTrack's gt_val_half byte for byte.
"""


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "gt",
        help="write ground truth for evaluation (the half split)",
        description="Work with MOTChallenge ground-truth folders.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    split = actions.add_parser(
        "split",
        help="write the ground truth of a half split (e.g. MOT17 half-val, gt_val_half)",
        description="Cut every sequence of a ground-truth folder (<seq>/gt/gt.txt + "
        "seqinfo.ini, e.g. MOT17/train) to the frames of a split, renumbered from 1, and "
        "write it in the layout `utrack eval --gt` reads. Every file is written atomically; "
        "every input is checked before the first file is written.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    split.add_argument("--gt", required=True, type=Path,
                       help="folder of the full sequences: <seq>/gt/gt.txt + <seq>/seqinfo.ini")
    split.add_argument("--split", required=True, choices=sorted(SPLITS),
                       help="the frames to keep, as `utrack track --split` (second-half: "
                       "MOT17 half-val)")
    split.add_argument("--output", required=True, type=Path,
                       help="folder to write <seq>/gt/gt.txt, <seq>/seqinfo.ini, seqmap.txt")
    split.add_argument("--sequences", nargs="+",
                       help="only these sequences (default: every sequence folder of --gt)")
    split.add_argument("--overwrite", action="store_true",
                       help="replace files of an earlier run in --output (default: refuse them)")
    split.add_argument("--quiet", action="store_true", help="print nothing but errors")
    split.set_defaults(func=run_split)


def _existing_outputs(out: Path, names: list[str]) -> list[Path]:
    from ..eval.half_split import SEQMAP_NAME

    files = [out / SEQMAP_NAME]
    for name in names:
        files += [out / name / "gt" / "gt.txt", out / name / "seqinfo.ini"]
    return [f for f in files if f.exists()]


def run_split(args: argparse.Namespace) -> int:
    """Execute ``utrack gt split``."""
    from ..eval import write_half_split_gt
    from ..eval._seqinfo import find_sequences

    if not args.gt.is_dir():
        raise CommandError(f"--gt {args.gt}: no such folder (give the folder of the sequences)")
    if args.output.resolve() == args.gt.resolve():
        raise CommandError(
            f"--output {args.output}: is the --gt folder; the split would replace the full "
            "ground truth: choose another folder"
        )
    names = find_sequences(args.gt.resolve(), args.sequences)
    existing = _existing_outputs(args.output, names)
    if existing and not args.overwrite:
        raise CommandError(
            f"--output {args.output}: already holds {existing[0]}; pass --overwrite to "
            "replace it, or choose another folder"
        )
    prepare_output_dir(args.output, why="the ground truth of a split is one folder per sequence")
    written = write_half_split_gt(args.gt, args.output, split=SPLITS[args.split],  # type: ignore[arg-type]
                                  sequences=names)
    say(
        f"wrote the {args.split} ground truth of {len(written)} sequence(s) to {args.output}; "
        f"score results of `utrack track --split {args.split}` with "
        f"`utrack eval --gt {args.output}` (or `utrack eval --gt {args.gt} --split {args.split}`)",
        quiet=args.quiet,
    )
    return 0
