"""The paper's pipeline end to end on real images: Prob-YOLOX -> UncertaintyTrack -> TrackEval.

Reproduce (from the repository root, data in ../shared or $UTRACK_SHARED_DIR; a few minutes
on 2 CPU cores):

    nice -n 10 .venv/bin/python benchmarks/pets09_pipeline.py
    nice -n 10 .venv/bin/python benchmarks/pets09_pipeline.py \
        --checkpoint benchmarks/results/train_pets09/baseline_person.pt   # untrained variance

1. ``probyolox detect --checkpoint pets09-person`` (the real command line, in-process) over
   the **second half** of PETS09-S2L1: ``vtest.avi`` positions 398..794 = MOT15 gt frames
   399..795 (``half_split_range(795, "second_half")``; the checkpoint was trained on the
   first half). Detections carry their 4x4 box covariances.
2. The same detection file goes to ByteTrack, UncertaintyTrack-ByteTrack, OC-SORT and
   UncertaintyTrack-OC-SORT (``utrack_core.io.runner.tracker_config``: the MOT17 presets of
   the paper, unchanged; no per-sequence tuning, no interpolation, no minimum box area),
   and to each UncertaintyTrack variant once more with its confidence-ellipse filter off
   (an ablation of that one extension).
3. Ground truth of the second half in TrackEval's layout, built in a temporary folder:
   the gt rows of frames 399..795 with their text unchanged except the frame, renumbered
   from 1 (``slice_mot_file``), and ``seqinfo.ini`` with ``seqLength=397``; the trackers'
   outputs are renumbered the same way (``track_file(first_frame=399, renumber=True)``).
4. ``utrack_core.eval.evaluate_mot_challenge(benchmark="MOT15")`` (TrackEval's MOT15 rules:
   no distractor preprocessing) and the Table I columns with the relative change of IDs
   against each base tracker.

Results (table, JSON, the detection file, tracker outputs) go to
``benchmarks/results/pets09_pipeline/<checkpoint name>/`` (git-ignored) and stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from _bench import SHARED, missing_shared

ROOT = Path(__file__).resolve().parents[1]
VIDEO = SHARED / "data" / "opencv-samples" / "vtest.avi"
SEQ_DIR = SHARED / "data" / "MOT15" / "train" / "PETS09-S2L1"
SEQ = "PETS09-S2L1"
#: (label, tracker name, overrides, base tracker for dIDs, UncertaintyTrack variant). The
#: "calibrated" rows are ``--variant calibrated`` (its MOT17-chosen defaults, unchanged).
#: The "no ellipse filter" rows are
#: an ablation of one extension (a single documented flag), not tuning: the other three
#: extensions (detector covariance in the Kalman filter, box relaxation, entropy-greedy
#: matching) stay on.
NO_FILTER = ("uncertainty.ellipse_filter=false",)
TRACKERS = (
    ("ByteTrack", "bytetrack", (), None, "paper"),
    ("UncertaintyTrack (ByteTrack)", "ut-bytetrack", (), "ByteTrack", "paper"),
    ("UncertaintyTrack (ByteTrack), no ellipse filter", "ut-bytetrack", NO_FILTER, "ByteTrack",
     "paper"),
    ("UncertaintyTrack calibrated (ByteTrack)", "ut-bytetrack", (), "ByteTrack", "calibrated"),
    ("OC-SORT", "ocsort", (), None, "paper"),
    ("UncertaintyTrack (OC-SORT)", "ut-ocsort", (), "OC-SORT", "paper"),
    ("UncertaintyTrack (OC-SORT), no ellipse filter", "ut-ocsort", NO_FILTER, "OC-SORT",
     "paper"),
    ("UncertaintyTrack calibrated (OC-SORT)", "ut-ocsort", (), "OC-SORT", "calibrated"),
)
COLUMNS = ("HOTA", "MOTA", "IDF1", "FP", "FN", "IDs")


def build_gt(folder: Path) -> tuple[int, int, int]:
    """Second-half gt of PETS09-S2L1 renumbered from 1; returns (first, last, length)."""
    from utrack_core.eval import half_split_range, sequence_length, slice_mot_file

    n = sequence_length(SEQ_DIR)
    first, last = half_split_range(n, "second_half")
    seq = folder / SEQ
    rows = slice_mot_file(SEQ_DIR / "gt" / "gt.txt", seq / "gt" / "gt.txt", num_frames=n,
                          split="second_half", renumber=True)  # fmt: skip
    lines = []
    for line in (SEQ_DIR / "seqinfo.ini").read_text(encoding="utf-8").splitlines():
        lines.append(f"seqLength={last - first + 1}" if line.startswith("seqLength=") else line)
    (seq / "seqinfo.ini").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"gt: frames {first}..{last} of {n} -> 1..{last - first + 1}, {rows} rows")
    return first, last, last - first + 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="pets09-person", help="checkpoint or bundled name")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--output-dir", type=Path, default=None)
    parser.add_argument("--reuse-detections", action="store_true")
    parser.add_argument(
        "--detections",
        type=Path,
        default=None,
        help="use this detection file of frames 399-795 (e.g. from the README's `probyolox "
        "detect ... --frames 399:795 --output pets09.dets`) instead of detecting",
    )
    args = parser.parse_args(argv)
    needed = [SEQ_DIR / "seqinfo.ini", SEQ_DIR / "gt" / "gt.txt"]
    problem = missing_shared(*needed, *([] if args.detections else [VIDEO]))
    if problem is not None:
        print(f"pets09_pipeline: error: {problem}", file=sys.stderr)
        return 2

    import torch

    from probyolox.cli import main as probyolox_main
    from utrack_core.eval import evaluate_mot_challenge, relative_change
    from utrack_core.io.runner import build_tracker, track_file, tracker_config

    torch.set_num_threads(args.threads)
    name = Path(args.checkpoint).stem
    out = args.output_dir or ROOT / "benchmarks" / "results" / "pets09_pipeline" / name
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="pets09_gt_") as tmp:
        gt_dir = Path(tmp)
        first, last, length = build_gt(gt_dir)
        dets = args.detections or out / f"{SEQ}_second_half.dets"
        command = [
            "detect", "--checkpoint", args.checkpoint, "--source", str(VIDEO),
            "--frames", f"{first}:{last}", "--output", str(dets), "--overwrite",
            "--threads", str(args.threads), "--device", "cpu", "--no-progress",
        ]  # fmt: skip
        t0 = time.perf_counter()
        if args.detections is not None:
            from utrack_core.io import summarize_detection_file

            span = summarize_detection_file(args.detections)
            lo, hi = span.first_frame, span.last_frame
            if lo is None or hi is None or lo < first or hi > last:
                print(f"{args.detections}: {span.describe()}, expected frames {first}-{last} "
                      f"(probyolox detect --frames {first}:{last})", file=sys.stderr)
                return 1
        elif not (args.reuse_detections and dets.exists()):
            print("probyolox " + " ".join(command))
            if probyolox_main(command) != 0:
                return 1
        detect_seconds = time.perf_counter() - t0
        results: dict[str, dict] = {}
        scores = {}
        for k, (label, tracker_name, overrides, _, variant) in enumerate(TRACKERS):
            res_dir = out / "trackers" / f"{k}_{tracker_name}"
            res_dir.mkdir(parents=True, exist_ok=True)
            tracker = build_tracker(
                tracker_config(tracker_name, variant=variant, overrides=overrides)  # type: ignore[arg-type]
            )
            summary = track_file(tracker, dets, res_dir / f"{SEQ}.txt", first_frame=first,
                                 last_frame=last, renumber=True)  # fmt: skip
            result = evaluate_mot_challenge(gt_dir, res_dir, benchmark="MOT15")
            scores[label] = result
            results[label] = {
                **{c: getattr(result.combined, c) for c in COLUMNS},
                "overrides": list(overrides),
                "frames": summary.frames,
                "track_seconds": summary.seconds,
            }
        for label, _, _, base, _ in TRACKERS:
            results[label]["dIDs_percent"] = (
                relative_change(scores[label], scores[base]) if base else None
            )
    lines = [
        f"PETS09-S2L1 second half (gt frames {first}..{last}, {length} frames), detections: "
        f"{args.checkpoint} ({detect_seconds:.0f} s to detect), TrackEval MOT15",
        "",
        "| tracker | HOTA | MOTA | IDF1 | FP | FN | IDs | dIDs |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for label, row in results.items():
        d = row["dIDs_percent"]
        lines.append(
            f"| {label} | {row['HOTA']:.2f} | {row['MOTA']:.2f} | {row['IDF1']:.2f} | "
            f"{row['FP']:.0f} | {row['FN']:.0f} | {row['IDs']:.0f} | "
            f"{'' if d is None else f'{d:+.1f} %'} |"
        )
    table = "\n".join(lines)
    print(table)
    (out / "table.md").write_text(table + "\n", encoding="utf-8")
    (out / "results.json").write_text(
        json.dumps({"checkpoint": args.checkpoint, "detect_seconds": detect_seconds,
                    "detect_command": ["probyolox", *command], "results": results}, indent=1)
        + "\n",
        encoding="utf-8",
    )  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
