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
from ..parallel import Task, TaskResult, run_tasks
from ..runner import TRACKER_NAMES, build_tracker, track_sequence, tracker_config
from ._common import CommandError, Progress, emit_json, say
from ._parallel import add_parallel_arguments, failure_lines, parallel_config

EXAMPLES = """examples:
  utrack track --tracker ut-bytetrack --detections dets/MOT17-09.txt --output out/MOT17-09.txt
  utrack track --tracker bytetrack --detections dets/ --output results/ \\
      --gt MOT17/train --split second-half
  utrack track --tracker ut-ocsort --detections dets/ --output results/ \\
      --set uncertainty.tau1=0.5 --set max_age=60
  utrack track --format bdd100k --dataset bdd100k --tracker bytetrack \\
      --detections bdd_dets.json --output bdd_tracks.json
  utrack track --tracker ut-bytetrack --detections dets/ --output results/ --workers 2
  utrack track --tracker ut-bytetrack --detections /shared/dets/ --output /shared/res/ --ray auto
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
    p.add_argument("--tracker", required=True, choices=TRACKER_NAMES)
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
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field (dotted keys for uncertainty.*); repeatable",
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
        help="use the authors' released behaviour where it differs from the paper",
    )
    p.add_argument(
        "--variant",
        choices=["paper", "calibrated"],
        default="paper",
        help="UncertaintyTrack variant of ut-bytetrack / ut-ocsort: 'paper' (the paper's "
        "settings, default) or 'calibrated' (for calibrated covariances: learned with "
        "'utrack calibrate' or a calibrated probabilistic detector; docs/trackers.md)",
    )
    p.add_argument(
        "--format",
        choices=["mot", "bdd100k"],
        default="mot",
        help="mot: detection files -> MOTChallenge results; bdd100k: a Scalabel JSON of "
        "detections (all videos) -> a Scalabel JSON of tracks",
    )
    p.add_argument(
        "--gt", type=Path, help="folder of <seq>/seqinfo.ini (frame ranges and rates for --split)"
    )
    p.add_argument(
        "--split",
        choices=sorted(SPLITS),
        default="all",
        help="frames to track (MOT17 half-val protocol; needs --gt); output frames "
        "are renumbered from 1 as the half-val ground truth",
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
        help="re-track sequences whose result file exists (default: skip them, "
        "so an interrupted folder run resumes)",
    )
    p.add_argument(
        "--scale-buffer-with-frame-rate",
        action="store_true",
        help="set frame_rate from <gt>/<seq>/seqinfo.ini so the lost-track buffer "
        "is in seconds (the reference trackers assume 30 fps everywhere)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print a JSON summary on stdout")
    add_parallel_arguments(p, what="sequence")
    p.set_defaults(func=run)


def _frame_range(gt: Path | None, name: str, split: str) -> tuple[int, int | None, bool]:
    if split == "all" and gt is None:
        return 1, None, False
    if gt is None:
        raise CommandError("--split needs --gt (the folder holding <seq>/seqinfo.ini)", 2)
    from ..eval.half_split import half_split_range
    from ..io import read_seqinfo

    info_path = gt / name / "seqinfo.ini"
    if not info_path.is_file():
        raise CommandError(f"{info_path}: missing (needed for the frame range of {name})")
    info = read_seqinfo(info_path)
    first, last = half_split_range(info.seq_length, SPLITS[split])  # type: ignore[arg-type]
    return first, last, split != "all"


def _gt_name(gt: Path | None, stem: str) -> str:
    """Return the gt folder name of a detection file (MOT17 detector suffixes match)."""
    if gt is None or (gt / stem).is_dir():
        return stem
    for suffix in ("-SDP", "-DPM", "-FRCNN"):
        if stem.endswith(suffix):
            base = stem[: -len(suffix)]
            for alt in ("-FRCNN", "-SDP", "-DPM"):
                if (gt / (base + alt)).is_dir():
                    return base + alt
    return stem


def _with_sequence_frame_rate(config: Any, gt: Path | None, name: str) -> Any:
    if gt is None or not (gt / name / "seqinfo.ini").is_file():
        raise CommandError(f"--scale-buffer-with-frame-rate needs {name}/seqinfo.ini under --gt")
    from ..io import read_seqinfo

    rate = float(read_seqinfo(gt / name / "seqinfo.ini").frame_rate)
    if hasattr(config, "scale_max_age_with_frame_rate"):
        return dataclasses.replace(config, frame_rate=rate, scale_max_age_with_frame_rate=True)
    return dataclasses.replace(config, frame_rate=rate)


def run_bdd100k(args: argparse.Namespace, config: Any) -> int:
    """Track every video of a BDD100K (Scalabel) detection file, write Scalabel tracks."""
    from ..io import BDD100K_TRACKING_CLASSES, read_bdd100k, write_bdd100k
    from ..io.bdd100k import BDD100K_CLASS_IDS
    from ..runner import track_frames

    if args.detections.is_dir():
        raise CommandError("--format bdd100k takes one JSON file of detections", 2)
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
    if args.output.parent and not args.output.parent.exists():
        args.output.parent.mkdir(parents=True)
    write_bdd100k(args.output, out)
    say(f"{len(out)} video(s) tracked -> {args.output}", quiet=args.quiet)
    if args.json:
        emit_json(summary)
    return 0


def run(args: argparse.Namespace) -> int:
    """Execute ``utrack track``."""
    try:
        config = tracker_config(
            args.tracker,
            dataset=args.dataset,
            released=args.released,
            variant=args.variant,
            overrides=args.set,
        )
    except UtrackError as exc:
        raise CommandError(str(exc), 2) from None
    src: Path = args.detections
    if not src.exists():
        raise CommandError(f"{src}: no such file or folder")
    if args.format == "bdd100k":
        if args.workers not in (None, 1) or args.ray is not None:
            raise CommandError(
                "--workers and --ray run a folder of MOT detection files; "
                "--format bdd100k tracks its one JSON file in this process",
                2,
            )
        return run_bdd100k(args, config)
    if src.is_dir():
        jobs = sorted(src.glob("*.txt"))
        if not jobs:
            raise CommandError(f"{src}: no <seq>.txt detection files")
        out_dir: Path = args.output
        if out_dir.exists() and not out_dir.is_dir():
            raise CommandError(f"{out_dir}: must be a folder when --detections is a folder")
        out_dir.mkdir(parents=True, exist_ok=True)
        targets = [(j, out_dir / f"{_gt_name(args.gt, j.stem)}.txt") for j in jobs]
    else:
        if args.output.is_dir():
            raise CommandError(f"{args.output}: is a folder; give a file name for one sequence")
        if args.output.parent and not args.output.parent.exists():
            args.output.parent.mkdir(parents=True, exist_ok=True)
        targets = [(src, args.output)]
    summary: dict[str, Any] = {
        "tracker": args.tracker,
        "config": config_to_dict(config),
        "sequences": {},
    }
    try:
        parallel = parallel_config(args)
    except ValueError as exc:
        raise CommandError(str(exc), 2) from None
    bar = Progress(len(targets), "tracking", quiet=args.quiet or len(targets) == 1)
    tasks: list[Task] = []
    for det_path, out_path in targets:
        name = out_path.stem
        if out_path.exists() and not args.overwrite and src.is_dir():
            summary["sequences"][name] = {"skipped": "result exists (use --overwrite)"}
            bar.step()
            continue
        first, last, renumber = _frame_range(args.gt, _gt_name(args.gt, det_path.stem), args.split)
        cfg = config
        if args.scale_buffer_with_frame_rate:
            cfg = _with_sequence_frame_rate(config, args.gt, name)
        options = {
            "first_frame": first,
            "last_frame": last,
            "renumber": renumber,
            "min_box_area": args.min_box_area,
        }
        tasks.append(Task(name, (cfg, det_path, out_path), options))
        summary["sequences"][name] = {
            "detections": os.fspath(det_path),
            "output": os.fspath(out_path),
            "frame_range": [first, last],
            "renumbered": renumber,
        }

    def finished(done: TaskResult) -> None:
        entry = summary["sequences"][done.name]
        if done.ok:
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
