"""``utrack calibrate fit --unlabelled``: the scale of R from unlabelled detections.

A thin layer over :func:`utrack_core.calibration.unlabelled.fit_unlabelled_scale`: read the
detections (covariances from ``--model`` or their own), run the tracker, write the model
rescaled by the fitted ``c`` (``calibrate apply`` reads it unchanged) or, without
``--model``, the detections with their covariances times ``c``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from ._common import CommandError, emit_json, say
from .conventions import file_digest, prepare_output_dir, prepare_output_file

#: Defaults of the labelled-only options of ``fit``, refused when changed with --unlabelled.
LABELLED_ONLY: dict[str, Any] = {
    "split": "all", "iou": 0.5, "kind": "heteroscedastic", "ridge": 1e-3
}
#: Defaults of the --unlabelled-only options, refused when changed without it.
UNLABELLED_ONLY: dict[str, Any] = {
    "model": None, "image_size": None, "seqinfo": None, "tracker": "ut-bytetrack",
    "variant": "calibrated", "set": [], "statistic": "measurement",
}


def unlabelled_args(q: argparse.ArgumentParser) -> None:
    """Add the --unlabelled options to ``calibrate fit``."""
    g = q.add_argument_group(
        "unlabelled fit (--unlabelled)",
        "Fit one scale c for the detection covariances from the tracker's own innovations "
        "(no --gt labels): the median NIS of the confident matches (score > 0.6, IoU >= 0.5 "
        "with the prediction) is brought to the chi-square median 3.357, rerunning the "
        "tracker until c settles. The model file records c and the number of matches "
        "(metadata.unlabelled_fit).",
    )
    g.add_argument("--unlabelled", action="store_true",
                   help="fit the scale of --model's covariances (or the detections' own) "
                   "without ground truth")  # fmt: skip
    g.add_argument("--model", type=Path, metavar="FILE",
                   help="the model to rescale (from `calibrate fit`); without it the detections "
                   "must carry covariances and --output gets them rescaled")  # fmt: skip
    g.add_argument("--image-size", type=float, nargs=2, metavar=("W", "H"),
                   help="image size for --model's features (default: --seqinfo, <gt>/<seq>/"
                   "seqinfo.ini or a seqinfo.ini beside the file), as in `calibrate apply`")
    g.add_argument("--seqinfo", type=Path, metavar="FILE",
                   help="take the image size from this seqinfo.ini")
    g.add_argument("--tracker", choices=["ut-bytetrack"], default="ut-bytetrack",
                   help="the tracker run over the detections (ByteTrack: the tracker with the "
                   "online scale)")
    g.add_argument("--variant", choices=["calibrated", "paper"], default="calibrated",
                   help="its preset (default calibrated)")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a tracker config field, as in `utrack track`")
    g.add_argument("--statistic", choices=["measurement", "innovation"], default="measurement",
                   help="measurement (default): z^T (cR)^-1 z, exactly scale-equivariant; "
                   "innovation: z^T (HPH^T + cR)^-1 z, which has no solution where the "
                   "process noise alone explains the innovations (docs/calibration.md)")


def check_options(args: argparse.Namespace) -> None:
    """Refuse the options of the other kind of fit (nothing is dropped in silence)."""
    unlabelled = args.unlabelled
    for name, default in (LABELLED_ONLY if unlabelled else UNLABELLED_ONLY).items():
        if getattr(args, name) != default:
            flag = "--" + name.replace("_", "-")
            why = "a labelled fit's option" if unlabelled else "an --unlabelled option"
            raise CommandError(f"{flag} is {why}; drop it" + (
                "" if unlabelled else " or add --unlabelled"), 2)  # fmt: skip
    if not unlabelled and args.gt is None:
        raise CommandError("--gt is required (or --unlabelled to fit a scale without labels)", 2)


def _sources(args: argparse.Namespace) -> list[tuple[str, Path]]:
    from ..io import sequence_name
    from .calibrate import detection_folder  # (calibrate imports this module at its top)

    src: Path = args.detections
    if not src.exists():
        raise CommandError(f"--detections {src}: no such file or folder")
    if not src.is_dir():
        return [(sequence_name(src), src)]
    found = detection_folder(src, args)
    unknown = sorted(set(args.exclude) - {n for n, _ in found})
    if unknown:
        raise CommandError(f"--exclude names {unknown} are not sequences of {src}", 2)
    return [(n, p) for n, p in found if n not in args.exclude]


def _read(args: argparse.Namespace, model: Any, name: str, det: Path, single: bool) -> list[Any]:
    """One sequence's frames, every one fed (gaps filled), with the covariances to scale."""
    from ..calibration import apply_to_detections
    from ..io import iter_frames, read_detections
    from .calibrate import _check_extent, _image_size

    pairs = read_detections(det, scores=args.scores)
    if args.min_score is not None:
        pairs = ((f, d[d.scores >= args.min_score]) for f, d in pairs)
    if model is not None:
        size, origin = _image_size(args, det, name, single)
        _check_extent(det, size, origin, scores=args.scores)
        pairs = ((f, apply_to_detections(model, d, size)) for f, d in pairs)
    frames = list(iter_frames(pairs, with_covariances=True))
    if model is None and any(d.covariances is None and len(d) for _, d in frames):
        raise CommandError(
            f"{det}: the detections carry no covariances; pass --model FILE (a model from "
            "`utrack calibrate fit`) or give utrack-detections with covariances"
        )
    return frames


def run_fit_unlabelled(args: argparse.Namespace) -> int:
    """Execute ``utrack calibrate fit --unlabelled``."""
    from ..calibration import fitted_min_score, load_model
    from ..calibration.unlabelled import fit_unlabelled_scale
    from ..consistency import SelfCalibrationConfig
    from ..errors import UtrackError
    from ..io.runner import tracker_config

    jobs = _sources(args)
    model = None
    if args.model is not None:
        if not args.model.is_file():
            raise CommandError(
                f"--model {args.model}: no such file (write one with `calibrate fit`)"
            )
        model = load_model(args.model)
        if args.min_score is None:  # as `calibrate apply` would keep them
            args.min_score = fitted_min_score(args.model)
    if args.min_score is not None and not 0.0 <= args.min_score <= 1.0:
        raise CommandError(f"--min-score must lie in [0, 1], got {args.min_score}", 2)
    single = not args.detections.is_dir()
    if model is None and not single:
        prepare_output_dir(args.output)
        taken = [args.output / f"{n}.txt" for n, _ in jobs]
        taken = [o for o in taken if o.exists()]
        if taken and not args.overwrite:
            raise CommandError(f"--output {taken[0]} exists; pass --overwrite to replace it")
    else:
        prepare_output_file(args.output, overwrite=args.overwrite)
    try:
        config = tracker_config(args.tracker, variant=args.variant, overrides=args.set)
        sequences = [_read(args, model, name, det, single) for name, det in jobs]
        fit = fit_unlabelled_scale(
            config, sequences, selfcal=SelfCalibrationConfig(statistic=args.statistic)
        )
    except CommandError:
        raise
    except UtrackError as exc:
        raise CommandError(f"--detections {args.detections}: {exc}") from None
    record = {
        **fit.to_dict(),
        "detections": os.fspath(args.detections),
        "sequences": [n for n, _ in jobs],
        "tracker": args.tracker,
        "variant": args.variant,
        "set": args.set,
        "min_score": args.min_score,
    }
    if model is not None:
        _write_model(args, model, fit.scale, record)
    else:
        _write_detections(args, jobs, sequences, fit.scale)
    say(
        f"fitted scale c = {fit.scale:.4g} for R from {fit.matches} confident matches "
        f"({len(fit.scales)} tracker passes; median {fit.statistic} NIS {fit.median_nis_before:.3g}"
        f" -> {fit.median_nis_after:.3g}, target 3.357) -> {args.output}",
        quiet=args.quiet,
    )
    if args.json:
        emit_json({"output": os.fspath(args.output), **record})
    return 0


def _write_model(
    args: argparse.Namespace, model: Any, scale: float, record: dict[str, Any]
) -> None:
    """Write the model times `scale`, its metadata kept (apply's --min-score) plus the fit."""
    from ..calibration.model import _read_document
    from ..calibration.unlabelled import scale_model

    meta = dict(_read_document(os.fspath(args.model)).get("metadata") or {})
    meta["unlabelled_fit"] = {**record, "command": args.invocation,
                              "source_model": os.fspath(args.model),
                              "source_model_sha256": file_digest(args.model)}  # fmt: skip
    scale_model(model, scale).save(args.output, metadata=meta)


def _write_detections(
    args: argparse.Namespace, jobs: list[tuple[str, Path]], sequences: list[Any], scale: float
) -> None:
    """Each sequence's detections with covariances times `scale` (empty frames left out)."""
    from ..io import write_detections

    for (name, _), frames in zip(jobs, sequences, strict=True):
        out = args.output if not args.detections.is_dir() else args.output / f"{name}.txt"
        write_detections(out, [(f, d.with_covariances(d.covariances * scale))
                               for f, d in frames if len(d)], covariances=True)  # fmt: skip
