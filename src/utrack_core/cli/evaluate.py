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
from ._parallel import add_parallel_arguments, parallel_config

EXAMPLES = """examples:
  utrack eval --gt MOT17/val_half --results results/
  utrack eval --gt MOT17/val_half --results results/ --json scores.json --csv scores.csv
  utrack eval --format bdd100k --gt labels.json --results predictions.json
  utrack eval --gt MOT17/val_half --results results/ --workers 2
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
        help="MOTChallenge rules (distractor classes)",
    )
    p.add_argument("--sequences", nargs="+", help="evaluate only these sequences")
    p.add_argument("--json", type=Path, dest="json_path", help="write the scores as JSON")
    p.add_argument("--csv", type=Path, dest="csv_path", help="write one row per sequence as CSV")
    p.add_argument("--print-json", action="store_true", help="print the JSON on stdout")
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


def run(args: argparse.Namespace) -> int:
    """Execute ``utrack eval``."""
    from .. import eval as ev

    try:
        parallel = parallel_config(args)
        if args.format == "bdd100k":
            result = ev.evaluate_bdd100k(args.gt, args.results, parallel=parallel)
        else:
            result = ev.evaluate_mot_challenge(
                args.gt,
                args.results,
                sequences=args.sequences,
                benchmark=args.benchmark,
                parallel=parallel,
            )
    except ImportError as exc:
        raise CommandError(str(exc)) from None
    except (UtrackError, OSError) as exc:
        raise CommandError(str(exc)) from None
    data = result.to_dict()
    if not args.quiet:
        print(result.format_table())
    if args.json_path:
        write_json(args.json_path, data)
    if args.csv_path:
        from ..io.atomic import atomic_write

        with atomic_write(os.fspath(args.csv_path)) as fh:
            fh.write(result_csv(data))
    if args.print_json:
        emit_json(data)
    return 0
