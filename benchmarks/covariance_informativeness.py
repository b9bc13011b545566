"""How informative are the covariances? Does a box's predicted uncertainty rank its real error
beyond what its score already says?

For every detection matched to a ground-truth box (greedy one-to-one by IoU >= 0.5, score >=
0.1, :func:`utrack_core.calibration.collect_matches`), with predicted covariance ``S`` and box
size ``s = (w, h, w, h)``:

- predicted normalised sigma  ``sigma = sqrt(mean_j S_jj / s_j^2)`` (RMS corner std in box
  units);
- real normalised error       ``err = sqrt(mean_j (e_j / s_j)^2)``, ``e = gt - det`` (pixels);
- a *poor* box: IoU with its ground truth < 0.7 (``--poor-iou``).

Reported: AUROC of sigma for poor boxes next to the AUROC of ``1 - score``; the AUROC of each
within score bins (``--bins`` quantile bins of the set's scores; only pairs in the same bin
count, so it is what a value says beyond the score; ``1 - score`` there shows how much score
is left inside a bin); Spearman's rho of sigma with err and its partial rho given the score.
AUROC is rank-based with ties counted 1/2 (:mod:`utrack_core.eval.ranking`); no random draws.

Sets:
1. MOT17 half-val, learned model, leave one sequence out (as ``mot17_table1.py`` protocol
   (2)): fitted on the val halves of the other six sequences, evaluated on the held-out val
   half; also the constant-pixel-covariance baseline (its sigma is a function of size only).
   A size-proportional baseline would give every box the same sigma (AUROC 0.5 by
   construction), so it is not run.
2. PETS09-S2L1 second half (gt frames 399..795), Prob-YOLOX ``pets09-person``'s own
   covariances: ``probyolox detect --frames 399:795`` (the real command line, in-process) over
   ``vtest.avi``, unless ``--pets-detections`` gives a detection file already made.

  nice -n 10 python benchmarks/covariance_informativeness.py [--output DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _bench import SHARED, environment, print_environment, save_json, table

from utrack_core.calibration import (
    ConstantCovarianceModel,
    MatchedDetections,
    SequenceSource,
    collect_matches,
    find_sequences,
    fit_model,
    split_frames,
)
from utrack_core.cli.conventions import file_digest as sha256
from utrack_core.eval import auroc, partial_spearman, stratified_auroc
from utrack_core.eval.ranking import midranks
from utrack_core.io import read_detections

MIN_SCORE = 0.1
MATCH_IOU = 0.5
HEADER = ["set", "n", "poor %", "AUROC sigma", "AUROC 1-score", "in-bin sigma",
          "in-bin 1-score", "rho(sigma,err)", "partial rho | score"]  # fmt: skip


def paired_iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of row i of `a` with row i of `b` (xyxy, shapes (K, 4))."""
    w = np.clip(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0, None)
    h = np.clip(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0, None)
    inter = w * h
    area = lambda x: (x[:, 2] - x[:, 0]) * (x[:, 3] - x[:, 1])  # noqa: E731
    return inter / (area(a) + area(b) - inter)


def size_scale(boxes: np.ndarray) -> np.ndarray:
    w = np.maximum(boxes[:, 2] - boxes[:, 0], 1e-3)
    h = np.maximum(boxes[:, 3] - boxes[:, 1], 1e-3)
    return np.stack([w, h, w, h], axis=1)


def measures(m: MatchedDetections, covs: np.ndarray, *, bins: int, poor_iou: float) -> dict:
    """The informativeness measures of one set: matched detections and their (K, 4, 4) covs."""
    s = size_scale(m.boxes)
    sigma = np.sqrt(np.mean(np.diagonal(covs, axis1=1, axis2=2) / s**2, axis=1))
    err = np.sqrt(np.mean((m.errors / s) ** 2, axis=1))
    poor = paired_iou(m.boxes, m.gt_boxes) < poor_iou
    unsure = 1.0 - m.scores
    # quantile bins of the score (ties kept together by ranking first)
    strata = np.minimum((midranks(m.scores) - 1) * bins // max(len(m), 1), bins - 1).astype(int)
    rho = float(np.corrcoef(midranks(sigma), midranks(err))[0, 1]) if len(m) > 2 else np.nan
    return {
        "n": len(m),
        "poor_fraction": float(poor.mean()) if len(m) else float("nan"),
        "auroc_sigma": auroc(sigma, poor),
        "auroc_unsure": auroc(unsure, poor),
        "binned_auroc_sigma": stratified_auroc(sigma, poor, strata)[0],
        "binned_auroc_unsure": stratified_auroc(unsure, poor, strata)[0],
        "spearman_sigma_err": rho,
        "partial_spearman_given_score": partial_spearman(sigma, err, m.scores)
        if len(m) > 2
        else float("nan"),
    }


def row(name: str, r: dict) -> list:
    keys = ("auroc_sigma", "auroc_unsure", "binned_auroc_sigma", "binned_auroc_unsure",
            "spearman_sigma_err", "partial_spearman_given_score")  # fmt: skip
    return [name, r["n"], f"{100 * r['poor_fraction']:.1f}", *(f"{r[k]:.3f}" for k in keys)]


def mot17_loo(dets_dir: Path, gt_dir: Path, *, bins: int, poor_iou: float) -> tuple[list, dict]:
    sources = find_sequences(dets_dir, gt_dir)
    val = {
        s.name: collect_matches(
            s, split_frames(s.gt_dir, "second_half"), iou_threshold=MATCH_IOU, min_score=MIN_SCORE
        )
        for s in sources
    }
    names = list(val)
    rows, out = [], {}
    pooled: dict[str, list] = {"learned": [], "constant": []}
    for name in names:
        train = MatchedDetections.concatenate([val[n] for n in names if n != name])
        models = {
            "learned": fit_model(train.features, train.errors, train.boxes),
            "constant": ConstantCovarianceModel.fit(train.errors),
        }
        for kind, model in models.items():
            covs = model.covariance_from_features(val[name].features, val[name].boxes)
            pooled[kind].append(covs)
            r = measures(val[name], covs, bins=bins, poor_iou=poor_iou)
            out[f"{name} {kind}"] = r
            if kind == "learned":
                rows.append(row(f"MOT17 LOO {name[6:8]} learned", r))
    everything = MatchedDetections.concatenate([val[n] for n in names])
    for kind in ("learned", "constant"):
        r = measures(everything, np.concatenate(pooled[kind]), bins=bins, poor_iou=poor_iou)
        out[f"pooled {kind}"] = r
        rows.append(row(f"MOT17 LOO pooled, {kind}", r))
    return rows, out


def with_detector_covariances(m: MatchedDetections, path: Path) -> np.ndarray:
    """Covariances (K, 4, 4) of the matched boxes, looked up in the detection file."""
    frames = dict(read_detections(path, frames=set(m.frames.tolist())))
    covs = np.empty((len(m), 4, 4))
    for f in np.unique(m.frames):  # per frame, vectorised over its boxes
        d = frames[int(f)]
        if d.covariances is None:
            raise SystemExit(f"{path}: frame {f} has no covariances")
        rows = np.flatnonzero(m.frames == f)
        eq = (m.boxes[rows, None, :] == d.boxes[None, :, :]).all(axis=2)
        covs[rows] = d.covariances[eq.argmax(axis=1)]
    return covs


def pets09(args: argparse.Namespace, out_dir: Path) -> tuple[list, dict, dict]:
    from utrack_core.eval import half_split_range, sequence_length

    seq_dir = args.pets_gt
    n = sequence_length(seq_dir)
    first, last = half_split_range(n, "second_half")
    info: dict = {"gt": str(seq_dir / "gt" / "gt.txt"), "gt_frames": [first, last]}
    from probyolox.weights import bundled_checkpoint_path

    ckpt = bundled_checkpoint_path(args.checkpoint) or Path(args.checkpoint)
    info["checkpoint"] = args.checkpoint
    info["checkpoint_sha256"] = sha256(ckpt)
    print(f"# checkpoint {args.checkpoint}: {ckpt} sha256 {info['checkpoint_sha256']}")
    dets = args.pets_detections or out_dir / "PETS09-S2L1_second_half.dets"
    command = ["detect", "--checkpoint", args.checkpoint, "--source", str(args.video),
               "--frames", f"{first}:{last}", "--output", str(dets), "--overwrite",
               "--threads", str(args.threads), "--device", "cpu", "--no-progress"]  # fmt: skip
    info["detect_command"] = "probyolox " + " ".join(command)
    if args.pets_detections is None and not (args.reuse_detections and dets.exists()):
        from probyolox.cli import main as probyolox_main

        print("# " + info["detect_command"])
        if probyolox_main(command) != 0:
            raise SystemExit("probyolox detect failed")
    else:
        print(f"# detections given, not made here; the command that makes them: "
              f"{info['detect_command']}")  # fmt: skip
    info["detections"] = str(dets)
    info["detections_sha256"] = sha256(dets)
    covered = [f for f, _ in read_detections(dets) if first <= f <= last]
    info["detection_frames"] = [min(covered), max(covered), len(covered)] if covered else []
    print(f"# PETS09 detections {dets} sha256 {info['detections_sha256']}: "
          f"{len(covered)} frames with detections in {first}..{last} "
          f"({min(covered, default=0)}..{max(covered, default=0)}), gt {info['gt']}")  # fmt: skip
    src = SequenceSource(seq_dir.name, Path(dets), seq_dir)
    m = collect_matches(src, range(first, last + 1), iou_threshold=MATCH_IOU, min_score=MIN_SCORE)
    r = measures(m, with_detector_covariances(m, Path(dets)), bins=args.bins,
                 poor_iou=args.poor_iou)  # fmt: skip
    return [row(f"PETS09 {args.checkpoint}", r)], {"pets09": r}, info


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mot17-detections", type=Path,
                   default=SHARED / "data" / "MOT17" / "detections" / "yolox_x_ablation")
    p.add_argument("--mot17-gt", type=Path, default=SHARED / "data" / "MOT17" / "train")
    p.add_argument("--pets-gt", type=Path,
                   default=SHARED / "data" / "MOT15" / "train" / "PETS09-S2L1")
    p.add_argument("--video", type=Path,
                   default=SHARED / "data" / "opencv-samples" / "vtest.avi")
    p.add_argument("--pets-detections", type=Path, help="use this detection file (with "
                   "covariances, frames numbered as the gt) instead of running the detector")
    p.add_argument("--reuse-detections", action="store_true",
                   help="reuse OUTPUT/PETS09-S2L1_second_half.dets from an earlier run")
    p.add_argument("--checkpoint", default="pets09-person")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--skip-mot17", action="store_true")
    p.add_argument("--skip-pets", action="store_true")
    p.add_argument("--bins", type=int, default=10, help="score bins (quantiles of the set)")
    p.add_argument("--poor-iou", type=float, default=0.7)
    p.add_argument("--output", type=Path,
                   default=Path("benchmarks/results/covariance_informativeness"))  # fmt: skip
    args = p.parse_args(argv)
    start = time.perf_counter()
    env = environment()
    print_environment(env)
    print(f"# seed: none needed (no random draws); match IoU {MATCH_IOU}, min score {MIN_SCORE}, "
          f"poor box: IoU < {args.poor_iou}, {args.bins} score bins")  # fmt: skip
    args.output.mkdir(parents=True, exist_ok=True)
    rows: list = []
    results: dict = {}
    meta: dict = {"environment": env, "bins": args.bins, "poor_iou": args.poor_iou,
                  "match_iou": MATCH_IOU, "min_score": MIN_SCORE}  # fmt: skip
    if not args.skip_mot17:
        print(f"# MOT17: detections {args.mot17_detections}, gt {args.mot17_gt} (val halves)")
        r, res = mot17_loo(args.mot17_detections, args.mot17_gt, bins=args.bins,
                           poor_iou=args.poor_iou)  # fmt: skip
        rows += r
        results["mot17_loo"] = res
    if not args.skip_pets:
        r, res, info = pets09(args, args.output)
        rows += r
        results.update(res)
        meta["pets09"] = info
    print()
    print(table(HEADER, rows))
    meta["seconds"] = time.perf_counter() - start
    save_json(args.output / "informativeness.json", {"meta": meta, "results": results})
    print(f"total {meta['seconds']:.0f} s -> {args.output / 'informativeness.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
