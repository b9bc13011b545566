"""Covariances that calibrate themselves (issue #29 part 2): NIS before and after, and tracking.

  python benchmarks/self_calibration.py [--data ../shared/data] [--output DIR] [--part all]

The calibrated ByteTrack (``variant="calibrated"``: the covariance Kalman filter) with the
detector's R as given (``covariance_scale="fixed"``) and with the scale estimated online
from the tracker's own innovations (``"online"``, :mod:`utrack_core.consistency`), for both
estimator statistics, on three detection sets built as benchmarks/calibrated_variant.py
builds them:

``mot17``   MOT17 half-val, leave-one-sequence-out covariances (in domain).
``mot15``   MOT15 train, SORT's Faster R-CNN detections, the covariance model fitted on all
            of MOT17: another detector (the transfer in which MOTA fell).
``mot15-indomain``  the same MOT15 detections, each sequence's model fitted on the other
            ten (labels): what the online scale should approach without labels.
``pets09``  PETS09-S2L1 second half (gt frames 399-795) with a probabilistic detector's own
            covariances (``--pets-detections``: the ``pets09-person`` file that
            benchmarks/pets09_pipeline.py writes), renumbered from 1.

``--part nis``: per set, the NIS ``z^T S^-1 z`` (``S = H P H^T + R``, chi2(4): median
3.357, mean 4) and ``z^T R^-1 z`` of the confident matches (score > 0.6, IoU >= 0.5 with
the prediction) the estimator sees, and the scale each sequence ends with.
``--part track``: HOTA / IDF1 / MOTA / FP / FN / IDs (TrackEval, rules as
calibrated_variant.py). Nothing is random (no seed is used).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_json, table
from calibrated_variant import (
    _mot15_data,
    _mot15_indomain_data,
    _mot17_data,
    _run,
)

from utrack_core import consistency
from utrack_core.consistency import OnlineNoiseScale, SelfCalibrationConfig, nis
from utrack_core.io import read_detections, read_seqinfo, write_detections
from utrack_core.io.runner import build_tracker
from utrack_core.presets import uncertaintytrack

COLUMNS = ["HOTA", "IDF1", "MOTA", "FP", "FN", "IDs"]


class _Recorder(OnlineNoiseScale):
    """The estimator, recording what it sees; `frozen`: observe without changing R."""

    def __init__(self, config: SelfCalibrationConfig | None, frozen: bool) -> None:
        super().__init__(config)
        self.frozen = frozen
        self.nis_s: list[Any] = []
        self.nis_r: list[Any] = []

    def observe(self, z: Any, prior: Any, R: Any) -> float:
        s = self.scale
        self.nis_s.append(nis(z, prior + s * R))
        self.nis_r.append(nis(z, s * R))
        return s if self.frozen else super().observe(z, prior, R)


def _configs() -> list[tuple[str, Any, SelfCalibrationConfig | None]]:
    cal = uncertaintytrack("bytetrack", variant="calibrated")
    online = dataclasses.replace(cal, uncertainty=dataclasses.replace(
        cal.uncertainty, covariance_scale="online"))
    return [
        ("fixed (as given)", online, None),
        ("online, innovation NIS", online, SelfCalibrationConfig()),
        ("online, measurement NIS", online, SelfCalibrationConfig(statistic="measurement")),
    ]


def _nis_part(dets: Path, gt: Path, names: list[str], min_area: float) -> list[dict[str, Any]]:
    out = []
    for label, cfg, sc in _configs():
        s_all, r_all, finals = [], [], {}
        for seq in names:
            tracker = build_tracker(cfg)
            rec = _Recorder(sc, frozen=sc is None)
            tracker._selfcal = rec  # the benchmark's probe (private on purpose)
            n = read_seqinfo(gt / seq / "seqinfo.ini").seq_length
            for _, d in read_detections(dets / f"{seq}.txt", frames=range(1, n + 1)):
                tracker.update(d)
            s_all += rec.nis_s
            r_all += rec.nis_r
            finals[seq] = rec.scale
        s, r = np.concatenate(s_all), np.concatenate(r_all)
        row = {"row": label, "matches": len(s), "NIS median": float(np.median(s)),
               "NIS mean": float(s.mean()), "share NIS < 3.357": float((s < 3.357).mean()),
               "zRz median": float(np.median(r)),
               "final scale (geo. mean)": float(np.exp(np.mean(np.log(list(finals.values()))))),
               "final scales": finals}
        print("  " + " ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                              for k, v in row.items() if k != "final scales"), flush=True)
        out.append(row)
    return out


def _pets09_data(dets_file: Path, tmp: Path) -> tuple[Path, Path, list[str]]:
    """PETS09-S2L1 second-half gt and `dets_file` (frames 399..795), both from frame 1."""
    from pets09_pipeline import SEQ, build_gt

    gt = tmp / "gt_pets09"
    first, _, _ = build_gt(gt)
    dets = tmp / "dets_pets09"
    dets.mkdir()
    write_detections(dets / f"{SEQ}.txt", [(f - first + 1, d)
                                            for f, d in read_detections(dets_file)])
    return dets, gt, [SEQ]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/self_calibration"))
    p.add_argument("--part", choices=["all", "nis", "track"], default="all")
    p.add_argument("--sets", default="mot17,mot15,mot15-indomain")
    p.add_argument("--workers", type=int, default=1, help="rows scored in parallel")
    p.add_argument("--pets-detections", type=Path, default=None,
                   help="the pets09-person detection file of frames 399-795 (set pets09)")
    args = p.parse_args(argv)
    for need in (args.data / "MOT17" / "train", args.data / "MOT15" / "train"):
        if not need.is_dir():
            print(f"needs {need} (the team's shared data)", file=sys.stderr)
            return 1
    if "pets09" in args.sets.split(",") and args.pets_detections is None:
        print("--sets pets09 needs --pets-detections FILE (benchmarks/pets09_pipeline.py "
              "writes it)", file=sys.stderr)
        return 2
    start = time.perf_counter()
    env = environment()
    print_environment(env)
    print(f"# command: python benchmarks/self_calibration.py --part {args.part} --sets "
          f"{args.sets}; no randomness; data {args.data}; "
          f"CHI2_4DOF_MEDIAN {consistency.CHI2_4DOF_MEDIAN}")
    makers = {"mot17": (_mot17_data, 100.0, "MOT17"), "mot15": (_mot15_data, 0.0, "MOT15"),
              "mot15-indomain": (_mot15_indomain_data, 0.0, "MOT15"),
              "pets09": (lambda _data, tmp: _pets09_data(args.pets_detections, tmp), 0.0,
                         "MOT15")}
    res: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp_s:
        for name in args.sets.split(","):
            make, min_area, bench = makers[name]
            dets, gt, names = make(args.data, Path(tmp_s))
            if args.part in ("all", "nis"):
                print(f"\n{name}: NIS of the confident matches, calibrated ByteTrack")
                res[f"{name} nis"] = _nis_part(dets, gt, names, min_area)
            if args.part in ("all", "track"):
                print(f"\n{name}: tracking")
                jobs = [("bytetrack", lab, cfg if sc is None else _with(cfg, sc), dets, gt,
                         names, min_area, bench) for lab, cfg, sc in _configs()]
                jobs[0] = ("bytetrack", "fixed (as given)",
                           uncertaintytrack("bytetrack", variant="calibrated"), dets, gt, names,
                           min_area, bench)
                recs = _run(jobs, args.workers)
                res[f"{name} track"] = recs
                print(table(["row", *COLUMNS], [[r["label"], *[r[k] for k in COLUMNS]]
                                                for r in recs]))
    save_json(args.output / "results.json", {"environment": env, "results": res,
                                             "seconds": time.perf_counter() - start})
    print(f"total {time.perf_counter() - start:.0f} s")
    return 0


def _with(cfg: Any, sc: SelfCalibrationConfig) -> Any:
    """`cfg` whose online estimator uses `sc` (the statistic is not an UncertaintyConfig field)."""
    return dataclasses.replace(cfg, uncertainty=dataclasses.replace(
        cfg.uncertainty, covariance_scale="online" if sc.statistic == "innovation"
        else "online_measurement"))


if __name__ == "__main__":
    raise SystemExit(main())
