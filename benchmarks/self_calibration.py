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
``mot17-mot15model``  MOT17 half-val with a model fitted on all of MOT15 train: another
            detector's model, too cautious for YOLOX-X (session 19; benchmarks/birth_gate.py
            builds it).

``--part nis``: per set, the NIS ``z^T S^-1 z`` (``S = H P H^T + R``, chi2(4): median
3.357, mean 4) and ``z^T R^-1 z`` of the confident matches (score > 0.6, IoU >= 0.5 with
the prediction) the estimator sees, and the scale each sequence ends with.
``--part track``: HOTA / IDF1 / MOTA / FP / FN / IDs (TrackEval, rules as
calibrated_variant.py).
``--part unlabelled``: the offline fit of ``utrack calibrate fit --unlabelled``
(:func:`utrack_core.calibration.unlabelled.fit_unlabelled_scale`, both statistics) on each
set's detections, against the scale the labelled fit implies (1 for the LOO and in-domain
models; for MOT15 with the MOT17 model, the geometric-mean ratio ``(det R_in / det R_17)^(1/4)``
of the in-domain to the MOT17 covariances over the confident detections), and tracking with
the covariances times the unlabelled ``c`` (what ``calibrate apply`` gives with the rescaled
model: the scaled model's covariances are the model's times ``c``).
``--part nees``: NEES ``e^T P^-1 e`` (:func:`utrack_core.consistency.nees`) of the tracks
updated in a frame (posterior xyxy box and covariance) against the ground-truth box they match
(IoU >= 0.5, Hungarian; MOT17 pedestrians, MOT15 non-ignored rows), chi2(4), for the
covariances as given, both online scales, the guarded one (the calibrated ByteTrack preset
since session 19; also a ``--part track`` row) and the unlabelled scale.
``--part scale``: a covariance model of the wrong scale, isolated from one of the wrong shape:
every covariance of a set times k in ``SCALES`` (powers of two, so the products are exact),
tracked by the calibrated ByteTrack with the R as given, with ``"online_measurement"``
(scale-equivariant from its first confident matches, so its rows barely move with k)
and with ``"guarded"`` (that estimate used only to shrink R), and by the calibrated OC-SORT
(whose birth gate compares relative spreads, so its rows must not move at all), beside both
baselines (which ignore covariances); then the NEES of each calibrated ByteTrack row (as
``--part nees``: is the posterior consistent again?).
Parts combine with commas (``--part unlabelled,nees``). Nothing is random (no seed is used).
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
from birth_gate import _mot17_mot15_model
from calibrated_variant import (
    _mot15_data,
    _mot15_indomain_data,
    _mot17_data,
    _run,
)

from utrack_core import consistency
from utrack_core.boxes import box_iou
from utrack_core.calibration.unlabelled import fit_unlabelled_scale
from utrack_core.consistency import OnlineNoiseScale, SelfCalibrationConfig, nees, nis
from utrack_core.errors import UtrackError
from utrack_core.io import (
    iter_frames,
    read_detections,
    read_mot_ground_truth,
    read_seqinfo,
    write_detections,
)
from utrack_core.io.runner import build_tracker
from utrack_core.matching import linear_sum_assignment_numpy
from utrack_core.presets import baseline, uncertaintytrack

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
    cal = _as_given()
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
    p.add_argument("--part", default="all",
                   help="comma list of nis, track, unlabelled, nees, scale (all: every part)")
    p.add_argument("--sets", default="mot17,mot15,mot15-indomain")
    p.add_argument("--workers", type=int, default=1, help="rows scored in parallel")
    p.add_argument("--pets-detections", type=Path, default=None,
                   help="the pets09-person detection file of frames 399-795 (set pets09)")
    args = p.parse_args(argv)
    parts = set(args.part.split(","))
    if parts - {"all", *PARTS}:
        p.error(f"--part: unknown {sorted(parts - {'all', *PARTS})}; choose from {PARTS}")
    if "all" in parts:
        parts = set(PARTS)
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
                         "MOT15"),
              "mot17-mot15model": (lambda data, tmp: _mot17_mot15_model(tmp / "m1715", data),
                                   100.0, "MOT17")}
    res: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp_s:
        for name in args.sets.split(","):
            make, min_area, bench = makers[name]
            dets, gt, names = make(args.data, Path(tmp_s))
            if "nis" in parts:
                print(f"\n{name}: NIS of the confident matches, calibrated ByteTrack")
                res[f"{name} nis"] = _nis_part(dets, gt, names, min_area)
            if "track" in parts:
                print(f"\n{name}: tracking")
                jobs = [("bytetrack", lab, cfg if sc is None else _with(cfg, sc), dets, gt,
                         names, min_area, bench) for lab, cfg, sc in _configs()]
                jobs[0] = ("bytetrack", "fixed (as given)", _as_given(), dets, gt, names,
                           min_area, bench)
                jobs.append(("bytetrack", "guarded (the preset since session 19)",
                             _mode(_as_given(), "guarded"), dets, gt, names, min_area, bench))
                recs = _run(jobs, args.workers)
                res[f"{name} track"] = recs
                print(table(["row", *COLUMNS], [[r["label"], *[r[k] for k in COLUMNS]]
                                                for r in recs]))
            if "scale" in parts:
                print(f"\n{name}: the covariances times k")
                res[f"{name} scale"] = _scale_part(dets, gt, names, min_area, bench,
                                                   Path(tmp_s) / f"{name}_k", args.workers)
            if parts & {"unlabelled", "nees"}:
                seqs = _load(dets, gt, names)
                fits = _unlabelled_fits(seqs)
                res[f"{name} unlabelled"] = fits
                if name == "mot15":  # the labelled reference: MOT15's own (in-domain) models
                    (Path(tmp_s) / "ref").mkdir()
                    ind, _, _ = _mot15_indomain_data(args.data, Path(tmp_s) / "ref")
                    fits["labelled scale"] = _labelled_ratio(dets, ind, names)
                    print(f"  labelled (in-domain / MOT17 model) scale {fits['labelled scale']:.3f}")
                    print("  the same fit on the in-domain covariances:")
                    ind_seqs = _load(ind, gt, names)
                    fits["in-domain"] = _unlabelled_fits(ind_seqs)
                c = fits["measurement"]["scale"]
            if "unlabelled" in parts:
                scaled = _scaled_copy(dets, names, c, Path(tmp_s) / f"{name}_scaled")
                cal = _as_given()
                jobs = [("bytetrack", "fixed (as given)", cal, dets, gt, names, min_area, bench),
                        ("bytetrack", f"unlabelled c = {c:.3g}", cal, scaled, gt, names,
                         min_area, bench)]
                if name == "mot15":
                    jobs.append(("bytetrack", "in-domain labelled models", cal, ind, gt, names,
                                 min_area, bench))
                recs = _run(jobs, args.workers)
                res[f"{name} unlabelled track"] = recs
                print(table(["row", *COLUMNS], [[r["label"], *[r[k] for k in COLUMNS]]
                                                for r in recs]))
            if "nees" in parts:
                print(f"\n{name}: NEES of the matched track states")
                res[f"{name} nees"] = _nees_part(seqs, gt, names, c, ind_seqs if (
                    name == "mot15") else None)  # fmt: skip
    save_json(args.output / "results.json", {"environment": env, "results": res,
                                             "seconds": time.perf_counter() - start})
    print(f"total {time.perf_counter() - start:.0f} s")
    return 0


PARTS = ("nis", "track", "unlabelled", "nees", "scale")

#: Factors on every covariance in ``--part scale`` (powers of two: exact in floating point).
SCALES = (1 / 16, 1 / 4, 1.0, 4.0, 16.0)


def _scale_part(dets: Path, gt: Path, names: list[str], min_area: float, bench: str,
                tmp: Path, workers: int) -> list[dict[str, Any]]:
    """Both baselines once, then per k the calibrated rows on the covariances times k."""
    cal = _as_given()
    rows: list[tuple[str, Any, Any]] = [("ByteTrack baseline", baseline("bytetrack"), None),
                                        ("OC-SORT baseline", baseline("ocsort"), None)]
    for k in SCALES:
        rows += [("calibrated ByteTrack, R as given", cal, k),
                 ("calibrated ByteTrack, online_measurement",
                  _with(cal, SelfCalibrationConfig(statistic="measurement")), k),
                 ("calibrated ByteTrack, guarded (the preset since session 19)",
                  _mode(cal, "guarded"), k),
                 ("calibrated OC-SORT", uncertaintytrack("ocsort", variant="calibrated"), k)]
    folders = {k: dets if k == 1.0 else _scaled_copy(dets, names, k, tmp / f"{k:g}")
               for k in SCALES}
    jobs = [("-" if k is None else f"{k:g}", label, cfg, dets if k is None else folders[k],
             gt, names, min_area, bench) for label, cfg, k in rows]
    recs = _run(jobs, workers)
    print(table(["k", "row", *COLUMNS], [[r["group"], r["label"], *[r[c] for c in COLUMNS]]
                                         for r in recs]))
    print("  NEES of the calibrated ByteTrack's updated tracks (chi2(4): median 3.357)")
    seqs = _load(dets, gt, names)
    for rec, (label, cfg, k) in zip(recs, rows, strict=True):
        if k is not None and label.startswith("calibrated ByteTrack"):
            print(f"  k {k:g}:", end="")
            rec["nees"] = _nees_row(label, cfg, k, seqs, gt, names)
    return recs


def _load(dets: Path, gt: Path, names: list[str]) -> list[list[tuple[int, Any]]]:
    """Every sequence's frames 1..seqLength (empty ones included), as the fit reads them."""
    return [list(iter_frames(read_detections(dets / f"{seq}.txt"), 1,
                             read_seqinfo(gt / seq / "seqinfo.ini").seq_length,
                             with_covariances=True)) for seq in names]


def _unlabelled_fits(seqs: list[Any]) -> dict[str, Any]:
    """`fit_unlabelled_scale` with both statistics (a statistic at its bound is recorded)."""
    cal = _as_given()
    out: dict[str, Any] = {}
    for stat in ("measurement", "innovation"):
        t = time.perf_counter()
        try:
            fit = fit_unlabelled_scale(cal, seqs, selfcal=SelfCalibrationConfig(statistic=stat))
            out[stat] = fit.to_dict()
        except UtrackError as exc:
            out[stat] = {"error": str(exc), "scale": None}
        print(f"  unlabelled, {stat}: {out[stat]} ({time.perf_counter() - t:.0f} s)", flush=True)
    return out


def _labelled_ratio(dets: Path, reference: Path, names: list[str]) -> float:
    """Geometric mean of ``(det R_ref / det R)^(1/4)`` over the detections scoring > 0.6."""
    logs = []
    for seq in names:
        ref = dict(read_detections(reference / f"{seq}.txt"))
        for f, d in read_detections(dets / f"{seq}.txt"):
            keep = d.scores > 0.6
            a, b = d.covariances[keep], ref[f].covariances[keep]
            logs.append((np.linalg.slogdet(b)[1] - np.linalg.slogdet(a)[1]) / 4)
    return float(np.exp(np.mean(np.concatenate(logs))))


def _scaled_copy(dets: Path, names: list[str], c: float, out: Path) -> Path:
    """`dets` with every covariance times `c` (as the rescaled model gives them)."""
    out.mkdir(parents=True)
    for seq in names:
        write_detections(out / f"{seq}.txt", [(f, d.with_covariances(d.covariances * c))
                                               for f, d in read_detections(dets / f"{seq}.txt")],
                         covariances=True)
    return out


def _nees_part(seqs: list[Any], gt: Path, names: list[str], c: float,
               reference: list[Any] | None) -> list[dict[str, Any]]:
    """NEES of the updated tracks against their IoU >= 0.5 ground truth, per R scale."""
    cal = _as_given()
    rows = [("fixed (as given)", cal, 1.0, seqs),
            ("online, innovation NIS", _configs()[1][1], 1.0, seqs),
            ("online, measurement NIS", _with(cal, SelfCalibrationConfig(
                statistic="measurement")), 1.0, seqs),
            ("guarded (the preset since session 19)", _mode(cal, "guarded"), 1.0, seqs),
            (f"unlabelled c = {c:.3g}", cal, c, seqs)]
    if reference is not None:
        rows.append(("in-domain labelled models", cal, 1.0, reference))
    return [_nees_row(label, cfg, scale, sequences, gt, names)
            for label, cfg, scale, sequences in rows]


def _nees_row(label: str, cfg: Any, scale: float, sequences: list[Any], gt: Path,
              names: list[str]) -> dict[str, Any]:
    """NEES of `cfg`'s updated tracks on `sequences` with every covariance times `scale`."""
    values = []
    for frames, seq in zip(sequences, names, strict=True):
        truth = dict(read_mot_ground_truth(gt / seq / "gt" / "gt.txt"))
        tracker = build_tracker(cfg)
        for f, d in frames:
            tracks = tracker.update(d if scale == 1.0 or d.covariances is None
                                    else d.with_covariances(d.covariances * scale))
            values.append(_frame_nees(tracks, truth.get(f)))
    e = np.concatenate(values)
    row = {"row": label, "pairs": len(e), "NEES median": float(np.median(e)),
           "NEES mean": float(e.mean()), "share NEES < 3.357": float((e < 3.357).mean())}
    print("  " + " ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                          for k, v in row.items()), flush=True)
    return row


def _frame_nees(tracks: Any, truth: Any) -> Any:
    """NEES of one frame's updated tracks matched to its targets at IoU >= 0.5."""
    upd = tracks.detection_index >= 0
    if truth is None or not upd.any():
        return np.zeros(0)
    target = (truth.scores > 0) & ((truth.labels == 1) | (truth.labels == -1))
    gboxes, boxes, covs = truth.boxes[target], tracks.boxes[upd], tracks.covariances[upd]
    if not len(gboxes):
        return np.zeros(0)
    iou = box_iou(boxes, gboxes)
    r, k = linear_sum_assignment_numpy(-iou)
    ok = iou[r, k] >= 0.5
    return nees(boxes[r[ok]], covs[r[ok]], gboxes[k[ok]])


def _with(cfg: Any, sc: SelfCalibrationConfig) -> Any:
    """`cfg` whose online estimator uses `sc` (the statistic is not an UncertaintyConfig field)."""
    return _mode(cfg, "online" if sc.statistic == "innovation" else "online_measurement")


def _as_given() -> Any:
    """The calibrated ByteTrack with the detector's R as given (``covariance_scale="fixed"``):
    the preset before session 19, which made ``"guarded"`` the preset."""
    return _mode(uncertaintytrack("bytetrack", variant="calibrated"), "fixed")


def _mode(cfg: Any, mode: str) -> Any:
    """`cfg` with ``uncertainty.covariance_scale = mode``."""
    return dataclasses.replace(cfg, uncertainty=dataclasses.replace(
        cfg.uncertainty, covariance_scale=mode))


if __name__ == "__main__":
    raise SystemExit(main())
