"""``utrack tune``: choose the calibrated variant's settings on labelled sequences.

Tracks every candidate of :func:`utrack_core.tuning.calibrated_candidates` on every
sequence, scores each sequence with TrackEval, cross-validates the choice (leave one
sequence out, or k folds) and writes a TOML file that ``utrack track --config FILE``
reads: by default the configuration best on all sequences if the cross-validation says
that choosing pays over the defaults, else the defaults (``--write best`` always writes
the best candidate).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from ._common import CommandError, Progress, emit_json, say

EXAMPLES = """examples:
  utrack tune --tracker ut-bytetrack --detections dets/ --gt MOT17/train \\
      --split second-half --min-box-area 100 --output ut-bytetrack.toml
  utrack track --config ut-bytetrack.toml --detections new_dets/ --output results/

--detections holds one detection file with covariances per sequence (<seq>.txt,
<seq>/det/det.txt or <seq>/det.txt; frames numbered as in the ground truth); --gt one
<seq>/gt/gt.txt + <seq>/seqinfo.ini each. The run tracks every candidate on every sequence
(12 candidates for OC-SORT, 24 for ByteTrack), so budget about 24x one tracking run; a
progress line per candidate goes to stderr when it is not a terminal (--quiet: none).
Detections without covariances are refused (the candidates differ only in how they use
them): `utrack calibrate apply` adds learned ones.

The table's HOTA, IDF1, MOTA and IDs are TrackEval's combined scores of each candidate on
all sequences, the numbers `utrack eval` prints for its results; the cross-validation
line's HOTA* is the GT-weighted mean of the held-out sequences' HOTA (docs/trackers.md)."""


#: What the starred HOTA of the cross-validation line is (not the table's HOTA).
POOLED_HOTA = (
    "HOTA* = mean of the held-out sequences' HOTA weighted by their ground-truth boxes, "
    "not TrackEval's combined HOTA of the table"
)


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    from ..tuning import OBJECTIVES

    p = sub.add_parser(
        "tune",
        help="choose the calibrated variant's settings by cross-validation",
        description="Track every candidate setting of the calibrated UncertaintyTrack "
        "variant on your labelled sequences, choose by leave-one-sequence-out (or k-fold) "
        "cross-validation, report what tuning buys over the fixed defaults under the same "
        "protocol, and write the chosen configuration as TOML for `utrack track --config`.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--tracker", choices=["ut-bytetrack", "ut-ocsort"], required=True,
                   help="UncertaintyTrack on top of ByteTrack or OC-SORT")
    p.add_argument("--detections", type=Path, required=True,
                   help="folder of <seq>.txt detection files with covariances")
    p.add_argument("--gt", type=Path, required=True,
                   help="folder of <seq>/gt/gt.txt and <seq>/seqinfo.ini")
    p.add_argument("--split", choices=["all", "first-half", "second-half"], default="all",
                   help="frames to use: every frame (default) or one half as in MOT17 "
                   "half-val (frames n//2+2..n for second-half)")
    p.add_argument("--objective", choices=list(OBJECTIVES), default="hota+idf1",
                   help="what to maximise (sum of percentages; default hota+idf1)")
    p.add_argument("--folds", type=int, default=None,
                   help="k-fold cross-validation over sequences (default: leave one out)")
    p.add_argument("--min-box-area", type=float, default=0.0,
                   help="drop output boxes with w*h <= this (reference evaluators: 100)")
    p.add_argument("--benchmark", choices=["MOT17", "MOT16", "MOT20", "MOT15"], default="MOT17",
                   help="TrackEval's distractor rules (MOT15: none)")
    p.add_argument("--output", type=Path, required=True,
                   help="TOML file to write (read by `utrack track --config`)")
    p.add_argument("--write", choices=["recommended", "best"], default="recommended",
                   help="what --output gets: 'recommended' (default) the best candidate "
                   "on all sequences if its cross-validated score beats the defaults, "
                   "else the defaults; 'best' the best candidate regardless")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --output file")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print the cross-validation as JSON")
    p.set_defaults(func=run)


def _sequences(dets: Path, gt: Path) -> list[tuple[str, Path]]:
    """Return the labelled sequences: (name, detection file) with a ground truth under `gt`."""
    from ..errors import UtrackError
    from ..io.layout import find_detection_files, gt_sequence_name

    try:
        found = find_detection_files(dets)
    except UtrackError as exc:
        raise CommandError(f"--detections {exc}", 2) from None
    if not gt.is_dir():
        raise CommandError(f"--gt {gt}: not a folder of <seq>/gt/gt.txt + <seq>/seqinfo.ini", 2)
    out = [(gt_sequence_name(gt, name), path) for name, path in found]
    missing = [n for n, _ in out if not (gt / n / "gt" / "gt.txt").is_file()]
    if missing:
        raise CommandError(
            f"--gt {gt}: no <seq>/gt/gt.txt for {', '.join(missing)} (every detection file "
            "needs its ground truth to be tuned on)"
        )
    if len(out) < 2:
        raise CommandError("cross-validation needs at least two labelled sequences", 2)
    return out


def _reason(cv: Any, write: str, objective: str, n: int) -> str:
    """Why the written candidate was written (the TOML's first comment, the last line)."""
    best = f"best {objective} on {n} sequences"
    if cv.tuning_pays:
        return f"{best}; under cross-validation choosing beats the defaults"
    if write == "best":
        return f"{best} (--write best; under cross-validation it does not beat the defaults)"
    if cv.chosen == cv.default_label:
        return f"the calibrated preset itself scores the {best}"
    return (f"the best on all sequences ({cv.chosen}) does not beat the calibrated preset "
            "under cross-validation")


def _check_covariances(files: dict[str, Path], n_candidates: int) -> None:
    """Refuse detections without covariances: every candidate would track (nearly) alike."""
    from ..io.layout import summarize_detection_file

    plain = [p for p in files.values() if not summarize_detection_file(p).covariances]
    if plain:
        more = f" (and {len(plain) - 1} more file(s))" if len(plain) > 1 else ""
        raise CommandError(
            f"{plain[0]}{more}: no box covariances; the {n_candidates} candidates differ only "
            "in how they use them (birth gate, Kalman noise), so they would track alike: add "
            "learned covariances with `utrack calibrate apply` first (docs/calibration.md)"
        )


def run(args: argparse.Namespace) -> int:
    """Execute ``utrack tune``."""
    from ..eval import evaluate_mot_challenge, half_split_range, write_half_split_gt
    from ..io import read_seqinfo
    from ..io.config_toml import write_config_toml
    from ..io.layout import summarize_detection_file
    from ..io.runner import build_tracker, track_file
    from ..tuning import calibrated_candidates, cross_validate
    from .conventions import check_split_frames, prepare_output_file

    prepare_output_file(args.output, overwrite=args.overwrite)
    seqs = _sequences(args.detections, args.gt)
    names = [n for n, _ in seqs]
    files = dict(seqs)
    base = "bytetrack" if args.tracker == "ut-bytetrack" else "ocsort"
    candidates = calibrated_candidates(base)  # type: ignore[arg-type]
    _check_covariances(files, len(candidates))
    split = {"all": None, "first-half": "first_half", "second-half": "second_half"}[args.split]
    scores: dict[str, Any] = {}
    combined: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="utrack-tune-") as tmp_s:
        tmp = Path(tmp_s)
        gt = args.gt
        if split is not None:
            gt = tmp / "gt"
            write_half_split_gt(args.gt, gt, split=split, sequences=names)  # type: ignore[arg-type]
        ranges = {}
        for n in names:
            info_path = args.gt / n / "seqinfo.ini"
            if not info_path.is_file():
                raise CommandError(f"{info_path}: missing (needed for the frames of {n})")
            length = read_seqinfo(info_path).seq_length
            ranges[n] = (1, length) if split is None else half_split_range(length, split)  # type: ignore[arg-type]
            span = summarize_detection_file(files[n])
            check_split_frames(files[n], (span.first_frame, span.last_frame), info_path, length,
                               args.split, ranges[n])
        bar = Progress(len(candidates), "tuning", quiet=args.quiet)
        for i, cand in enumerate(candidates):
            start = time.perf_counter()
            out = tmp / f"c{i}"
            out.mkdir()
            for n in names:
                first, last = ranges[n]
                track_file(build_tracker(cand.config), files[n],
                           out / f"{n}.txt", first_frame=first, last_frame=last,
                           renumber=split is not None, min_box_area=args.min_box_area)
            ev = evaluate_mot_challenge(gt, out, sequences=names, benchmark=args.benchmark)
            scores[cand.label] = dict(ev.sequences)
            combined[cand.label] = ev.combined
            bar.step()
            if not bar.enabled:  # a log or a pipe: one line per candidate instead of a bar
                got = ev.combined
                say(f"tuning: {i + 1}/{len(candidates)} {cand.label}: HOTA {got.HOTA:.2f} "
                    f"IDF1 {got.IDF1:.2f} MOTA {got.MOTA:.2f} "
                    f"({time.perf_counter() - start:.1f} s)", quiet=args.quiet)
        bar.close()
    cv = cross_validate(scores, objective=args.objective, folds=args.folds, combined=combined)
    written = cv.chosen if args.write == "best" else cv.recommended
    chosen = next(c for c in candidates if c.label == written)
    protocol = "leave one sequence out" if args.folds is None else f"{args.folds}-fold"
    summary = (
        f"cross-validated ({protocol}, {args.objective}): tuned HOTA* {cv.tuned['HOTA']:.2f} "
        f"IDF1 {cv.tuned['IDF1']:.2f} MOTA {cv.tuned['MOTA']:.2f} IDs {cv.tuned['IDs']:.0f} "
        f"vs default HOTA* {cv.default['HOTA']:.2f} IDF1 {cv.default['IDF1']:.2f} "
        f"MOTA {cv.default['MOTA']:.2f} IDs {cv.default['IDs']:.0f} "
        f"({POOLED_HOTA})"
    )
    why = _reason(cv, args.write, args.objective, len(names))
    command = args.invocation
    write_config_toml(
        args.output,
        chosen.config,
        tracker=args.tracker,
        comment=[
            f"utrack tune: {written} ({why})",
            summary,
            f"sequences: {', '.join(names)}",
            command,
        ],
    )
    if args.json:
        emit_json({"output": str(args.output), "written": written, "sequences": names,
                   **cv.to_dict()})
        return 0
    width = max(len(c.label) for c in candidates)
    # the table's scores are TrackEval's combined ones: what `utrack eval` prints
    lines = [f"{'candidate':{width}s}   HOTA   IDF1   MOTA    IDs   (all sequences, as "
             "utrack eval)"]
    for c in candidates:
        s = cv.all_sequences[c.label]
        mark = " <- best" if c.label == cv.chosen else ""
        if c.label == written:
            mark += " <- written"
        lines.append(f"{c.label:{width}s} {s['HOTA']:6.2f} {s['IDF1']:6.2f} {s['MOTA']:6.2f} "
                     f"{s['IDs']:6.0f}{mark}")
    print("\n".join(lines), flush=True)
    say(summary, quiet=args.quiet)
    say(f"wrote {args.output} ({written}: {why}); use: utrack track --config {args.output}",
        quiet=args.quiet)
    return 0
