"""The paper's sampled box covariances (eq. 1) against the closed form, on the same detections.

Reproduce (from the repository root, data in ../shared; about a minute on one thread):

    nice -n 10 .venv/bin/python benchmarks/covariance_mc_vs_closed.py --threads 1

For `--frames` video positions of PETS09-S2L1 (default 397:447, the first 50 frames of the
evaluation range of ``docs/training.md``) it runs the network once per frame and, on those
same head outputs:

1. **moments only**: the candidates (score >= 0.01) get their box mean and covariance from
   :func:`probyolox.boxdist.box_moments_closed_form` and from
   :func:`~probyolox.boxdist.box_moments_monte_carlo` with M = 1000 samples (eq. 1). Each
   is timed (median of `--repeats`); agreement is the relative Frobenius error
   ``||C_mc - C_cf|| / ||C_cf||`` per candidate and the mean difference in pixels. For
   reference: the sample covariance of M draws has a relative standard error of about
   ``sqrt(2 / M)`` = 4.5 % on a variance at M = 1000.
2. **whole post-processing** (``PostprocessConfig(covariance=...)``: moments, NMS, IFCI
   fusion, rescale), timed the same way; the final detections of both are matched by IoU
   and compared, and both are scored (NLL, 95 % corner coverage) against the MOT15 gt.

Results go to stdout and ``benchmarks/results/covariance_mc/results.json`` (git-ignored).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import environment, print_environment, save_json, table

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("UTRACK_SHARED_DIR", ROOT.parent / "shared"))
VIDEO = SHARED / "data" / "opencv-samples" / "vtest.avi"
GT = SHARED / "data" / "MOT15" / "train" / "PETS09-S2L1" / "gt" / "gt.txt"


def _timed(fn, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="pets09-person")
    parser.add_argument("--frames", default="397:447", help="START:STOP video positions")
    parser.add_argument("--num-samples", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--output-dir", type=Path, default=ROOT / "benchmarks" / "results" / "covariance_mc"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)

    from probyolox import Detector, PostprocessConfig
    from probyolox.adapter import to_detections
    from probyolox.boxdist import box_moments_closed_form, box_moments_monte_carlo
    from probyolox.letterbox import letterbox_batch
    from probyolox.postprocess import _class_scores, postprocess
    from probyolox.sources import open_source, parse_frame_range
    from utrack_core.eval import match_boxes_by_iou, probabilistic_quality
    from utrack_core.io import read_mot_ground_truth

    start, stop = parse_frame_range(args.frames)
    detector = Detector.from_checkpoint(args.checkpoint, device="cpu")
    base = detector.postprocess_config.to_dict()
    configs = {
        "closed_form": PostprocessConfig(**{**base, "covariance": "closed_form"}),
        "monte_carlo": PostprocessConfig(
            **{**base, "covariance": "monte_carlo", "num_samples": args.num_samples}
        ),
    }
    gt = dict(read_mot_ground_truth(GT, frames=set(range(start + 1, (stop or 0) + 1))))
    t_moments = {"closed_form": 0.0, "monte_carlo": 0.0}
    t_post = {"closed_form": 0.0, "monte_carlo": 0.0}
    rel_errors, mean_errors, n_candidates = [], [], 0
    final: dict[str, list] = {"closed_form": [], "monte_carlo": []}
    with open_source(VIDEO) as src, torch.inference_mode():
        for position, image in src.frames(start, stop):
            batch, geometries = letterbox_batch([image], detector.input_size)
            output = detector.model(batch)
            scores, _ = _class_scores(output, detector.postprocess_config.classes)
            idx = (scores[0] >= base["score_threshold"]).nonzero(as_tuple=True)[0]
            reg = output.reg[0, idx].double()
            logvar = output.logvar[0, idx].double()
            grids = output.grids[idx].double()
            strides = output.strides[idx].double()
            inputs = (reg, logvar, grids, strides)

            def closed(inputs=inputs):
                return box_moments_closed_form(*inputs)

            def mc(inputs=inputs):
                gen = torch.Generator().manual_seed(0)
                return box_moments_monte_carlo(
                    *inputs, num_samples=args.num_samples, generator=gen
                )

            t_cf, (m_cf, c_cf) = _timed(closed, args.repeats)
            t_mc, (m_mc, c_mc) = _timed(mc, args.repeats)
            t_moments["closed_form"] += t_cf
            t_moments["monte_carlo"] += t_mc
            n_candidates += len(idx)
            rel = torch.linalg.matrix_norm(c_mc - c_cf) / torch.linalg.matrix_norm(c_cf)
            rel_errors.append(rel.numpy())
            mean_errors.append((m_mc - m_cf).abs().numpy())
            for name, config in configs.items():
                t, results = _timed(
                    lambda c=config, o=output, g=geometries: postprocess(o, g, c), 1
                )
                t_post[name] += t
                final[name].append((position + 1, to_detections(results[0])))
    rel_all = np.concatenate(rel_errors)
    mean_all = np.concatenate(mean_errors)

    # final detections: match closed-form and Monte-Carlo outputs frame by frame
    same_count, pair_rel, pair_shift = 0, [], []
    scored: dict[str, dict] = {}
    for name in final:
        means, covs, targets = [], [], []
        for frame, dets in final[name]:
            ann = gt.get(frame)
            keep = dets.scores >= 0.1
            if ann is None or not keep.any():
                continue
            g = np.asarray(ann.boxes)[~np.asarray(ann.ignore, dtype=bool)]
            match = match_boxes_by_iou(dets.boxes[keep], g, iou_threshold=0.5)
            means.append(dets.boxes[keep][match[:, 0]])
            covs.append(dets.covariances[keep][match[:, 0]])
            targets.append(g[match[:, 1]])
        q = probabilistic_quality(
            np.concatenate(means),
            np.concatenate(covs),
            np.concatenate(targets),
            rng=np.random.default_rng(0),
            num_samples=1000,
        )
        scored[name] = {
            "matched": q.num_matched,
            "nll": q.nll,
            "coverage95_corner": q.coverage.corner_rate,
        }
    for (_, a), (_, b) in zip(final["closed_form"], final["monte_carlo"], strict=True):
        same_count += len(a) == len(b)
        if len(a) and len(b):
            match = match_boxes_by_iou(a.boxes, b.boxes, iou_threshold=0.9)
            ca, cb = a.covariances[match[:, 0]], b.covariances[match[:, 1]]
            pair_rel.append(np.linalg.norm(cb - ca, axis=(1, 2)) / np.linalg.norm(ca, axis=(1, 2)))
            pair_shift.append(np.abs(a.boxes[match[:, 0]] - b.boxes[match[:, 1]]).max(axis=1))
    pair_rel_all = np.concatenate(pair_rel)
    n_frames = len(final["closed_form"])
    results = {
        "checkpoint": args.checkpoint,
        "frames": [start, stop],
        "num_frames": n_frames,
        "num_candidates": n_candidates,
        "num_samples": args.num_samples,
        "moments": {
            "closed_form_ms_per_frame": 1e3 * t_moments["closed_form"] / n_frames,
            "monte_carlo_ms_per_frame": 1e3 * t_moments["monte_carlo"] / n_frames,
            "speed_ratio": t_moments["monte_carlo"] / t_moments["closed_form"],
            "rel_frobenius_median": float(np.median(rel_all)),
            "rel_frobenius_p95": float(np.quantile(rel_all, 0.95)),
            "rel_frobenius_max": float(rel_all.max()),
            "mean_abs_diff_px_median": float(np.median(mean_all)),
            "mean_abs_diff_px_max": float(mean_all.max()),
        },
        "postprocess": {
            "closed_form_ms_per_frame": 1e3 * t_post["closed_form"] / n_frames,
            "monte_carlo_ms_per_frame": 1e3 * t_post["monte_carlo"] / n_frames,
            "speed_ratio": t_post["monte_carlo"] / t_post["closed_form"],
            "frames_with_same_count": same_count,
            "final_rel_frobenius_median": float(np.median(pair_rel_all)),
            "final_rel_frobenius_p95": float(np.quantile(pair_rel_all, 0.95)),
            "final_box_shift_px_max": float(np.concatenate(pair_shift).max()),
            "scores": scored,
        },
        "environment": environment(),
    }
    args.output_dir.mkdir(parents=True, exist_ok=True)
    save_json(args.output_dir / "results.json", results)
    print_environment(results["environment"])
    m, p = results["moments"], results["postprocess"]
    print(
        f"{n_frames} frames, {n_candidates} candidates, M = {args.num_samples}, "
        f"{args.threads} thread(s), checkpoint {args.checkpoint}"
    )
    rows = [
        ["box moments", m["closed_form_ms_per_frame"], m["monte_carlo_ms_per_frame"],
         m["speed_ratio"]],
        ["whole post-processing", p["closed_form_ms_per_frame"], p["monte_carlo_ms_per_frame"],
         p["speed_ratio"]],
    ]  # fmt: skip
    print(table(["stage", "closed form ms/frame", "monte carlo ms/frame", "MC / closed"], rows))
    print(
        f"candidates: covariance rel. Frobenius error median {m['rel_frobenius_median']:.4f}, "
        f"p95 {m['rel_frobenius_p95']:.4f}, max {m['rel_frobenius_max']:.4f}; mean diff median "
        f"{m['mean_abs_diff_px_median']:.4f} px, max {m['mean_abs_diff_px_max']:.4f} px"
    )
    print(
        f"final detections: same count in {same_count}/{n_frames} frames; covariance rel. "
        f"error median {p['final_rel_frobenius_median']:.4f}, p95 {p['final_rel_frobenius_p95']:.4f};"
        f" max box shift {p['final_box_shift_px_max']:.4f} px"
    )
    for name, q in scored.items():
        print(
            f"  {name:12s} matched {q['matched']}  NLL {q['nll']:.3f}  "
            f"cov95 corners {q['coverage95_corner']:.3f}"
        )
    print(json.dumps({"wrote": str(args.output_dir / "results.json")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
