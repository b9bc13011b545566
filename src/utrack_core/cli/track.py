"""``utrack track``: run a tracker over a detection file or a folder of sequences."""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..config import config_to_dict
from ..errors import UtrackError
from ..io.runner import TRACKER_NAMES, build_tracker, track_sequence
from ..parallel import Task, TaskResult, run_tasks
from ._camera_motion import add_camera_motion_argument, camera_motion_of, check_camera_motion_option
from ._common import CommandError, Progress, emit_json, say
from ._config import resolve_config
from .conventions import (
    RunRecord,
    check_split_frames,
    file_digest,
    prepare_output_dir,
    prepare_output_file,
    warn,
)
from .parallel_args import add_parallel_arguments, failure_lines, parallel_config

EXAMPLES = """examples:
  utrack track --tracker ut-bytetrack --detections dets/MOT17-09.txt --output out/MOT17-09.txt
  utrack track --tracker bytetrack --detections dets/ --output results/ \\
      --gt MOT17/train --split second-half
  utrack track --tracker ut-ocsort --detections dets/ --output results/ \\
      --set uncertainty.tau1=0.5 --set max_age=60
  utrack config show --tracker ut-ocsort > tracker.toml   # edit, then:
  utrack track --config tracker.toml --detections dets/ --output results/
  utrack track --format bdd100k --dataset bdd100k --tracker bytetrack \\
      --detections bdd_dets.json --output bdd_tracks.json
  utrack track --tracker ut-bytetrack --detections dets/ --output results/ --workers 2
  utrack track --tracker ut-bytetrack --detections /shared/dets/ --output /shared/res/ --ray auto
  utrack track --tracker ut-bytetrack --variant calibrated --detections dets/ --output res/ \
      --offline                      # files, not live streams: refine the finished tracks
  utrack track --tracker ut-ocsort --detections dets/ --output res/ --offline-steps stitch,smooth
  utrack track --tracker ut-bytetrack --detections dets/ --output res/ --offline \\
      --results-format native        # refined boxes with their (smoothed) covariances
  utrack track --tracker ut-bytetrack --variant calibrated --detections dets/ --output res/ \\
      --set uncertainty.covariance_scale=fixed   # the detector's R as given; the preset
                                     # shrinks it where the tracker's own innovations
                                     # say it is too large (docs/calibration.md)
  utrack track --tracker bytetrack --detections dets/ --output res/ \\
      --set uncertainty.refind_gate=9.4877   # occlusion options, off by default: re-find
                                     # by the grown covariance (in the calibrated OC-SORT
                                     # preset), birth hold-back (docs/occlusion.md)
  utrack track --tracker ut-ocsort --variant calibrated --detections dets/ --output res/ \\
      --set uncertainty.birth_occlusion_exempt=0.5   # an uncertain box at least half inside
                                     # another box may start a track (opt-in; docs/trackers.md)
  utrack track --tracker ut-ocsort --variant calibrated --detections dets/ --output res/ \\
      --set uncertainty.birth_persistence=5   # a held-back birth starts a tentative track,
                                     # confirmed by 3 matches; here by 5 (docs/trackers.md)
"""

SPLITS = {"all": "all", "first-half": "first_half", "second-half": "second_half"}


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "track",
        help="track a detection file or a folder of sequences",
        description="Run ByteTrack, OC-SORT or their UncertaintyTrack variants and write "
        "MOTChallenge result files (frame,id,x,y,w,h,score,-1,-1,-1).",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--tracker", choices=TRACKER_NAMES,
                   help="required unless --config names it (the command line wins)")
    p.add_argument(
        "--detections",
        required=True,
        type=Path,
        help="a detection file (utrack-detections or MOT det.txt) or a folder of <seq>.txt",
    )
    p.add_argument(
        "--output",
        required=True,
        type=Path,
        help="result file, or a folder (one <seq>.txt per sequence) for a folder input",
    )
    p.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="TOML file: tracker, any config field, an [uncertainty] table "
        "(`utrack config show` prints one); --set applies after it",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field (dotted keys for uncertainty.*); repeatable. A value "
        "the tracker would not read (uncertainty.tau1 without uncertainty.ellipse_filter, "
        "...) is an error",
    )
    p.add_argument(
        "--dataset",
        choices=["mot17", "bdd100k"],
        default="mot17",
        help="selects the paper's thresholds of the UncertaintyTrack variants",
    )
    p.add_argument(
        "--released",
        action="store_true",
        help="use the authors' released behaviour where it differs from the paper "
        "(ut-bytetrack / ut-ocsort only)",
    )
    p.add_argument(
        "--variant",
        choices=["paper", "calibrated"],
        default=None,
        help="UncertaintyTrack variant of ut-bytetrack / ut-ocsort: 'paper' (the paper's "
        "settings, default) or 'calibrated' (for calibrated covariances: learned with "
        "'utrack calibrate' or a calibrated probabilistic detector; docs/trackers.md); "
        "an error with the baselines, which have no variants",
    )
    p.add_argument(
        "--format",
        choices=["mot", "bdd100k"],
        default="mot",
        help="mot: detection files -> MOTChallenge results; bdd100k: a Scalabel JSON of "
        "detections (all videos) -> a Scalabel JSON of tracks",
    )
    p.add_argument(
        "--gt",
        type=Path,
        help="folder of <seq>/seqinfo.ini (frame ranges and rates for --split; result files "
        "take its sequence names, e.g. MOT17-09-SDP.txt -> MOT17-09-FRCNN.txt)",
    )
    p.add_argument(
        "--seqinfo",
        type=Path,
        help="the seqinfo.ini of a single detection file (instead of --gt; the file may "
        "then have any name)",
    )
    p.add_argument(
        "--split",
        choices=sorted(SPLITS),
        default="all",
        help="frames to track (MOT17 half-val protocol; needs --gt or --seqinfo with the "
        "full sequences); output frames are renumbered from 1 as the half-val ground truth",
    )
    p.add_argument(
        "--scores",
        choices=["strict", "clip", "rescale"],
        default="strict",
        help="scores outside [0, 1] in a MOT det.txt (e.g. MOT15's raw detector scores): "
        "reject (default), clip to [0, 1], or rescale the file's range to [0, 1]",
    )
    p.add_argument(
        "--decimals",
        default="1,2",
        metavar="BOX[,SCORE]",
        help="digits after the decimal point of the written boxes and scores (default 1,2: "
        "the official ByteTrack/OC-SORT writers); 'full' writes exact values",
    )
    p.add_argument(
        "--min-box-area",
        type=float,
        default=0.0,
        help="drop output boxes with w*h <= this (reference evaluators: 100)",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace existing results (default: refuse an existing result file; a folder "
        "run resumes, skipping sequences finished with the same settings)",
    )
    p.add_argument(
        "--scale-buffer-with-frame-rate",
        action="store_true",
        help="set frame_rate from the sequence's seqinfo.ini so the lost-track buffer "
        "is in seconds (the reference trackers assume 30 fps everywhere)",
    )
    add_camera_motion_argument(p)
    p.add_argument(
        "--offline",
        action="store_true",
        help="refine each finished sequence before writing it (for files, not live "
        "streams): the recommended steps, " + ",".join(_refine_steps()[1]) + "; with a "
        "--camera-motion file the steps move with the same warps as the tracker "
        "(docs/offline.md)",
    )
    p.add_argument(
        "--offline-steps",
        metavar="STEPS",
        help="the offline steps to run, comma-separated, in this order: "
        + ",".join(_refine_steps()[0]) + " (implies --offline)",
    )
    p.add_argument(
        "--results-format",
        choices=["mot", "native"],
        default="mot",
        help="mot: MOTChallenge results; native: the native track results with each box's "
        "covariance (with --offline: the smoothed or interpolated covariances) and a "
        "'filled' column, exact values (docs/formats.md#native-track-results); "
        "`utrack refine --format mot` turns one into MOTChallenge results",
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    add_parallel_arguments(p, what="sequence")
    p.set_defaults(func=run)


def _refine_steps() -> tuple[tuple[str, ...], tuple[str, ...]]:
    from ..refine import RECOMMENDED_STEPS, STEPS

    return STEPS, RECOMMENDED_STEPS


def offline_steps(args: argparse.Namespace) -> tuple[str, ...] | None:
    """Return the steps of ``--offline`` / ``--offline-steps``, or None for neither."""
    from ..refine import RECOMMENDED_STEPS, parse_steps

    if args.offline_steps is None:
        return RECOMMENDED_STEPS if args.offline else None
    try:
        return parse_steps(args.offline_steps)
    except UtrackError as exc:
        raise CommandError(f"--offline-steps: {exc}", 2) from None


def parse_decimals(text: str) -> tuple[int | None, int | None]:
    """Parse ``--decimals``: ``N``, ``BOX,SCORE`` or ``full``.

    Examples
    --------
    >>> parse_decimals("1,2"), parse_decimals("3"), parse_decimals("full")
    ((1, 2), (3, 3), (None, None))
    """
    if text.strip().lower() == "full":
        return None, None
    parts = [t.strip() for t in text.split(",")]
    if len(parts) in (1, 2) and all(t.isdigit() and int(t) <= 17 for t in parts):
        box = int(parts[0])
        return box, int(parts[-1])
    raise CommandError(
        f"--decimals takes N, BOX,SCORE (digits 0-17) or 'full', got {text!r}", 2
    )


def _seqinfo_of(args: argparse.Namespace, name: str, det: Path) -> Path | None:
    """Return the seqinfo.ini of a sequence: --seqinfo, else <gt>/<name>/seqinfo.ini, or None."""
    if args.seqinfo is not None:
        return Path(args.seqinfo)
    if args.gt is None:
        return None
    ini: Path = args.gt / name / "seqinfo.ini"
    if not ini.is_file():
        import difflib

        names = sorted(p.name for p in args.gt.iterdir()) if args.gt.is_dir() else []
        close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]}?" if close else ""
        raise CommandError(
            f"{ini}: missing, needed for the frames of {det} (sequence {name}){hint} "
            "--gt must hold <seq>/seqinfo.ini for each sequence; for a single file with "
            "another name pass --seqinfo"
        )
    return ini


def _frame_range(
    args: argparse.Namespace, name: str, det: Path, span: tuple[int | None, int | None]
) -> tuple[int, int | None, bool, Path | None]:
    """First and last frame to track, whether to renumber, and the seqinfo.ini used."""
    from ..eval.half_split import half_split_range
    from ..io import read_seqinfo

    ini = _seqinfo_of(args, name, det)
    if ini is None:
        if args.split != "all":
            raise CommandError(
                "--split needs --gt (the folder of <seq>/seqinfo.ini) or --seqinfo", 2
            )
        return 1, None, False, None
    info = read_seqinfo(ini)
    first, last = half_split_range(info.seq_length, SPLITS[args.split])  # type: ignore[arg-type]
    check_split_frames(det, span, ini, info.seq_length, args.split, (first, last))
    return first, last, args.split != "all", ini


def _seq_length(ini: Path) -> int:
    from ..io import read_seqinfo

    return int(read_seqinfo(ini).seq_length)


def _image_size(ini: Path) -> tuple[float, float]:
    from ..io import read_seqinfo

    info = read_seqinfo(ini)
    return float(info.im_width), float(info.im_height)


def _gt_name(gt: Path | None, stem: str) -> str:
    from ..io import gt_sequence_name

    return gt_sequence_name(gt, stem)


def _with_sequence_frame_rate(config: Any, ini: Path | None, name: str) -> Any:
    if ini is None:
        raise CommandError(
            f"--scale-buffer-with-frame-rate needs the seqinfo.ini of {name} (--gt or --seqinfo)"
        )
    from ..io import read_seqinfo

    rate = float(read_seqinfo(ini).frame_rate)
    if hasattr(config, "scale_max_age_with_frame_rate"):
        return dataclasses.replace(config, frame_rate=rate, scale_max_age_with_frame_rate=True)
    return dataclasses.replace(config, frame_rate=rate)


def run_bdd100k(args: argparse.Namespace, config: Any) -> int:
    """Track every video of a BDD100K (Scalabel) detection file, write Scalabel tracks."""
    from ..io import BDD100K_TRACKING_CLASSES, read_bdd100k, write_bdd100k
    from ..io.bdd100k import BDD100K_CLASS_IDS
    from ..io.runner import track_frames

    if args.detections.is_dir():
        raise CommandError("--format bdd100k takes one JSON file of detections", 2)
    prepare_output_file(args.output, overwrite=args.overwrite)
    videos = read_bdd100k(args.detections)
    keep = np.array([BDD100K_CLASS_IDS[c] for c in BDD100K_TRACKING_CLASSES])
    out: dict[str, list[Any]] = {}
    summary: dict[str, Any] = {
        "tracker": args.tracker,
        "config": config_to_dict(config),
        "videos": {},
    }
    for name, frames in videos.items():
        tracker = build_tracker(config)
        pairs = []
        for frame, ann in frames:
            d = ann[np.isin(ann.labels, keep) & ~ann.ignore].to_detections()
            pairs.append((frame, d))
        out[name] = list(track_frames(tracker, pairs))
        summary["videos"][name] = {"frames": len(pairs), "rows": sum(len(t) for _, t in out[name])}
    write_bdd100k(args.output, out)
    say(f"{len(out)} video(s) tracked -> {args.output}", quiet=args.quiet)
    if args.json:
        emit_json(summary)
    return 0


def _settings(args: argparse.Namespace, config: Any, decimals: tuple[Any, Any]) -> dict[str, Any]:
    """Return what changes the results of a folder run (compared on resume)."""
    from .. import __version__

    return {
        "utrack": __version__,
        "tracker": args.tracker,
        "variant": args.variant,
        "config": config_to_dict(config),
        "split": args.split,
        "gt": None if args.gt is None else os.fspath(Path(args.gt).resolve()),
        "scores": args.scores,
        "decimals": list(decimals),
        "min_box_area": args.min_box_area,
        "scale_buffer_with_frame_rate": args.scale_buffer_with_frame_rate,
        "camera_motion": args.camera_motion,
        "camera_motion_min_shift": args.camera_motion_min_shift,
        **({} if offline_steps(args) is None else {"offline": list(offline_steps(args) or ())}),
        **({} if args.results_format == "mot" else {"results_format": args.results_format}),
    }


def run(args: argparse.Namespace) -> int:
    """Execute ``utrack track``."""
    from ..io import find_detection_files, sequence_name, summarize_detection_file

    args.tracker, config = resolve_config(args)
    decimals = parse_decimals(args.decimals)
    steps = offline_steps(args)
    if steps is not None and args.format == "bdd100k":
        raise CommandError("--offline refines MOT result files; --format bdd100k has none", 2)
    if args.results_format != "mot" and args.format == "bdd100k":
        raise CommandError("--results-format native writes MOT sequences; --format bdd100k "
                           "writes one Scalabel JSON", 2)
    src: Path = args.detections
    if not src.exists():
        raise CommandError(f"--detections {src}: no such file or folder")
    if args.seqinfo is not None:
        if src.is_dir():
            raise CommandError(
                "--seqinfo describes one sequence; for a folder of sequences give --gt", 2
            )
        if not Path(args.seqinfo).is_file():
            raise CommandError(f"--seqinfo {args.seqinfo}: no such file")
        if args.gt is not None:
            raise CommandError("give --gt or --seqinfo, not both", 2)
    if args.gt is not None and not Path(args.gt).is_dir():
        raise CommandError(f"--gt {args.gt}: not a folder (it must hold <seq>/seqinfo.ini)")
    if not (args.min_box_area >= 0):
        raise CommandError(f"--min-box-area must be >= 0, got {args.min_box_area}", 2)
    check_camera_motion_option(args.camera_motion, args.camera_motion_min_shift, src, args.format)
    if steps is not None and args.camera_motion == "innovations":
        warn("--offline with --camera-motion innovations: the offline steps work in image "
             "pixels (the estimate is not kept); give a GMC file to refine with the camera")
    if args.format == "bdd100k":
        if args.workers not in (None, 1) or args.ray is not None:
            raise CommandError(
                "--workers and --ray run a folder of MOT detection files; "
                "--format bdd100k tracks its one JSON file in this process",
                2,
            )
        return run_bdd100k(args, config)
    if src.is_file() and src.suffix.lower() == ".json":
        raise CommandError(
            f"--detections {src}: a JSON file; BDD100K (Scalabel) detections need "
            "--format bdd100k, MOT detections are text files"
        )
    record: RunRecord | None = None
    if src.is_dir():
        try:
            found = find_detection_files(src)
        except UtrackError as exc:
            raise CommandError(str(exc)) from None
        out_dir: Path = args.output
        prepare_output_dir(out_dir)
        names = [(_gt_name(args.gt, n), p) for n, p in found]
        jobs = [(n, p, out_dir / f"{n}.txt") for n, p in names]
        record = RunRecord(
            out_dir,
            command="utrack track",
            settings=_settings(args, config, decimals),
            overwrite=args.overwrite,
            existing_outputs=[o for _, _, o in jobs if o.exists()],
        )
    else:
        prepare_output_file(args.output, overwrite=args.overwrite)
        jobs = [(_gt_name(args.gt, sequence_name(src)), src, args.output)]
    # every input is checked before any sequence is tracked
    plans = []
    for name, det_path, out_path in jobs:
        info = summarize_detection_file(det_path)
        span = (info.first_frame, info.last_frame)
        plans.append((name, det_path, out_path, info, *_frame_range(args, name, det_path, span)))
    cmc = {  # every camera-motion file is checked before any sequence is tracked
        p[0]: camera_motion_of(
            args.camera_motion, p[0], sequence_name(p[1]),
            None if p[7] is None else _seq_length(p[7]), p[5] or p[3].last_frame,
        )
        for p in plans
    }
    plain = [p[1] for p in plans if p[3].rows and not p[3].covariances]
    if args.tracker.startswith("ut-") and plain:
        more = f" (and {len(plain) - 1} more file(s))" if len(plain) > 1 else ""
        warn(
            f"{plain[0]}{more}: no box covariances, so {args.tracker} runs as its baseline "
            f"{args.tracker[3:]} except for relaxation (docs/trackers.md); "
            "`utrack calibrate apply` adds learned covariances"
        )
    summary: dict[str, Any] = {
        "tracker": args.tracker,
        "config": config_to_dict(config),
        "sequences": {},
    }
    try:
        parallel = parallel_config(args)
    except ValueError as exc:
        raise CommandError(str(exc), 2) from None
    counts = {"skipped": 0, "ran": 0}
    if record is not None:
        record.save()  # before any result: a result file never exists without its record
    bar = Progress(len(plans), "tracking", quiet=args.quiet or len(plans) == 1)
    tasks: list[Task] = []
    facts_of: dict[str, dict[str, Any]] = {}
    for name, det_path, out_path, info, first, last, renumber, ini in plans:
        facts = {
            "input": os.fspath(det_path.resolve()),
            "sha256": file_digest(det_path),
            "output": out_path.name,
            "frames": [first, last],
        }
        if cmc[name] not in (None, "innovations"):
            facts["camera_motion_sha256"] = file_digest(Path(str(cmc[name])))
        if record is not None and record.is_done(name, facts, out_path):
            summary["sequences"][name] = {"skipped": "finished with the same settings and input"}
            counts["skipped"] += 1
            bar.step()
            continue
        if info.rows == 0 and info.other_lines == 0:
            warn(f"{det_path}: no detections; {out_path} will be empty")
        cfg = config
        if args.scale_buffer_with_frame_rate:
            cfg = _with_sequence_frame_rate(config, ini, name)
        options = {
            "first_frame": first,
            "last_frame": last,
            "renumber": renumber,
            "min_box_area": args.min_box_area,
            "scores": args.scores,
            "decimals": decimals[0],
            "score_decimals": decimals[1],
            "camera_motion": cmc[name],
            "camera_motion_min_shift": args.camera_motion_min_shift,
            "image_size": None if ini is None else _image_size(ini),
            "offline_steps": steps,
            "results_format": args.results_format,
        }
        # the frames to track are the cost: --workers starts the longest sequences first
        end = last if last is not None else (info.last_frame or first)
        tasks.append(Task(name, (cfg, det_path, out_path), options, cost=end - first + 1))
        facts_of[name] = facts
        summary["sequences"][name] = {
            "detections": os.fspath(det_path),
            "output": os.fspath(out_path),
            "frame_range": [first, last],
            "renumbered": renumber,
        }

    def finished(done: TaskResult) -> None:
        entry = summary["sequences"][done.name]
        if done.ok:
            counts["ran"] += 1
            if record is not None:
                record.mark_done(done.name, facts_of[done.name])
            result = done.value
            entry.update(
                frames=result.frames,
                input_detections=result.detections,
                rows=result.rows,
                seconds=round(result.seconds, 4),
            )
            if not bar.enabled:
                say(
                    f"{done.name}: {result.frames} frames, {result.rows} rows -> "
                    f"{entry['output']} ({result.frames / max(result.seconds, 1e-9):.0f} frames/s)",
                    quiet=args.quiet,
                )
        else:
            entry.update(failed=done.error, error=done.error_type)
        bar.step()

    results = run_tasks(track_sequence, tasks, config=parallel, on_result=finished)
    bar.close()
    if record is not None and record.resumed:
        say(
            f"{args.output}: skipped {counts['skipped']} (finished with the same settings and "
            f"inputs), re-ran {counts['ran']}",
            quiet=args.quiet,
        )
    if args.json:
        emit_json(summary)
    failed = failure_lines(results)
    if failed and not src.is_dir():
        raise CommandError(str(results[0].error))
    if failed:
        raise CommandError(
            f"{len(failed)} of {len(tasks)} sequence(s) failed (the others are written; rerun "
            "the same command to redo only these):\n  " + "\n  ".join(failed)
        )
    return 0
