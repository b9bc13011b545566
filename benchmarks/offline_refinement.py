"""Offline refinement (``utrack track --offline``): each step, both trackers, baselines and
calibrated variants, with and without refinement.

  python benchmarks/offline_refinement.py [--data ../shared/data] [--output DIR]
      [--part mot17|mot15|all] [--cache DIR]

``mot17``
    MOT17 half-val (val halves of the 7 train sequences) with leave-one-sequence-out
    covariances, as ``benchmarks/calibrated_variant.py --part mot17`` builds them; TrackEval
    ``MotChallenge2DBox`` half-val rules; output filter: minimum box area 100 px (the
    reference evaluators'), applied after refinement.
``mot15``
    MOT15 train (11 sequences, SORT's Faster R-CNN detections) with covariances from a model
    fitted on all of MOT17; MOT15 rules, no area filter. Nothing is chosen here.

Every refinement setting is ``RefineConfig()``'s default (docs/offline.md says where each
comes from); nothing is tuned on these data. The tracker runs once per sequence; each row
then refines the same finished tracks. Deterministic (no randomness; seed not used).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_json, table
from calibrated_variant import _mot15_data, _mot17_data

from utrack_core.eval import evaluate_mot_challenge
from utrack_core.io import iter_frames, read_detections, read_seqinfo, write_mot_results
from utrack_core.presets import baseline, uncertaintytrack
from utrack_core.refine import RefineConfig, TrackResults, refine_tracks
from utrack_core.runner import build_tracker, track_frames

COLUMNS = ["HOTA", "IDF1", "MOTA", "FP", "FN", "IDs"]
STEP_ROWS: list[tuple[str, tuple[str, ...]]] = [
    ("no --offline", ()),
    ("stitch", ("stitch",)),
    ("interpolate", ("interpolate",)),
    ("smooth (--offline)", ("smooth",)),
    ("stitch,interpolate", ("stitch", "interpolate")),
    ("stitch,smooth", ("stitch", "smooth")),
]


def _trackers() -> list[tuple[str, Any]]:
    return [
        ("bytetrack", baseline("bytetrack")),
        ("ut-bytetrack calibrated", uncertaintytrack("bytetrack", variant="calibrated")),
        ("ocsort", baseline("ocsort")),
        ("ut-ocsort calibrated", uncertaintytrack("ocsort", variant="calibrated")),
    ]


def _finished(cfg: Any, dets: Path, n: int) -> TrackResults:
    pairs = iter_frames(read_detections(dets, frames=range(1, n + 1)), 1, n)
    return TrackResults.from_frames(track_frames(build_tracker(cfg), pairs))


def _area_filter(r: TrackResults, min_area: float) -> TrackResults:
    if min_area <= 0:
        return r
    wh = r.boxes[:, 2:] - r.boxes[:, :2]
    return r.take(wh[:, 0] * wh[:, 1] > min_area)


def run_part(dets: Path, gt: Path, names: list[str], bench: str, min_area: float,
             config: RefineConfig) -> list[dict[str, Any]]:
    recs = []
    for label, cfg in _trackers():
        finished = {s: _finished(cfg, dets / f"{s}.txt",
                                 read_seqinfo(gt / s / "seqinfo.ini").seq_length) for s in names}
        for row, steps in STEP_ROWS:
            with tempfile.TemporaryDirectory() as tmp:
                for s, r in finished.items():
                    out = refine_tracks(r, steps=steps, config=config) if steps else r
                    write_mot_results(Path(tmp) / f"{s}.txt",
                                      _area_filter(out, min_area).to_frames())
                ev = evaluate_mot_challenge(gt, tmp, sequences=names, benchmark=bench)  # type: ignore[arg-type]
            c = ev.combined
            rec = {"tracker": label, "steps": row, **{k: getattr(c, k) for k in COLUMNS}}
            recs.append(rec)
            print(f"  {label:24s} {row:32s} " + " ".join(
                f"{k} {rec[k]:.2f}" if isinstance(rec[k], float) else f"{k} {rec[k]}"
                for k in COLUMNS), flush=True)
    return recs


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, default=Path("benchmarks/logs/offline_refinement"))
    p.add_argument("--part", choices=["all", "mot17", "mot15"], default="mot17")
    args = p.parse_args()
    env = environment()
    print_environment(env)
    print("command: python " + " ".join(sys.argv))
    config = RefineConfig()
    print(f"config: {config}")
    results: dict[str, Any] = {"environment": env, "command": sys.argv, "config": repr(config)}
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        if args.part in ("all", "mot17"):
            print("\nMOT17 half-val, leave-one-sequence-out covariances, min box area 100")
            dets, gt, names = _mot17_data(args.data, tmp)
            results["mot17"] = run_part(dets, gt, names, "MOT17", 100.0, config)
        if args.part in ("all", "mot15"):
            print("\nMOT15 train, covariances fitted on MOT17")
            dets, gt, names = _mot15_data(args.data, tmp)
            results["mot15"] = run_part(dets, gt, names, "MOT15", 0.0, config)
    for part in ("mot17", "mot15"):
        if part in results:
            print(f"\n{part}")
            print(table(["tracker", "steps", *COLUMNS],
                        [[r["tracker"], r["steps"], *(r[k] for k in COLUMNS)]
                         for r in results[part]]))
    args.output.mkdir(parents=True, exist_ok=True)
    save_json(args.output / f"{args.part}.json", results)


if __name__ == "__main__":
    main()
