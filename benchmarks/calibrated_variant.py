"""The calibrated UncertaintyTrack variant: how its settings were chosen, and whether they transfer.

  python benchmarks/calibrated_variant.py [--data ../shared/data] [--output DIR] [--part all]

Parts (``--part``):

``mot17``
    MOT17 half-val with leave-one-sequence-out covariances (the covariance model of a
    sequence is fitted on the val halves of the other six, as benchmarks/mot17_table1.py):
    the baselines, the paper presets (with the tau2-on-births fix), the calibrated
    presets, the candidate components each on its own, the grid from which
    ``birth_max_uncertainty`` was chosen, and the OC-SORT Kalman filter options. This is
    the only data the calibrated defaults were chosen on.
``stats``
    On the same MOT17 covariances (and the matched detections they are fitted on): how many high-score detections fail the paper's tau1
    and tau2 (paper rule), how many of those are true positives (IoU >= 0.5 with a
    pedestrian of the val-half ground truth), and the detector's area variance ``R_ss`` in
    OC-SORT's ``[cx, cy, s, r]`` against SORT's fixed ``R_ss = 10`` px^4; and how much of
    a detection's box error is new from one frame to the next (lag-1 statistics of the
    errors of the same person in consecutive frames).
``switches``
    On the same MOT17 covariances: the anatomy of the identity switches of ByteTrack and
    OC-SORT, baseline and calibrated. Per frame, ground-truth pedestrians (class 1,
    conf 1) are matched to the output boxes at IoU >= 0.5, keeping last frame's pairs
    where they still overlap (CLEAR MOT's rule, without TrackEval's distractor
    preprocessing, so the totals differ from TrackEval's by a few); a switch is sorted by
    whether the person went unmatched before it (an occlusion or a miss), whether the
    new id was born within the last 5 frames, and whether the old id is still output.
``mot15``
    MOT15 train (11 sequences, SORT's Faster R-CNN detections), covariance model fitted on
    all of MOT17 (both halves, every sequence): a transfer across datasets and detectors.
    Nothing is chosen here.
``mot15-indomain``
    The same MOT15 detections with covariances fitted *in domain*, as a user would fit them
    for their own detector (``utrack calibrate fit`` by cross-validation): each sequence's
    model is fitted on the other ten MOT15 sequences (all frames, their own ground truth)
    and applied to it. Nothing is chosen here either.

For the calibrated presets against their baselines (MOT17 and both MOT15 parts), a paired bootstrap
over sequences (:func:`utrack_core.eval.paired_bootstrap`, 10000 resamples, seed 0) gives
95 % intervals of the differences and the share of resamples in which the preset wins.

Every row is scored with TrackEval (MOT17: ``MotChallenge2DBox`` half-val rules; MOT15: its
MOT15 rules), minimum box area 100 px on MOT17 (the reference evaluators' value), none on
MOT15. Results are printed and saved as JSON/CSV under ``--output``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_csv, save_json, table

from utrack_core.calibration import (
    MatchedDetections,
    apply_model,
    collect_matches,
    find_sequences,
    fit_model,
    split_frames,
)
from utrack_core.config import UncertaintyConfig
from utrack_core.eval import slice_mot_file, write_half_split_gt
from utrack_core.io import read_seqinfo
from utrack_core.presets import baseline, uncertaintytrack

COLUMNS = ["HOTA", "IDF1", "MOTA", "FP", "FN", "IDs"]
SEED = 0


def _rows() -> list[tuple[str, str, Any]]:
    """(group, label, config) of every MOT17 row."""
    R = dataclasses.replace
    U = UncertaintyConfig
    rows: list[tuple[str, str, Any]] = []
    for tr in ("bytetrack", "ocsort"):
        b = baseline(tr)  # type: ignore[call-overload]
        rows += [
            (tr, "baseline", b),
            (tr, "paper preset", uncertaintytrack(tr)),  # type: ignore[call-overload]
            (tr, "calibrated preset", uncertaintytrack(tr, variant="calibrated")),  # type: ignore[call-overload]
        ]
        kf = "jacobian" if tr == "bytetrack" else "fixed"
        relax: dict[str, Any] = {
            "relaxation": True, "greedy_matching": True, "relaxation_detections": "high"
        }
        rows += [
            (tr, "KF covariance (jacobian)", R(b, uncertainty=U(measurement_noise="jacobian"))),
            (tr, "KF scaled fixed R", R(b, uncertainty=U(measurement_noise="scaled"))),
            (tr, f"KF {kf} + relaxation (high)", R(b, uncertainty=U(measurement_noise=kf, **relax))),
            (tr, f"KF {kf} + relaxation (high, age <= 10)",
             R(b, uncertainty=U(measurement_noise=kf, relaxation_max_age=10, **relax))),
            (tr, f"KF {kf} + relaxation (high, prediction)",
             R(b, uncertainty=U(measurement_noise=kf, relaxation_track_box="prediction", **relax))),
        ]
        for gate in (1.25, 1.5, 1.75, 2.0, 2.5):
            rows.append((tr, f"KF {kf} + birth gate {gate}",
                         R(b, uncertainty=U(measurement_noise=kf, birth_max_uncertainty=gate))))
    b = baseline("bytetrack")
    o = baseline("ocsort")
    rows += [
        ("ocsort", "KF in [cx, cy, a, h] (xyah), ByteTrack's fixed R",
         R(o, uncertainty=U(ocsort_motion_noise="xyah"))),
        ("ocsort", "KF xyah + jacobian",
         R(o, uncertainty=U(measurement_noise="jacobian", ocsort_motion_noise="xyah"))),
        ("ocsort", "KF xyah + jacobian + birth gate 1.5",
         R(o, uncertainty=U(measurement_noise="jacobian", ocsort_motion_noise="xyah",
                            birth_max_uncertainty=1.5))),
    ]
    # The detector R scaled to the share of the error that is new in each frame (the
    # lag-1 statistics of --part stats: 0.13 on MOT17), and two rounder values.
    for scale in (0.5, 0.25, 0.13):
        rows.append(("ocsort", f"KF xyah + jacobian x{scale}",
                     R(o, uncertainty=U(measurement_noise="jacobian", ocsort_motion_noise="xyah",
                                        measurement_noise_scale=scale))))
    rows.append(("ocsort", "KF xyah + jacobian x0.13 + birth gate 1.5",
                 R(o, uncertainty=U(measurement_noise="jacobian", ocsort_motion_noise="xyah",
                                    measurement_noise_scale=0.13, birth_max_uncertainty=1.5))))
    for scale in (0.5, 0.13):
        rows.append(("bytetrack", f"KF jacobian x{scale}",
                     R(b, uncertainty=U(measurement_noise="jacobian",
                                        measurement_noise_scale=scale))))
    return rows


def _significance(recs: list[dict[str, Any]], part: str) -> list[dict[str, Any]]:
    """Paired sequence bootstrap of each calibrated preset against its baseline."""
    from utrack_core.eval import (
        ClassResult,
        EvaluationResult,
        TrackingScores,
        paired_bootstrap,
    )

    def result(rec: dict[str, Any]) -> EvaluationResult:
        seqs = {n: TrackingScores(**s) for n, s in rec["sequences"].items()}
        comb = TrackingScores(**rec["combined"])
        return EvaluationResult(
            benchmark="MOT15" if part.startswith("mot15") else "MOT17", classes=("pedestrian",),
            combined=comb, sequences=seqs,
            per_class={"pedestrian": ClassResult(combined=comb, sequences=seqs)},
            averaged_classes=("pedestrian",),
        )

    out = []
    print(f"\n{part}: calibrated preset vs baseline, paired bootstrap over sequences "
          f"(10000 resamples, seed {SEED}, 95 % intervals)")
    for tr in ("bytetrack", "ocsort"):
        by = {r["label"]: r for r in recs if r["group"] == tr}
        diff = paired_bootstrap(result(by["calibrated preset"]), result(by["baseline"]),
                                metrics=("HOTA", "IDF1", "MOTA", "IDs"), seed=SEED)
        for name, d in diff.items():
            print(f"  {tr:9s} {d.describe()}")
            out.append({"tracker": tr, "metric": name, "difference": d.difference,
                        "ci_low": d.ci_low, "ci_high": d.ci_high,
                        "prob_better": d.prob_better, "sequences_better": d.sequences_better,
                        "sequences_worse": d.sequences_worse,
                        "per_sequence": dict(d.per_sequence)})
    return out


def _track_and_score(job: tuple[Any, ...]) -> dict[str, Any]:
    """Track and score one row: ``(group, label, cfg, dets, gt, names, min_area, bench[,
    make])``; `make(cfg)` builds each sequence's tracker (default ``build_tracker``)."""
    from utrack_core.eval import evaluate_mot_challenge
    from utrack_core.io.runner import build_tracker, track_file

    group, label, cfg, dets, gt, names, min_area, bench, *more = job
    make = more[0] if more else build_tracker
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for seq in names:
            n = read_seqinfo(gt / seq / "seqinfo.ini").seq_length
            track_file(make(cfg), dets / f"{seq}.txt", out / f"{seq}.txt",
                       first_frame=1, last_frame=n, min_box_area=min_area)
        ev = evaluate_mot_challenge(gt, out, sequences=names, benchmark=bench)  # type: ignore[arg-type]
    c = ev.combined
    rec = {"group": group, "label": label, **{k: getattr(c, k) for k in COLUMNS},
           "combined": c.to_dict(),
           "sequences": {n: s.to_dict() for n, s in ev.sequences.items()}}
    print(f"  {group:9s} {label:42s} " + " ".join(
        f"{k} {rec[k]:.2f}" if isinstance(rec[k], float) else f"{k} {rec[k]}" for k in COLUMNS
    ), flush=True)
    return rec


def _run(jobs: list[Any], workers: int) -> list[dict[str, Any]]:
    if workers <= 1:
        return [_track_and_score(j) for j in jobs]
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(_track_and_score, jobs))


def _mot17_data(data: Path, tmp: Path) -> tuple[Path, Path, list[str]]:
    """Val-half ground truth and leave-one-sequence-out covariance detections."""
    sources = find_sequences(data / "MOT17" / "detections" / "yolox_x_ablation",
                             data / "MOT17" / "train")
    names = [s.name for s in sources]
    second = {s.name: collect_matches(s, split_frames(s.gt_dir, "second_half")) for s in sources}
    gt = tmp / "gt_val_half"
    write_half_split_gt(data / "MOT17" / "train", gt, split="second_half", sequences=names)

    dets = _leave_one_out_covariances(sources, second, tmp / "dets17",
                                      lambda s: second_half_detections(s, tmp))
    return dets, gt, names


def second_half_detections(source: Any, folder: Path) -> Path:
    """The second half of `source`'s detection file, frames renumbered, written into `folder`."""
    raw = folder / f"{source.name}.raw.txt"
    slice_mot_file(source.detections, raw, num_frames=read_seqinfo(
        source.gt_dir / "seqinfo.ini").seq_length, split="second_half")
    return raw


def covariances_per_sequence(
    sources: list[Any], dets: Path, detections_of: Any, fit_of: Any
) -> Path:
    """Write each sequence's detections (``detections_of(source)``) into `dets` with
    covariances from a model fitted on ``fit_of(source)`` (MatchedDetections)."""
    dets.mkdir()
    for s in sources:
        fit = fit_of(s)
        model = fit_model(fit.features, fit.errors, fit.boxes)
        info = read_seqinfo(s.gt_dir / "seqinfo.ini")
        apply_model(model, detections_of(s), dets / f"{s.name}.txt",
                    (float(info.im_width), float(info.im_height)), min_score=0.1)
    return dets


def _leave_one_out_covariances(
    sources: list[Any], matched: dict[str, Any], dets: Path, detections_of: Any
) -> Path:
    """:func:`covariances_per_sequence` with each model fitted on the `matched` detections
    of every *other* sequence."""
    return covariances_per_sequence(sources, dets, detections_of, lambda s: (
        MatchedDetections.concatenate([m for n, m in matched.items() if n != s.name])))


def _filter_stats(dets: Path, gt: Path, names: list[str]) -> dict[str, float]:
    """Ellipse-filter failures of high-score detections and the area variance R_ss."""
    import numpy as np

    from utrack_core.boxes import box_iou
    from utrack_core.ellipse import ellipse_filter
    from utrack_core.io import read_detections, read_mot_ground_truth
    from utrack_core.kalman import SORTMotionModel, detection_measurement_noise

    tau1, tau2 = uncertaintytrack("bytetrack").uncertainty.tau1, 0.3
    n = fail1 = fail2 = tp2 = 0
    r_ss = []
    for seq in names:
        truth = dict(read_mot_ground_truth(gt / seq / "gt" / "gt.txt"))
        for frame, d in read_detections(dets / f"{seq}.txt"):
            high = d.scores > 0.6
            if not high.any() or d.covariances is None:
                continue
            boxes, covs = d.boxes[high], d.covariances[high]
            n += len(boxes)
            fail1 += int((~ellipse_filter(boxes, covs, tau1)).sum())
            f2 = ~ellipse_filter(boxes, covs, tau2)
            fail2 += int(f2.sum())
            a = truth.get(frame)
            if a is not None and f2.any():
                ped = (a.labels == 1) & (a.scores > 0)
                if ped.any():
                    tp2 += int((box_iou(boxes[f2], a.boxes[ped]).max(axis=1) >= 0.5).sum())
            R = detection_measurement_noise(boxes, covs, fmt="cxcysr")
            r_ss.append(R[:, 2, 2])
    rss = np.concatenate(r_ss)
    sort_rss = SORTMotionModel().measurement_noise_diag[2]
    out = {
        "high_score_detections": n,
        "fail_tau1_pct": 100.0 * fail1 / n,
        "fail_tau2_pct": 100.0 * fail2 / n,
        "true_positive_pct_of_tau2_failures": 100.0 * tp2 / max(fail2, 1),
        "median_R_ss_px4": float(np.median(rss)),
        "median_R_ss_over_SORT": float(np.median(rss) / sort_rss),
    }
    for k, v in out.items():
        print(f"  {k}: {v:.4g}" if isinstance(v, float) else f"  {k}: {v}")
    return out


def _switch_anatomy(cfg: Any, dets: Path, gt: Path, names: list[str]) -> dict[str, int]:
    """Identity switches by kind (see the module notes), summed over `names`."""
    from utrack_core.io.runner import build_tracker, track_file

    with tempfile.TemporaryDirectory() as tmp:
        for seq in names:
            n = read_seqinfo(gt / seq / "seqinfo.ini").seq_length
            track_file(build_tracker(cfg), dets / f"{seq}.txt", Path(tmp) / f"{seq}.txt",
                       first_frame=1, last_frame=n, min_box_area=100.0)
        return switch_kinds(Path(tmp), gt, names)


def switch_kinds(results: Path, gt: Path, names: list[str]) -> dict[str, int]:
    """Identity switches by kind of the tracker outputs ``results/<seq>.txt`` (module notes)."""
    from collections import Counter

    import numpy as np

    from utrack_core.boxes import box_iou
    from utrack_core.io import read_mot_ground_truth
    from utrack_core.matching import linear_sum_assignment_numpy

    kinds: Counter[str] = Counter()
    for seq in names:
        n = read_seqinfo(gt / seq / "seqinfo.ini").seq_length
        rows = np.loadtxt(results / f"{seq}.txt", delimiter=",", ndmin=2)
        frames = rows[:, 0].astype(int)
        first_seen: dict[int, int] = {}
        for f, i in zip(frames, rows[:, 1].astype(int), strict=True):
            first_seen.setdefault(i, f)
        truth = dict(read_mot_ground_truth(gt / seq / "gt" / "gt.txt"))
        last_id: dict[int, int] = {}
        last_frame: dict[int, int] = {}
        prev: dict[int, int] = {}
        for f in range(1, n + 1):
            a, sel = truth.get(f), frames == f
            if a is None or not sel.any():
                prev = {}
                continue
            ped = (a.labels == 1) & (a.scores > 0)
            gids, gboxes = a.ids[ped], a.boxes[ped]
            tids = rows[sel, 1].astype(int)
            tb = rows[sel, 2:6].copy()
            tb[:, 2:] += tb[:, :2]
            if not len(gids):
                prev = {}
                continue
            iou = box_iou(gboxes, tb)
            cost = 1.0 - iou
            for g_i, gid in enumerate(gids):  # CLEAR: keep last frame's pair if valid
                j = np.flatnonzero(tids == prev.get(int(gid), -1))
                if len(j) and iou[g_i, j[0]] >= 0.5:
                    cost[g_i, j[0]] = -1.0
            r, c = linear_sum_assignment_numpy(cost)
            cur = {int(gids[i]): int(tids[j]) for i, j in zip(r, c, strict=True)
                   if iou[i, j] >= 0.5}
            for gid, tid in cur.items():
                if gid in last_id and last_id[gid] != tid:
                    kind = ("after the person went unmatched" if f - last_frame[gid] > 1
                            else "while continuously matched")
                    kind += (", to an id born <= 5 frames ago" if f - first_seen[tid] <= 5
                             else ", to an older id")
                    kind += (", old id still output" if last_id[gid] in tids
                             else ", old id not output")
                    kinds[kind] += 1
                last_id[gid], last_frame[gid] = tid, f
            prev = cur
    return dict(kinds)


def _temporal_share(data: Path) -> dict[str, float]:
    """How much of the detectors' box error is new in each frame (MOT17 val halves).

    Matched detections (``collect_matches``) of consecutive frames are paired through their
    ground-truth boxes (IoU > 0.8: the same person); for the normalised corner errors
    ``e = (gt - det) / (w, h, w, h)``, the lag-1 correlation and the share of the variance
    that changes from one frame to the next, ``var(e_t+1 - e_t) / 2 / var(e)`` (1 for white
    noise, 0 for a constant bias), pooled over sequences and corners.
    """
    import numpy as np

    from utrack_core.boxes import box_iou

    sources = find_sequences(data / "MOT17" / "detections" / "yolox_x_ablation",
                             data / "MOT17" / "train")
    firsts, seconds = [], []
    for s in sources:
        m = collect_matches(s, split_frames(s.gt_dir, "second_half"))
        g = m.gt_boxes
        size = np.stack([g[:, 2] - g[:, 0], g[:, 3] - g[:, 1]] * 2, axis=1)  # (w, h, w, h)
        err = m.errors / size
        rows_of = {int(f): np.flatnonzero(m.frames == f) for f in np.unique(m.frames)}
        for f, a in rows_of.items():
            b = rows_of.get(f + 1)
            if b is None:
                continue
            iou = box_iou(g[a], g[b])
            j = iou.argmax(axis=1)
            same = iou[np.arange(len(a)), j] > 0.8
            firsts.append(err[a[same]])
            seconds.append(err[b[j[same]]])
    e1, e2 = np.concatenate(firsts), np.concatenate(seconds)
    both = np.concatenate([e1, e2])
    out = {
        "pairs": float(len(e1)),
        "lag1_correlation": float(np.mean([np.corrcoef(e1[:, k], e2[:, k])[0, 1]
                                           for k in range(4)])),
        "new_share_of_variance": float(np.mean(np.var(e2 - e1, axis=0) / 2
                                               / np.var(both, axis=0))),
    }
    for k, v in out.items():
        print(f"  {k}: {v:.4g}")
    return out


def model_fitted_on(sources: list[Any], halves: tuple[str, ...]) -> Any:
    """A covariance model fitted on the given halves of every sequence of `sources`."""
    fit = MatchedDetections.concatenate([
        collect_matches(s, split_frames(s.gt_dir, half)) for s in sources for half in halves
    ])
    return fit_model(fit.features, fit.errors, fit.boxes)


def mot17_model(data: Path) -> Any:
    """The covariance model fitted on both halves of every MOT17 train sequence."""
    return model_fitted_on(find_sequences(data / "MOT17" / "detections" / "yolox_x_ablation",
                                          data / "MOT17" / "train"), ("first_half", "second_half"))


def _mot15_data(data: Path, tmp: Path) -> tuple[Path, Path, list[str]]:
    """MOT15 SORT-FRCNN detections with a covariance model fitted on all of MOT17."""
    model = mot17_model(data)
    gt = data / "MOT15" / "train"
    names = sorted(p.name for p in gt.iterdir() if (p / "seqinfo.ini").is_file())
    dets = tmp / "dets15"
    dets.mkdir()
    for seq in names:
        info = read_seqinfo(gt / seq / "seqinfo.ini")
        apply_model(model, data / "MOT15" / "detections" / "sort_frcnn" / seq / "det.txt",
                    dets / f"{seq}.txt", (float(info.im_width), float(info.im_height)),
                    min_score=0.1)
    return dets, gt, names


def _mot15_indomain_data(data: Path, tmp: Path) -> tuple[Path, Path, list[str]]:
    """MOT15 SORT-FRCNN detections, each sequence's covariance model fitted on the other ten."""
    gt = data / "MOT15" / "train"
    sources = find_sequences(data / "MOT15" / "detections" / "sort_frcnn", gt)
    names = [s.name for s in sources]
    matched = {s.name: collect_matches(s, split_frames(s.gt_dir, "all")) for s in sources}
    dets = _leave_one_out_covariances(sources, matched, tmp / "dets15_indomain",
                                      lambda s: s.detections)
    return dets, gt, names


def _mot15_jobs(dets: Path, gt: Path, names: list[str]) -> list[tuple[Any, ...]]:
    """Baseline, paper and calibrated preset of both trackers on a MOT15 detection set."""
    jobs: list[tuple[Any, ...]] = []
    for tr in ("bytetrack", "ocsort"):
        jobs += [
            (tr, "baseline", baseline(tr), dets, gt, names, 0.0, "MOT15"),
            (tr, "paper preset", uncertaintytrack(tr), dets, gt, names, 0.0, "MOT15"),
            (tr, "calibrated preset", uncertaintytrack(tr, variant="calibrated"),
             dets, gt, names, 0.0, "MOT15"),
        ]
    return jobs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, default=Path("benchmarks/results/calibrated_variant"))
    p.add_argument("--part",
                   choices=["all", "mot17", "stats", "switches", "mot15", "mot15-indomain"],
                   default="all")
    p.add_argument("--workers", type=int, default=2, help="rows scored in parallel")
    args = p.parse_args(argv)
    for need in (args.data / "MOT17" / "train", args.data / "MOT15" / "train"):
        if not need.is_dir():
            print(f"needs {need} (the team's shared data)", file=sys.stderr)
            return 1
    start = time.perf_counter()
    env = environment()
    print_environment(env)
    print(f"# command: python benchmarks/calibrated_variant.py --part {args.part}; seed {SEED} "
          "(the bootstrap's generator; nothing else is random); data " + str(args.data))
    results: dict[str, list[dict[str, Any]]] = {}
    significance: dict[str, list[dict[str, Any]]] = {}
    switches: dict[str, dict[str, int]] = {}
    stats: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        if args.part in ("all", "mot17", "stats", "switches"):
            dets, gt, names = _mot17_data(args.data, tmp)
        if args.part in ("all", "stats"):
            print("\nMOT17 val halves, paper ellipse rule, high-score detections (> 0.6)")
            stats = _filter_stats(dets, gt, names)
            print("\nMOT17 val halves: how much of the box error is new in each frame")
            stats.update(_temporal_share(args.data))
        if args.part in ("all", "switches"):
            print("\nMOT17 half-val identity switches by kind (CLEAR matching, no distractor "
                  "preprocessing)")
            for tr in ("bytetrack", "ocsort"):
                for lab, cfg in (("baseline", baseline(tr)),  # type: ignore[call-overload]
                                 ("calibrated", uncertaintytrack(tr, variant="calibrated"))):  # type: ignore[call-overload]
                    kinds = _switch_anatomy(cfg, dets, gt, names)
                    switches[f"{tr} {lab}"] = kinds
                    print(f"  {tr} {lab}: {sum(kinds.values())} switches")
                    for kind, count in sorted(kinds.items(), key=lambda kv: -kv[1]):
                        print(f"    {count:4d}  {kind}")
        if args.part in ("all", "mot17"):
            print(f"\nMOT17 half-val, leave-one-sequence-out covariances ({len(names)} sequences)")
            jobs = [(g, lab, cfg, dets, gt, names, 100.0, "MOT17") for g, lab, cfg in _rows()]
            results["mot17"] = _run(jobs, args.workers)
        if args.part in ("all", "mot15"):
            dets, gt, names = _mot15_data(args.data, tmp)
            print(f"\nMOT15 train, covariance model fitted on MOT17 ({len(names)} sequences)")
            results["mot15"] = _run(_mot15_jobs(dets, gt, names), args.workers)
        if args.part in ("all", "mot15-indomain"):
            dets, gt, names = _mot15_indomain_data(args.data, tmp)
            print(f"\nMOT15 train, leave-one-sequence-out covariance models fitted on MOT15 "
                  f"({len(names)} sequences)")
            results["mot15-indomain"] = _run(_mot15_jobs(dets, gt, names), args.workers)
    for part, recs in results.items():
        significance[part] = _significance(recs, part)
    for part, recs in results.items():
        rows = [[r["group"], r["label"], *[r[k] for k in COLUMNS]] for r in recs]
        print(f"\n{part}")
        print(table(["tracker", "row", *COLUMNS], rows))
        save_csv(args.output / f"{part}.csv", ["tracker", "row", *COLUMNS], rows)
    save_json(args.output / "results.json",
              {"environment": env, "results": results, "filter_stats": stats,
               "significance": significance, "switches": switches,
               "seconds": time.perf_counter() - start})
    print(f"total {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
