"""Camera-motion compensation (issue #27) on MOT17 half-val: both trackers, +- CMC.

  python benchmarks/camera_motion.py [--data ../shared/data] [--output DIR] [--quick]

Data: the YOLOX-X ablation detections (``MOT17/detections/yolox_x_ablation``), the val
halves (frames ``n//2+2 ... n``, TrackEval ``MotChallenge2DBox``), minimum box area 100,
BoT-SORT's GMC files of the full sequences (``MOT17/gmc``). The calibrated UncertaintyTrack
rows use leave-one-sequence-out covariances (each sequence's covariance model fitted on the
val halves of the other six, as ``benchmarks/calibrated_variant.py``, whose data builder
this reuses). Seed 0 (nothing here is random). Nothing is tuned on these numbers: the CMC
rows use the library's defaults (exact warps; the command line's 1 px dead-band, chosen a
priori, see docs/camera_motion.md, with and without it).

The val halves are sliced into files whose frame 1 is the original frame ``n//2+2``; the
camera warps are sliced the same way (line ``f - 1`` of the full-sequence file enters
original frame ``f``), which is what ``utrack track --split second-half --camera-motion``
does for the full files. ``--quick``: the baselines only (no covariance fitting).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_json, table

from utrack_core.camera_motion import MIN_WARP_SHIFT_PX
from utrack_core.eval import evaluate_mot_challenge, write_half_split_gt
from utrack_core.eval.half_split import half_split_range, slice_mot_file
from utrack_core.io import read_seqinfo
from utrack_core.io.gmc import find_gmc_file, read_gmc, write_gmc
from utrack_core.io.runner import build_tracker, track_file
from utrack_core.presets import baseline, uncertaintytrack

COLUMNS = ["HOTA", "AssA", "DetA", "IDF1", "MOTA", "IDs"]
MODES = {  # label -> (camera motion source, dead-band px)
    "none": (None, 0.0),
    "GMC files (1 px dead-band, CLI default)": ("gmc", MIN_WARP_SHIFT_PX),
    "GMC files, exact (--camera-motion-min-shift 0)": ("gmc", 0.0),
    "innovations (no images)": ("innovations", 0.0),
}


def _sliced_gmc(gmc: Path, gt: Path, names: list[str], out: Path) -> Path:
    """Val-half GMC files: line k enters sliced frame k + 1 (original frame first + k)."""
    out.mkdir()
    for seq in names:
        n = read_seqinfo(gt / seq / "seqinfo.ini").seq_length
        first, _ = half_split_range(n, "second_half")
        warps = read_gmc(find_gmc_file(gmc, seq), frames=n)
        write_gmc(out / f"GMC-{seq}.txt", warps[first - 1:])
    return out


def _run_row(cfg: Any, dets: Path, gt_full: Path, gt_val: Path, names: list[str],
             gmc: Path, mode: tuple[str | None, float]) -> dict[str, Any]:
    source, min_shift = mode
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for seq in names:
            info = read_seqinfo(gt_full / seq / "seqinfo.ini")
            cam: Any = None
            if source == "innovations":
                cam = "innovations"
            elif source == "gmc":
                cam = gmc / f"GMC-{seq}.txt"
            track_file(build_tracker(cfg), dets / f"{seq}.txt", out / f"{seq}.txt",
                       first_frame=1, last_frame=len(read_gmc(gmc / f"GMC-{seq}.txt")),
                       min_box_area=100.0, camera_motion=cam, camera_motion_min_shift=min_shift,
                       image_size=(float(info.im_width), float(info.im_height)))
        ev = evaluate_mot_challenge(gt_val, out, sequences=names, benchmark="MOT17")
    c = ev.combined
    return {**{k: getattr(c, k) for k in COLUMNS},
            "sequences": {n: {k: getattr(s, k) for k in COLUMNS}
                          for n, s in ev.sequences.items()}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/camera_motion"))
    p.add_argument("--quick", action="store_true", help="baselines only")
    args = p.parse_args(argv)
    env = environment()
    print_environment(env)
    mot = args.data / "MOT17"
    raw = mot / "detections" / "yolox_x_ablation"
    names = sorted(p.name for p in (mot / "train").iterdir() if p.name.startswith("MOT17"))
    start = time.perf_counter()
    records = []
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        gt_val = tmp / "gt_val_half"
        write_half_split_gt(mot / "train", gt_val, split="second_half", sequences=names)
        gmc = _sliced_gmc(mot / "gmc", mot / "train", names, tmp / "gmc_val")
        plain = tmp / "dets_plain"
        plain.mkdir()
        for seq in names:
            n = read_seqinfo(mot / "train" / seq / "seqinfo.ini").seq_length
            det = raw / f"{seq.replace('-FRCNN', '-SDP')}.txt"
            slice_mot_file(det, plain / f"{seq}.txt", num_frames=n, split="second_half")
        trackers: list[tuple[str, Any, Path]] = [
            ("ByteTrack", baseline("bytetrack"), plain),
            ("OC-SORT", baseline("ocsort"), plain),
        ]
        if not args.quick:
            from calibrated_variant import _mot17_data

            loo, _, _ = _mot17_data(args.data, tmp / "loo")
            trackers += [
                ("UT-ByteTrack (calibrated)", uncertaintytrack("bytetrack", variant="calibrated"),
                 loo),
                ("UT-OC-SORT (calibrated)", uncertaintytrack("ocsort", variant="calibrated"), loo),
            ]
        for label, cfg, dets in trackers:
            for mode_label, mode in MODES.items():
                rec = {"tracker": label, "camera_motion": mode_label,
                       **_run_row(cfg, dets, mot / "train", gt_val, names, gmc, mode)}
                records.append(rec)
                print(f"  {label:28s} {mode_label:48s} " + " ".join(
                    f"{k} {rec[k]:.2f}" if isinstance(rec[k], float) else f"{k} {rec[k]}"
                    for k in COLUMNS), flush=True)
    header = ["tracker", "camera motion", *COLUMNS]
    rows = [[r["tracker"], r["camera_motion"], *[r[k] for k in COLUMNS]] for r in records]
    print(table(header, rows))
    args.output.mkdir(parents=True, exist_ok=True)
    save_json(args.output / "camera_motion.json",
              {"environment": env, "seconds": time.perf_counter() - start,
               "data": {"detections": str(raw), "gmc": str(mot / "gmc"), "split": "second_half",
                        "min_box_area": 100, "seed": 0},
               "rows": records})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
