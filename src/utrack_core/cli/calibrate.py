"""``utrack calibrate``: learn box covariances for a deterministic detector, apply them."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._common import CommandError, emit_json, say
from ._unlabelled import check_options, run_fit_unlabelled, unlabelled_args
from .conventions import (
    RunRecord,
    check_split_frames,
    file_digest,
    prepare_output_dir,
    prepare_output_file,
    warn,
)

if TYPE_CHECKING:
    from ..io import ScoreMode

SPLITS = {"all": "all", "first-half": "first_half", "second-half": "second_half"}
KINDS = ("heteroscedastic", "constant", "size_proportional")
#: Where the image size came from when no size was given (never checked against the boxes).
EXTENT = "extent of the detections"
#: ``fit``'s default --min-score: the trackers' lowest threshold (ByteTrack's 0.1).
DEFAULT_FIT_MIN_SCORE = 0.1
#: How the per-file line of ``apply`` names where its score threshold came from.
SCORE_FROM = {"model": ", the model's --min-score", "--min-score": "", "default": ""}

EXAMPLES = """examples:
  # fit on the first half of every MOT17 sequence but MOT17-09 (detections: <seq>.txt files)
  utrack calibrate fit --detections MOT17/dets --gt MOT17/train --split first-half \\
      --exclude MOT17-09 --output yolox_x.model.json
  # give one file covariances (image size from --image-size, --seqinfo or seqinfo.ini beside it)
  utrack calibrate apply --model yolox_x.model.json --detections dets/MOT17-09.txt \\
      --output dets_cov/MOT17-09.txt --image-size 1920 1080
  # a whole folder (any layout: <seq>.txt, <seq>/det/det.txt, <seq>/det.txt), sizes from --gt
  utrack calibrate apply --model yolox_x.model.json --detections MOT17/dets \\
      --gt MOT17/train --output dets_cov/
  # no labels: rescale a model to your detector's detections through the tracker
  utrack calibrate fit --unlabelled --model yolox_x.model.json --detections my_dets/ \\
      --gt my_seqs/ --output my_dets.model.json
  # NLL, Energy Score and 95 % coverage on the held-out half
  utrack calibrate evaluate --model yolox_x.model.json --detections MOT17/dets \\
      --gt MOT17/train --split second-half

Outputs follow the common policy: parent folders are created, an existing file is replaced
only with --overwrite, a folder output resumes when the settings match (docs/conventions.md).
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

    def score_modes(q: argparse.ArgumentParser) -> None:
        q.add_argument(
            "--scores",
            choices=["strict", "clip", "rescale"],
            default="strict",
            help="scores outside [0, 1] in a MOT det.txt: reject (default), clip, or rescale "
            "(fit records its mode in the model's metadata)",
        )

    def data_args(q: argparse.ArgumentParser, gt_required: bool = True) -> None:
        q.add_argument(
            "--detections",
            required=True,
            type=Path,
            metavar="PATH",
            help="folder of detection files (<seq>.txt, <seq>/det/det.txt or <seq>/det.txt), "
            "or one detection file",
        )
        q.add_argument(
            "--gt",
            required=gt_required,
            type=Path,
            metavar="DIR",
            help="folder of <seq>/gt/gt.txt + <seq>/seqinfo.ini (the full sequences, e.g. "
            "MOT17/train, when --split is a half)"
            + ("" if gt_required else "; required unless --unlabelled (then only the image "
               "sizes are read from its seqinfo.ini files)"),
        )
        q.add_argument(
            "--split",
            choices=sorted(SPLITS),
            default="all",
            help="frames of every sequence to use (MOT17 half-val protocol; default all)",
        )
        q.add_argument(
            "--exclude",
            nargs="+",
            default=[],
            metavar="SEQ",
            help="sequences to leave out, e.g. MOT17-09 (the one to evaluate on); an unknown "
            "name is an error",
        )
        q.add_argument(
            "--iou",
            type=float,
            default=0.5,
            help="a detection matches a gt box at IoU >= this (default 0.5)",
        )
        q.add_argument(
            "--min-score",
            type=float,
            default=None,
            help="ignore detections scoring below this (fit: default 0.1, the trackers' "
            "lowest threshold, recorded in the model; evaluate: default the model's)",
        )
        score_modes(q)
        q.add_argument("--quiet", action="store_true", help="no per-sequence lines")
        q.add_argument("--json", action="store_true", help="print a JSON summary on stdout")

    fit = acts.add_parser(
        "fit",
        help="fit a model on labelled sequences",
        description="Match detections to ground truth and fit a covariance model.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    data_args(fit, gt_required=False)
    fit.add_argument(
        "--output",
        required=True,
        type=Path,
        metavar="PATH",
        help="model file to write (JSON); with --unlabelled and no --model, the rescaled "
        "detections (a utrack-detections file, or a folder for a folder input)",
    )
    fit.add_argument(
        "--kind",
        choices=KINDS,
        default="heteroscedastic",
        help="the learned model (default) or one of the two simple baselines: one constant "
        "covariance, or standard deviations proportional to the box size",
    )
    fit.add_argument(
        "--ridge",
        type=float,
        default=1e-3,
        help="ridge penalty of the heteroscedastic regressions (default 0.001)",
    )
    fit.add_argument("--overwrite", action="store_true", help="replace an existing --output")
    unlabelled_args(fit)
    fit.set_defaults(func=run_fit)

    app = acts.add_parser(
        "apply",
        help="write detection files with covariances",
        description="Give every detection a covariance from a fitted model; writes "
        "utrack-detections files (one per sequence for a folder input).",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    app.add_argument(
        "--model", required=True, type=Path, metavar="FILE", help="model file from `fit`"
    )
    app.add_argument(
        "--detections",
        required=True,
        type=Path,
        metavar="PATH",
        help="a detection file, or a folder of them (<seq>.txt, <seq>/det/det.txt, "
        "<seq>/det.txt)",
    )
    app.add_argument(
        "--output",
        required=True,
        type=Path,
        metavar="PATH",
        help="utrack-detections file, or a folder (one <seq>.txt per sequence) for a folder",
    )
    app.add_argument(
        "--image-size",
        type=float,
        nargs=2,
        metavar=("W", "H"),
        help="image size in pixels, for every file (default: --seqinfo, <gt>/<seq>/"
        "seqinfo.ini, or a seqinfo.ini beside the file; the extent of the boxes, with a "
        "warning, as a last resort for a single file). An error when it differs from that "
        "seqinfo.ini, or when more than 1 %% of the boxes lie entirely outside it",
    )
    app.add_argument(
        "--seqinfo", type=Path, metavar="FILE", help="take the image size from this seqinfo.ini"
    )
    app.add_argument(
        "--gt",
        type=Path,
        metavar="DIR",
        help="folder of <seq>/seqinfo.ini giving each sequence's image size",
    )
    app.add_argument(
        "--min-score",
        type=float,
        default=None,
        help="drop detections scoring below this (default: the --min-score the model was "
        "fitted with, recorded in it; 0 for a model that records none)",
    )
    score_modes(app)
    app.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    app.add_argument("--quiet", action="store_true", help="no per-file lines")
    app.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    app.set_defaults(func=run_apply)

    eva = acts.add_parser(
        "evaluate",
        help="NLL, Energy Score and 95 %% coverage on labelled data",
        description="Score a model's covariances on matched detections, per sequence and "
        "overall.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    data_args(eva)
    eva.add_argument(
        "--model", required=True, type=Path, metavar="FILE", help="model file from `fit`"
    )
    eva.add_argument(
        "--samples", type=int, default=200, help="Energy Score draws per detection (default 200)"
    )
    eva.add_argument("--seed", type=int, default=0, help="seed of the Energy Score draws")
    eva.set_defaults(func=run_evaluate)


def _check_numbers(args: argparse.Namespace) -> None:
    """Range checks of the numeric options, before any file is read."""
    if not 0.0 < args.iou <= 1.0:
        raise CommandError(f"--iou must lie in (0, 1], got {args.iou}", 2)
    if not 0.0 <= args.min_score <= 1.0:
        raise CommandError(f"--min-score must lie in [0, 1], got {args.min_score}", 2)
    if getattr(args, "samples", 1) < 1:
        raise CommandError(f"--samples must be >= 1, got {args.samples}", 2)
    if not getattr(args, "ridge", 1.0) > 0:
        raise CommandError(f"--ridge must be > 0, got {args.ridge}", 2)


def _collect(args: argparse.Namespace) -> tuple[Any, list[Any]]:
    from ..calibration import MatchedDetections, collect_matches, find_sequences, split_frames
    from ..errors import UtrackError
    from ..io import read_seqinfo, summarize_detection_file

    if args.min_score is None:
        args.min_score = DEFAULT_FIT_MIN_SCORE
    _check_numbers(args)
    if not args.detections.exists():
        raise CommandError(f"--detections {args.detections}: no such file or folder")
    try:
        sources = find_sequences(args.detections, args.gt, exclude=args.exclude)
    except UtrackError as exc:
        raise CommandError(str(exc).replace("exclude names", "--exclude names")) from None
    plans = []
    for src in sources:  # every sequence is checked before any is read
        frames = split_frames(src.gt_dir, SPLITS[args.split])  # type: ignore[arg-type]
        info = summarize_detection_file(src.detections)
        ini = src.gt_dir / "seqinfo.ini"
        seq = read_seqinfo(ini)
        check_split_frames(
            src.detections,
            (info.first_frame, info.last_frame),
            ini,
            seq.seq_length,
            args.split,
            (frames.start, frames.stop - 1),
        )
        size = (float(seq.im_width), float(seq.im_height))
        _check_extent(src.detections, size, os.fspath(ini), frames=frames, scores=args.scores)
        plans.append((src, frames))
    parts = []
    for src, frames in plans:
        part = collect_matches(src, frames, iou_threshold=args.iou, min_score=args.min_score,
                               scores=args.scores)  # fmt: skip
        say(
            f"{src.name}: frames {frames.start}-{frames.stop - 1}, {len(part)} matched detections",
            quiet=args.quiet,
        )
        parts.append(part)
    data = MatchedDetections.concatenate(parts)
    if len(data) == 0:
        raise CommandError(
            f"no detection of {args.detections} matches the ground truth of {args.gt} at IoU "
            f">= {args.iou} (scores >= {args.min_score}); check that they are the same sequences"
        )
    return data, parts


def run_fit(args: argparse.Namespace) -> int:
    """Execute ``utrack calibrate fit``."""
    from ..calibration import ConstantCovarianceModel, SizeProportionalModel, fit_model

    check_options(args)
    if args.unlabelled:
        return run_fit_unlabelled(args)
    prepare_output_file(args.output, overwrite=args.overwrite)
    data = _collect(args)[0]
    if args.kind == "heteroscedastic":
        model: Any = fit_model(data.features, data.errors, data.boxes, ridge=args.ridge)
    elif args.kind == "constant":
        model = ConstantCovarianceModel.fit(data.errors)
    else:
        model = SizeProportionalModel.fit(data.errors, data.boxes)
    meta = {
        "command": args.invocation,
        "detections": os.fspath(args.detections),
        "gt": os.fspath(args.gt),
        "split": args.split,
        "sequences": list(data.sequence_names),
        "excluded": args.exclude,
        "matched_detections": len(data),
        "iou": args.iou,
        "min_score": args.min_score,
        "scores": args.scores,
    }
    model.save(args.output, metadata=meta)
    say(
        f"fitted a {args.kind} model on {len(data)} matched detections -> {args.output}",
        quiet=args.quiet,
    )
    if args.json:
        emit_json({"model": os.fspath(args.output), **meta})
    return 0


def _seqinfo_candidates(args: argparse.Namespace, det: Path, name: str) -> list[Path]:
    """Where a detection file's seqinfo.ini may be, in the order they are tried."""
    if args.seqinfo is not None:
        return [args.seqinfo]
    if args.gt is not None:
        from ..io import gt_sequence_name

        return [args.gt / gt_sequence_name(args.gt, name) / "seqinfo.ini"]
    return [det.parent / "seqinfo.ini", det.parent.parent / "seqinfo.ini"]


def _given_size(args: argparse.Namespace, det: Path, ini: Path | None) -> tuple[float, float]:
    """``--image-size``, checked against the sequence's seqinfo.ini when there is one."""
    from ..io import read_seqinfo

    w, h = (float(v) for v in args.image_size)
    if not (w > 0 and h > 0):
        raise CommandError(f"--image-size must be positive, got {w:g} {h:g}", 2)
    if ini is None:
        return w, h
    info = read_seqinfo(ini)
    iw, ih = info.im_width, info.im_height
    if abs(w - iw) >= 0.5 or abs(h - ih) >= 0.5:
        swapped = " (W and H swapped?)" if abs(w - ih) < 0.5 and abs(h - iw) < 0.5 else ""
        raise CommandError(
            f"--image-size {w:g} {h:g} contradicts {ini} (imWidth={iw}, imHeight={ih}) for "
            f"{det}{swapped}; drop --image-size to use the seqinfo.ini, or pass "
            f"--image-size {iw} {ih}",
            2,
        )
    return w, h


def _image_size(
    args: argparse.Namespace, det: Path, name: str, single: bool
) -> tuple[tuple[float, float], str]:
    """Image size of one detection file and where it came from."""
    from ..calibration import image_extent
    from ..io import read_seqinfo

    candidates = _seqinfo_candidates(args, det, name)
    ini = next((c for c in candidates if c.is_file()), None)
    if args.seqinfo is not None and ini is None:
        raise CommandError(f"--seqinfo {args.seqinfo}: no such file")
    if args.image_size:
        return _given_size(args, det, ini), "--image-size"
    if ini is not None:
        info = read_seqinfo(ini)
        return (float(info.im_width), float(info.im_height)), os.fspath(ini)
    if args.gt is not None:
        raise CommandError(f"{candidates[0]}: no such file (needed for the image size of {det})")
    if not single:
        raise CommandError(
            f"{det}: no seqinfo.ini beside it; give the image size with --image-size W H or "
            "--gt DIR (a folder of <seq>/seqinfo.ini)"
        )
    w, h = image_extent(det, (np.inf, np.inf), scores=args.scores).extent
    if w <= 0 or h <= 0:
        raise CommandError(
            f"{det}: cannot infer the image size from an empty file; pass --image-size"
        )
    warn(
        f"{det}: no image size given; using the extent of the boxes, {w:.0f}x{h:.0f}, which "
        "is not the frame size (pass --image-size W H or --seqinfo for exact covariances)"
    )
    return (w, h), EXTENT


def _check_extent(
    det: Path,
    size: tuple[float, float],
    origin: str,
    *,
    frames: range | None = None,
    scores: ScoreMode = "strict",
) -> None:
    """Refuse an image size that most of the file's boxes cannot lie in (see image_extent)."""
    from ..calibration import MAX_OUTSIDE_IMAGE_FRACTION, MIN_EXTENT_FRACTION, image_extent

    if origin == EXTENT:
        return
    ext = image_extent(det, size, frames=frames, scores=scores)
    w, h = size
    if origin == "--image-size" and ext.underfills:
        warn(
            f"{det}: the boxes reach only x={ext.extent[0]:.0f}, y={ext.extent[1]:.0f} of the "
            f"{w:g}x{h:g} image of --image-size (less than "
            f"{100 * MIN_EXTENT_FRACTION:g} % of a side); check that it is this sequence's "
            "frame size (--seqinfo its seqinfo.ini checks it)"
        )
    if not ext.contradicts or ext.first_outside is None:
        return
    frame, box = ext.first_outside
    facts = (
        f"{ext.num_outside} of {ext.num_detections} detections of {det} lie entirely outside "
        f"a {w:g}x{h:g} image (more than {100 * MAX_OUTSIDE_IMAGE_FRACTION:g} %; first: frame "
        f"{frame}, box x1={box[0]:.0f} y1={box[1]:.0f} x2={box[2]:.0f} y2={box[3]:.0f}; "
        f"the boxes reach x={ext.extent[0]:.0f}, y={ext.extent[1]:.0f})"
    )
    if origin == "--image-size":
        flip = image_extent(det, (h, w), frames=frames, scores=scores)
        swapped = f"; W and H swapped? --image-size {h:g} {w:g} fits them" if (
            not flip.contradicts) else ""  # fmt: skip
        raise CommandError(
            f"--image-size {w:g} {h:g}: {facts}{swapped}; give this sequence's frame size "
            "(--image-size W H, or --seqinfo its seqinfo.ini)",
            2,
        )
    raise CommandError(
        f"{origin} (imWidth={w:g}, imHeight={h:g}) does not fit its detections: {facts}; "
        "check that the detections are of this sequence and in its pixels (not of a resized "
        "frame)"
    )


def _resolve_min_score(args: argparse.Namespace) -> tuple[float, str]:
    """Return ``apply``'s score threshold (--min-score, else the model's) and its origin."""
    from ..calibration import fitted_min_score

    fitted = fitted_min_score(args.model)
    if args.min_score is None:
        if fitted is None:
            say(
                f"note: {args.model} records no min_score: keeping every detection (pass "
                "--min-score the score threshold of the model's fit data)",
                quiet=args.quiet,
            )
            return 0.0, "default"
        return fitted, "model"
    if not 0.0 <= args.min_score <= 1.0:
        raise CommandError(f"--min-score must lie in [0, 1], got {args.min_score}", 2)
    if fitted is not None and args.min_score != fitted:
        lower = (
            "; the fit never saw the scores in between, so the domain check flags them"
            if args.min_score < fitted
            else ""
        )
        say(
            f"note: --min-score {args.min_score:g} differs from the {fitted:g} {args.model} was "
            f"fitted with{lower}",
            quiet=args.quiet,
        )
    return float(args.min_score), "--min-score"


def run_apply(args: argparse.Namespace) -> int:
    """Execute ``utrack calibrate apply``."""
    from .. import __version__
    from ..calibration import DomainCheck, DomainShiftWarning, apply_model, load_model
    from ..io import sequence_name

    src: Path = args.detections
    if not src.exists():
        raise CommandError(f"--detections {src}: no such file or folder")
    _check_model_path(args.model)
    model = load_model(args.model)
    min_score, min_score_from = _resolve_min_score(args)
    record: RunRecord | None = None
    if src.is_dir():
        jobs = [(n, p, args.output / f"{n}.txt") for n, p in detection_folder(src, args)]
        sizes = [_image_size(args, det, name, False) for name, det, _ in jobs]
        for (_, det, _), (size, origin) in zip(jobs, sizes, strict=True):
            _check_extent(det, size, origin, scores=args.scores)
        prepare_output_dir(args.output)
        record = RunRecord(
            args.output,
            command="utrack calibrate apply",
            settings={
                "utrack": __version__,
                "model_sha256": file_digest(args.model),
                "image_size": args.image_size,
                "gt": None if args.gt is None else os.fspath(args.gt.resolve()),
                "min_score": min_score,
                "scores": args.scores,
            },
            overwrite=args.overwrite,
            existing_outputs=[o for _, _, o in jobs if o.exists()],
        )
    else:
        jobs = [(sequence_name(src), src, args.output)]
        prepare_output_file(args.output, overwrite=args.overwrite)
        sizes = [_image_size(args, src, jobs[0][0], True)]
        _check_extent(src, *sizes[0], scores=args.scores)
    report: dict[str, Any] = {}
    skipped = 0
    if record is not None:
        record.save()  # before any output: an output never exists without its record
    if getattr(model, "fit_range", None) is None:
        say(
            f"note: {args.model} stores no fit range (a baseline kind or an older file): the "
            "detections are not checked against the model's fit data",
            quiet=args.quiet,
        )
    for (name, det, out), (size, origin) in zip(jobs, sizes, strict=True):
        facts = {"sha256": file_digest(det), "image_size": list(size), "output": out.name}
        if record is not None and record.is_done(name, facts, out):
            skipped += 1
            continue
        check = DomainCheck(getattr(model, "fit_range", None))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DomainShiftWarning)  # printed below as one line
            n = apply_model(model, det, out, size, min_score=min_score,
                            scores=args.scores, domain_check=check)  # fmt: skip
        if record is not None:
            record.mark_done(name, facts)
        say(
            f"{n} detections with covariances -> {out} (image size {size[0]:g}x{size[1]:g} "
            f"from {origin}; scores >= {min_score:g}{SCORE_FROM[min_score_from]})",
            quiet=args.quiet,
        )
        domain = check.report()
        if domain is not None and domain.flagged:
            print(f"warning: {det}: {domain.message()}", file=sys.stderr)  # even with --quiet
        elif domain is not None and domain.clipped:
            say(f"note: {det}: {100 * domain.clipped:.1f} % of the detections got a clipped "
                "covariance (boxes unlike any the model was fitted on; docs/calibration.md, "
                "Extrapolation)", quiet=args.quiet)
        report[name] = {
            "output": os.fspath(out),
            "detections": n,
            "image_size": size,
            "image_size_from": origin,
            "min_score": min_score,
            "min_score_from": min_score_from,
            "domain_check": domain.to_dict() if domain is not None else None,
        }
    if record is not None and record.resumed:
        say(f"{args.output}: skipped {skipped}, re-ran {len(report)}", quiet=args.quiet)
    if args.json:
        emit_json(report[jobs[0][0]] if record is None else report)
    return 0


def detection_folder(src: Path, args: argparse.Namespace) -> list[tuple[str, Path]]:
    """Return the (sequence, file) pairs of a detection folder (``--seqinfo`` is refused)."""
    from ..errors import UtrackError
    from ..io import find_detection_files

    if args.seqinfo is not None:
        raise CommandError("--seqinfo describes one sequence; for a folder give --gt", 2)
    try:
        return find_detection_files(src)
    except UtrackError as exc:
        raise CommandError(str(exc)) from None


def _check_model_path(path: Path) -> None:
    if not path.is_file():
        raise CommandError(f"--model {path}: no such file (write one with `calibrate fit`)")


def run_evaluate(args: argparse.Namespace) -> int:
    """Execute ``utrack calibrate evaluate``."""
    from ..calibration import MatchedDetections, evaluate_model, fitted_min_score, load_model

    _check_model_path(args.model)
    model = load_model(args.model)
    if args.min_score is None:
        args.min_score = fitted_min_score(args.model)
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
