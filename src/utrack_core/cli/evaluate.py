"""``utrack eval``: score result files with TrackEval (MOTChallenge or BDD100K rules)."""

from __future__ import annotations

import argparse
import csv
import io
import os
from pathlib import Path
from typing import Any

from ..errors import UtrackError
from ._common import CommandError, emit_json, write_json
from .conventions import prepare_output_file
from .parallel_args import add_parallel_arguments, parallel_config
from .track import SPLITS

EXAMPLES = """examples:
  utrack eval --gt MOT17/val_half --results results/
  utrack eval --gt MOT17/train --split second-half --results results/   # half-val
  utrack eval --gt MOT17/val_half --results results/ --json scores.json --csv scores.csv
  utrack eval --format bdd100k --gt labels.json --results predictions.json
  utrack eval --gt MOT17/val_half --results results/ --workers 2
  utrack eval --gt MOT17/val_half --results ut/ --compare baseline/   # paired bootstrap
"""


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "eval",
        help="score tracking results (HOTA, CLEAR, Identity) with TrackEval",
        description="Evaluate MOTChallenge result files against a ground-truth folder "
        "(<seq>/gt/gt.txt + seqinfo.ini), or BDD100K Scalabel JSON, with TrackEval. "
        "Needs the eval extra: pip install 'utrack-core[eval]'.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--gt", required=True, type=Path, help="ground-truth folder (or BDD100K JSON)")
    p.add_argument("--results", required=True, type=Path, help="folder of <seq>.txt (or JSON)")
    p.add_argument("--format", choices=["mot", "bdd100k"], default="mot")
    p.add_argument(
        "--benchmark",
        choices=["MOT15", "MOT16", "MOT17", "MOT20"],
        default="MOT17",
        help="MOTChallenge rules (distractor classes; default MOT17); must match the "
        "ground truth: MOT15 for its 10-column gt without classes, MOT16/17/20 for 9 "
        "columns with a class (a mismatch is refused, as it changes the scores)",
    )
    p.add_argument(
        "--split",
        choices=sorted(SPLITS),
        default="all",
        help="score results of one half of each sequence, as `utrack track --split` writes "
        "them (frames renumbered from 1), against --gt with the full sequences (e.g. "
        "MOT17/train); second-half is MOT17 half-val and scores exactly as ByteTrack's "
        "gt_val_half (`utrack gt split` writes that ground truth)",
    )
    p.add_argument("--sequences", nargs="+", help="evaluate only these sequences")
    p.add_argument("--json", type=Path, dest="json_path", help="write the scores as JSON")
    p.add_argument("--csv", type=Path, dest="csv_path", help="write one row per sequence as CSV")
    p.add_argument("--print-json", action="store_true", help="print the JSON on stdout")
    p.add_argument(
        "--allow-partial",
        action="store_true",
        help="score results that cover under 60 %% of the ground truth's frames (default: "
        "refuse them, as they usually mean ground truth of the wrong split)",
    )
    p.add_argument(
        "--compare",
        type=Path,
        metavar="BASELINE",
        help="also score this results folder (same ground truth and sequences) and print "
        "results - BASELINE with a paired bootstrap over sequences: 95 %% interval, share "
        "of resamples won, sequences won (MOTChallenge format only)",
    )
    p.add_argument("--bootstrap", type=int, default=10_000, metavar="N",
                   help="resamples of --compare (default 10000)")
    p.add_argument("--seed", type=int, default=0, help="seed of --compare's resampling")
    p.add_argument("--overwrite", action="store_true", help="replace existing --json/--csv files")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")
    add_parallel_arguments(p, what="sequence")
    p.set_defaults(func=run)


def result_csv(data: dict[str, Any]) -> str:
    """CSV text with one row per sequence and a COMBINED row."""
    buf = io.StringIO()
    rows = [(name, scores) for name, scores in data["sequences"].items()]
    rows.append(("COMBINED", data["combined"]))
    keys = list(data["combined"].keys())
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["sequence", *keys])
    for name, scores in rows:
        writer.writerow([name, *[scores.get(k, "") for k in keys]])
    return buf.getvalue()


#: Share of the ground truth's annotated frames the results must span (else: refuse).
MIN_COVERAGE = 0.6


def _check_coverage(args: argparse.Namespace) -> None:
    """Refuse results that span too little of the ground truth (e.g. the other split)."""
    from ..eval._seqinfo import find_sequences
    from ..io import summarize_detection_file

    try:
        names = find_sequences(args.gt.resolve(), args.sequences)
    except (UtrackError, OSError):
        return  # the evaluation reports it
    for name in names:
        res, gt = args.results / f"{name}.txt", args.gt / name / "gt" / "gt.txt"
        if not (res.is_file() and gt.is_file()):
            continue
        r, g = summarize_detection_file(res), summarize_detection_file(gt)
        if r.first_frame is None or r.last_frame is None:
            continue
        if g.first_frame is None or g.last_frame is None:
            continue
        span = _gt_span(args, name, (g.first_frame, g.last_frame))
        if span is None:
            continue
        lo, hi = span
        covered = min(r.last_frame, hi) - max(r.first_frame, lo) + 1
        if covered < MIN_COVERAGE * (hi - lo + 1):
            split = "" if args.split == "all" else f" of its {args.split} split"
            raise CommandError(
                f"{res}: results cover frames {r.first_frame}-{r.last_frame}, "
                f"{100 * max(covered, 0) / (hi - lo + 1):.0f} % of the ground truth's frames "
                f"{lo}-{hi}{split} ({gt}); {_coverage_hint(args)}, or pass --allow-partial "
                "to score them anyway"
            )


def _gt_span(
    args: argparse.Namespace, name: str, frames: tuple[int, int]
) -> tuple[int, int] | None:
    """Return the gt's first and last frame as the results number them.

    None leaves the case to the evaluation, which names a missing seqinfo.ini or a gt
    frame beyond seqLength.
    """
    from ..eval import half_split_range
    from ..eval._seqinfo import read_seqinfo, seqinfo_length

    ini = args.gt / name / "seqinfo.ini"
    try:
        length = seqinfo_length(read_seqinfo(ini), ini)
    except (UtrackError, OSError):
        return None
    if frames[1] > length:
        return None
    first, last = half_split_range(length, SPLITS[args.split])  # type: ignore[arg-type]
    lo, hi = max(frames[0], first), min(frames[1], last)
    return None if hi < lo else (lo - first + 1, hi - first + 1)


def _coverage_hint(args: argparse.Namespace) -> str:
    if args.split == "all":
        return (
            "results of `utrack track --split second-half` (frames renumbered from 1) are "
            "scored with --split second-half and the full ground truth (e.g. --gt MOT17/train)"
        )
    return (
        f"--split {args.split} needs results tracked with that split; results of whole "
        "sequences need --split all"
    )


def run(args: argparse.Namespace) -> int:
    """Execute ``utrack eval``."""
    from .. import eval as ev

    for path, option in ((args.json_path, "--json"), (args.csv_path, "--csv")):
        if path is not None:
            prepare_output_file(path, overwrite=args.overwrite, option=option)
    if not args.gt.exists():
        raise CommandError(f"--gt {args.gt}: no such file or folder")
    if not args.results.exists():
        raise CommandError(f"--results {args.results}: no such file or folder")
    if args.format != "mot" and args.split != "all":
        raise CommandError("--split needs --format mot (BDD100K has no half split)", 2)
    if args.compare is not None:
        if args.format != "mot":
            raise CommandError("--compare needs --format mot (a paired bootstrap over sequences)")
        if not args.compare.exists():
            raise CommandError(f"--compare {args.compare}: no such folder")
    if args.format == "mot" and not args.allow_partial:
        _check_coverage(args)
    try:
        parallel = parallel_config(args)
        baseline = None
        if args.format == "bdd100k":
            result = ev.evaluate_bdd100k(args.gt, args.results, parallel=parallel)
        else:
            def score(folder: Path) -> Any:
                return ev.evaluate_mot_challenge(
                    args.gt, folder, sequences=args.sequences, benchmark=args.benchmark,
                    split=SPLITS[args.split], parallel=parallel,  # type: ignore[arg-type]
                )

            result = score(args.results)
            if args.compare is not None:
                baseline = score(args.compare)
        comparison = (
            None if baseline is None
            else ev.paired_bootstrap(result, baseline, metrics=("HOTA", "IDF1", "MOTA", "IDs"),
                                     n_resamples=args.bootstrap, seed=args.seed)
        )
    except ImportError as exc:
        raise CommandError(str(exc)) from None
    except (UtrackError, OSError) as exc:
        raise CommandError(str(exc)) from None
    data = result.to_dict()
    if comparison is not None:
        data["comparison"] = {
            "baseline": os.fspath(args.compare),
            "n_resamples": args.bootstrap,
            "seed": args.seed,
            "metrics": {
                name: {
                    "difference": d.difference, "ci_low": d.ci_low, "ci_high": d.ci_high,
                    "confidence": d.confidence, "prob_better": d.prob_better,
                    "sequences_better": d.sequences_better,
                    "sequences_worse": d.sequences_worse, "approximate": d.approximate,
                    "per_sequence": dict(d.per_sequence),
                }
                for name, d in comparison.items()
            },
        }
    if not args.quiet:
        print(result.format_table())
        if comparison is not None:
            print(f"\n{args.results} - {args.compare} (paired bootstrap over sequences, "
                  f"{args.bootstrap} resamples, seed {args.seed}):")
            for d in comparison.values():
                print("  " + d.describe())
    if args.json_path:
        write_json(args.json_path, data)
    if args.csv_path:
        from ..io.atomic import atomic_write

        with atomic_write(os.fspath(args.csv_path)) as fh:
            fh.write(result_csv(data))
    if args.print_json:
        emit_json(data)
    return 0
