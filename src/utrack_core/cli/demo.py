"""``utrack demo``: the bundled sample end to end, baseline vs UncertaintyTrack."""

from __future__ import annotations

import argparse
import tempfile
from importlib import resources
from pathlib import Path
from typing import Any

from ._common import CommandError, emit_json, say
from .conventions import prepare_output_dir, prepare_output_file

SAMPLE = "MOT17-09-FRCNN"
COLUMNS = ("MOTA", "IDF1", "HOTA", "FP", "FN", "IDs")
#: (base tracker, its UncertaintyTrack rows as (label, tracker name, variant)).
GROUPS = (
    ("bytetrack", (("ut-bytetrack", "ut-bytetrack", "paper"),
                   ("ut-bytetrack cal.", "ut-bytetrack", "calibrated"))),
    ("ocsort", (("ut-ocsort", "ut-ocsort", "paper"),
                ("ut-ocsort cal.", "ut-ocsort", "calibrated"))),
)


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "demo",
        help="run the bundled sample: ByteTrack/OC-SORT vs UncertaintyTrack",
        description="Track the bundled MOT17-09 val half (YOLOX-X detections with learned "
        "covariances) with ByteTrack, OC-SORT and their UncertaintyTrack variants, score "
        "them with TrackEval and print the comparison. No download, no extra data.",
    )
    p.add_argument(
        "--output",
        type=Path,
        help="keep the result files in this folder (default: a temporary folder, removed "
        "at the end)",
    )
    p.add_argument(
        "--overwrite", action="store_true", help="replace result files already in --output"
    )
    p.add_argument("--quiet", action="store_true", help="only the table")
    p.add_argument("--json", action="store_true", help="print the scores as JSON (no table)")
    p.set_defaults(func=run)


def sample_dir() -> Path:
    """Folder of the bundled sample sequence."""
    return Path(str(resources.files("utrack_core") / "data" / "sample" / SAMPLE))


def _runs() -> list[tuple[str, str, str]]:
    """(label, tracker name, variant) of every row, bases first."""
    runs = [(base, base, "paper") for base, _ in GROUPS]
    return runs + [row for _, rows in GROUPS for row in rows]


def _folder(label: str) -> str:
    """Return the result folder of a row under --output."""
    return label.replace(" ", "-").rstrip(".")


def run(args: argparse.Namespace) -> int:
    """Execute ``utrack demo``."""
    if args.output is not None:
        prepare_output_dir(args.output, why="the demo writes <tracker>/<seq>.txt files")
        for label, _, _ in _runs():
            prepare_output_file(
                args.output / _folder(label) / f"{SAMPLE}.txt",
                overwrite=args.overwrite,
                option="--output",
            )
        return _run(args, args.output)
    with tempfile.TemporaryDirectory(prefix="utrack-demo-") as tmp:
        return _run(args, Path(tmp))


def _run(args: argparse.Namespace, out_root: Path) -> int:
    from ..calibration import apply_to_detections, load_model
    from ..io import iter_frames, read_detections, read_seqinfo, write_mot_results
    from ..io.runner import build_tracker, track_frames, tracker_config

    src = sample_dir()
    if not (src / "det.txt").is_file():
        raise CommandError(f"the bundled sample is missing from {src}; reinstall utrack-core")
    info = read_seqinfo(src / "seqinfo.ini")
    model = load_model(src / "covariance_model.json")
    size = (float(info.im_width), float(info.im_height))
    frames = [
        (f, apply_to_detections(model, d, size))
        for f, d in iter_frames(read_detections(src / "det.txt"), 1, info.seq_length)
    ]
    n_dets = sum(len(d) for _, d in frames)
    say(
        f"sample: {SAMPLE} val half, {len(frames)} frames, {n_dets} detections with learned "
        "covariances (model fitted on the other six MOT17 sequences)",
        quiet=args.quiet,
    )
    say(
        "the covariance model is fitted per detector and per domain; for yours: utrack calibrate "
        "fit --detections DIR --gt DIR --output model.json (docs/calibration.md)",
        quiet=args.quiet,
    )
    results: dict[str, Any] = {}
    for label, name, variant in _runs():
        tracker = build_tracker(tracker_config(name, variant=variant))  # type: ignore[arg-type]
        res_dir = out_root / _folder(label)
        res_dir.mkdir(parents=True, exist_ok=True)
        write_mot_results(res_dir / f"{SAMPLE}.txt", track_frames(tracker, frames))
        results[label] = {"results": str(res_dir)}
    try:
        from ..eval import evaluate_mot_challenge
    except ImportError as exc:  # pragma: no cover - eval is NumPy-only at import
        raise CommandError(str(exc)) from None
    gt_root = src.parent
    scores: dict[str, dict[str, float]] = {}
    for name in results:
        try:
            ev = evaluate_mot_challenge(gt_root, results[name]["results"], sequences=[SAMPLE])
        except ImportError:
            kept = f" (results are in {out_root})" if args.output is not None else ""
            raise CommandError(
                f"scoring needs TrackEval: pip install 'utrack-core[eval]'{kept}"
            ) from None
        c = ev.combined
        scores[name] = {k: getattr(c, k) for k in COLUMNS}
    lines = [f"{'tracker':18s}" + "".join(f"{k:>9s}" for k in COLUMNS) + f"{'IDs %':>9s}"]
    for base, rows in GROUPS:
        for name in (base, *(label for label, _, _ in rows)):
            s = scores[name]
            row = f"{name:18s}" + "".join(
                f"{s[k]:9.2f}" if k in ("MOTA", "IDF1", "HOTA") else f"{int(s[k]):9d}"
                for k in COLUMNS
            )
            if name != base:
                b = scores[base]["IDs"]
                rel = 100.0 * (s["IDs"] - b) / b if b else float("nan")
                row += f"{rel:+8.1f}%"
            lines.append(row)
    if not args.json:
        print("\n".join(lines), flush=True)
    if args.output is not None:
        say(f"results: {out_root}", quiet=args.quiet)
    say(
        "ut-* use the paper's MOT17 settings unchanged; with these calibrated covariances its "
        "ellipse thresholds drop true detections. 'cal.' rows: --variant calibrated, "
        "UncertaintyTrack for calibrated covariances (see docs/results_mot17.md).",
        quiet=args.quiet,
    )
    if args.json:
        folder = str(out_root) if args.output is not None else None
        emit_json({"sample": SAMPLE, "scores": scores, "results": folder})
    return 0
