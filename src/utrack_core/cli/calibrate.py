"""``utrack calibrate``: learn box covariances for a deterministic detector, apply them."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from ._common import CommandError, emit_json, say

SPLITS = {"all": "all", "first-half": "first_half", "second-half": "second_half"}
KINDS = ("heteroscedastic", "constant", "size_proportional")

EXAMPLES = """examples:
  utrack calibrate fit --detections MOT17/dets --gt MOT17/train --split first-half \\
      --output yolox_x.model.json
  utrack calibrate apply --model yolox_x.model.json --detections dets/MOT17-09.txt \\
      --output dets_cov/MOT17-09.txt --image-size 1920 1080
  utrack calibrate evaluate --model yolox_x.model.json --detections MOT17/dets \\
      --gt MOT17/train --split second-half
"""


def add_parser(sub: Any) -> None:
    """Register the subcommand and its actions."""
    p = sub.add_parser(
        "calibrate",
        help="fit / apply / evaluate a learned box-covariance model",
        description="Fit a heteroscedastic Gaussian model of a detector's box errors on "
        "labelled sequences, and apply it to detection files to give every box a covariance.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    acts = p.add_subparsers(dest="action", metavar="ACTION")
    acts.required = True

    def data_args(q: argparse.ArgumentParser) -> None:
        q.add_argument(
            "--detections", required=True, type=Path, help="folder of <seq>.txt detection files"
        )
        q.add_argument(
            "--gt", required=True, type=Path, help="folder of <seq>/gt/gt.txt + <seq>/seqinfo.ini"
        )
        q.add_argument(
            "--split",
            choices=sorted(SPLITS),
            default="all",
            help="frames of every sequence to use (MOT17 half-val protocol)",
        )
        q.add_argument(
            "--exclude",
            nargs="+",
            default=[],
            metavar="SEQ",
            help="sequences to leave out (e.g. the one to evaluate)",
        )
        q.add_argument("--iou", type=float, default=0.5, help="detection-gt matching IoU")
        q.add_argument(
            "--min-score", type=float, default=0.1, help="ignore lower-scoring detections"
        )

    fit = acts.add_parser("fit", help="fit a model on labelled sequences")
    data_args(fit)
    fit.add_argument("--output", required=True, type=Path, help="model file (JSON)")
    fit.add_argument(
        "--kind",
        choices=KINDS,
        default="heteroscedastic",
        help="the learned model or one of the two simple baselines",
    )
    fit.add_argument("--ridge", type=float, default=1e-3, help="ridge penalty of the regressions")
    fit.add_argument("--quiet", action="store_true")
    fit.add_argument("--json", action="store_true", help="print a JSON summary")
    fit.set_defaults(func=run_fit)

    app = acts.add_parser("apply", help="write a detection file with covariances")
    app.add_argument("--model", required=True, type=Path)
    app.add_argument("--detections", required=True, type=Path, help="detection file")
    app.add_argument("--output", required=True, type=Path, help="utrack-detections file")
    app.add_argument(
        "--image-size",
        type=float,
        nargs=2,
        metavar=("W", "H"),
        help="image size in pixels (default: seqinfo.ini next to the file, "
        "else the extent of the detections)",
    )
    app.add_argument("--seqinfo", type=Path, help="take the image size from this seqinfo.ini")
    app.add_argument("--min-score", type=float, default=0.0, help="drop lower-scoring detections")
    app.add_argument("--quiet", action="store_true")
    app.add_argument("--json", action="store_true", help="print a JSON summary")
    app.set_defaults(func=run_apply)

    eva = acts.add_parser("evaluate", help="NLL, Energy Score and 95 %% coverage on labelled data")
    data_args(eva)
    eva.add_argument("--model", required=True, type=Path)
    eva.add_argument("--samples", type=int, default=200, help="Energy Score draws per detection")
    eva.add_argument("--seed", type=int, default=0)
    eva.add_argument("--quiet", action="store_true")
    eva.add_argument("--json", action="store_true", help="print a JSON summary")
    eva.set_defaults(func=run_evaluate)


def _collect(args: argparse.Namespace) -> tuple[Any, list[Any]]:
    from ..calibration import MatchedDetections, collect_matches, find_sequences, split_frames

    sources = find_sequences(args.detections, args.gt, exclude=args.exclude)
    parts = []
    for src in sources:
        frames = split_frames(src.gt_dir, SPLITS[args.split])  # type: ignore[arg-type]
        part = collect_matches(src, frames, iou_threshold=args.iou, min_score=args.min_score)
        say(
            f"{src.name}: frames {frames.start}-{frames.stop - 1}, {len(part)} matched detections",
            quiet=args.quiet,
        )
        parts.append(part)
    return MatchedDetections.concatenate(parts), parts


def run_fit(args: argparse.Namespace) -> int:
    """Execute ``utrack calibrate fit``."""
    from ..calibration import ConstantCovarianceModel, SizeProportionalModel, fit_model

    data = _collect(args)[0]
    if args.kind == "heteroscedastic":
        model: Any = fit_model(data.features, data.errors, data.boxes, ridge=args.ridge)
    elif args.kind == "constant":
        model = ConstantCovarianceModel.fit(data.errors)
    else:
        model = SizeProportionalModel.fit(data.errors, data.boxes)
    meta = {
        "command": "utrack calibrate fit " + " ".join(sys.argv[3:]) if len(sys.argv) > 3 else "",
        "detections": os.fspath(args.detections),
        "gt": os.fspath(args.gt),
        "split": args.split,
        "sequences": list(data.sequence_names),
        "excluded": args.exclude,
        "matched_detections": len(data),
        "iou": args.iou,
        "min_score": args.min_score,
    }
    model.save(args.output, metadata=meta)
    say(
        f"fitted a {args.kind} model on {len(data)} matched detections -> {args.output}",
        quiet=args.quiet,
    )
    if args.json:
        emit_json({"model": os.fspath(args.output), **meta})
    return 0


def _image_size(args: argparse.Namespace) -> tuple[tuple[float, float], str]:
    from ..io import read_detections, read_seqinfo

    if args.image_size:
        return (float(args.image_size[0]), float(args.image_size[1])), "--image-size"
    candidates = (
        [args.seqinfo]
        if args.seqinfo
        else [args.detections.parent / "seqinfo.ini", args.detections.parent.parent / "seqinfo.ini"]
    )
    for c in candidates:
        if c is not None and c.is_file():
            info = read_seqinfo(c)
            return (float(info.im_width), float(info.im_height)), os.fspath(c)
    if args.seqinfo:
        raise CommandError(f"{args.seqinfo}: no such file")
    w = h = 0.0
    for _, d in read_detections(args.detections):
        if len(d):
            w, h = max(w, float(d.boxes[:, 2].max())), max(h, float(d.boxes[:, 3].max()))
    if w <= 0 or h <= 0:
        raise CommandError("cannot infer the image size from an empty file; pass --image-size")
    return (w, h), "extent of the detections (pass --image-size to be exact)"


def run_apply(args: argparse.Namespace) -> int:
    """Execute ``utrack calibrate apply``."""
    from ..calibration import apply_model, load_model

    model = load_model(args.model)
    size, origin = _image_size(args)
    if args.output.parent and not args.output.parent.exists():
        args.output.parent.mkdir(parents=True)
    n = apply_model(model, args.detections, args.output, size, min_score=args.min_score)
    say(
        f"{n} detections with covariances -> {args.output} (image size {size[0]:g}x{size[1]:g} "
        f"from {origin})",
        quiet=args.quiet,
    )
    if args.json:
        emit_json(
            {
                "output": os.fspath(args.output),
                "detections": n,
                "image_size": size,
                "image_size_from": origin,
            }
        )
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    """Execute ``utrack calibrate evaluate``."""
    from ..calibration import MatchedDetections, evaluate_model, load_model

    model = load_model(args.model)
    parts = _collect(args)[1]
    out: dict[str, Any] = {}
    for part in [*parts, MatchedDetections.concatenate(parts)]:
        name = part.sequence_names[0] if len(part.sequence_names) == 1 else "ALL"
        q = evaluate_model(
            model, part, rng=np.random.default_rng(args.seed), num_samples=args.samples
        )
        out[name] = {
            "matched": q.num_matched,
            "nll": q.nll,
            "energy_score": q.energy_score,
            "coverage_95": q.coverage.corner_rate,
        }
        if not args.quiet:
            print(
                f"{name:16s} n={q.num_matched:6d} NLL={q.nll:8.3f} ES={q.energy_score:8.3f} "
                f"coverage95={100 * q.coverage.corner_rate:5.1f}%"
            )
    if args.json:
        emit_json(out)
    return 0
