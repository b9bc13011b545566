"""Fine-tune the COCO YOLOX-nano into a one-class (person) Prob-YOLOX on PETS09-S2L1.

How the shipped ``pets09-person`` was made (issue #18; ``docs/training.md`` has the numbers
and wall times). Model selection runs train on the first 80 % of the first half and are
scored on its last 20 % only; the second half is never read:

    nice -n 10 .venv/bin/python benchmarks/train_pets09.py --holdout 0.2 --set checkpoint_interval=4 \
        --trainable all --set freeze_stem=true --set backbone_lr_scale=0.3 --output-dir runs/sel_all03
    (and the other candidates: --trainable neck; backbone_lr_scale=0.1; --epochs 16; mosaic)

The selected recipe is retrained on the whole first half, its calibration cross-fitted with
the holdout run, then scored once on the second half and installed:

    nice -n 10 .venv/bin/python benchmarks/train_pets09.py --trainable all --set freeze_stem=true \
        --set backbone_lr_scale=0.3 --skip-evaluation --output-dir runs/final_all03
    nice -n 10 .venv/bin/python benchmarks/train_pets09.py \
        --cross-fit-calibration runs/final_all03 runs/sel_all03
    nice -n 10 .venv/bin/python benchmarks/train_pets09.py --install-run runs/final_all03 \
        --selection runs/sel_all03 ...

Defaults: 8 epochs, batch 8, input 320x416 (the 416 letterbox scale of 768x576 frames, less
padding), ``trainable="variance"`` (``--trainable head`` / ``neck`` / ``all`` to fine-tune the means
and scores too), ``variance_lr_scale=10``, Energy Score (Euclidean) + Sample-IoU with
M = 100 samples, YOLOX warm-up (1 epoch) + cosine with the last epoch un-augmented, EMA
scaled to the run (``ema_horizon=0.1``), frozen batch norms, seed 0, and a one-scale NLL
covariance calibration fitted on the training frames (``--calibrate``, ``--per-coordinate``).

Use ``--threads 1`` on a shared machine: with 2 threads a niced process can stall in
OpenMP barriers whenever another job holds one core (6 s instead of 0.3 s an iteration).

What a training run does:

1. converts ``../shared/models/yolox_nano_coco/yolox_nano.onnx`` and keeps the ``person``
   row of the class head: a one-class model that scores persons exactly as the COCO model
   does, with the untrained (constant) log-variance branch -- the **baseline**;
2. fine-tunes it (``probyolox.train.Trainer``, seeded) on the **first half** of
   PETS09-S2L1, ``vtest.avi`` positions 0..397 = MOT15 gt frames 1..398
   (``utrack_core.eval.half_split_range(795, "first_half")``; video frame i = gt frame
   i+1), or on its first 80 % with ``--holdout 0.2``;
3. stores the EMA weights in float16 (float32 for 1-D tensors), which loading upcasts;
4. fits the covariance calibration on the training frames (detections with score >= 0.1
   matched to gt at IoU >= 0.5) and stores it in the checkpoint
   (``probyolox.calibration``); with ``--holdout`` it also logs the same fit on the holdout
   (a diagnostic, not used);
5. evaluates on the **second half** (positions 398..794 = gt frames 399..795), or on the
   holdout with ``--holdout``: AP50 over all detections, and NLL / Energy Score /
   95 %-ellipse coverage of the detections with score >= 0.1 matched one-to-one to gt at
   IoU >= 0.5 (``utrack_core.eval``);
6. with ``--install`` (or ``--install-run DIR`` for a finished ``--holdout`` run): copies
   the checkpoint to ``src/probyolox/weights/pets09-person.pt``, writes its cards
   ``pets09-person.json`` / ``.md`` (sha256, commands, settings, calibration, metrics, the
   previous model's record, licence) and the detection fixture of
   ``tests/detector/train/test_pets09_checkpoint.py``.

``--evaluate-only CKPT`` skips training (on the holdout with ``--holdout``);
``--score-detections FILE`` scores a ``probyolox detect`` output against the gt of its
frames. Everything printed also goes to ``benchmarks/logs/train_pets09.log`` (or
``--log``); results to ``benchmarks/results/train_pets09/`` (``--output-dir``).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("UTRACK_SHARED_DIR", ROOT.parent / "shared"))
ONNX = SHARED / "models" / "yolox_nano_coco" / "yolox_nano.onnx"
VIDEO = SHARED / "data" / "opencv-samples" / "vtest.avi"
GT = SHARED / "data" / "MOT15" / "train" / "PETS09-S2L1" / "gt" / "gt.txt"
SEQ_LENGTH = 795  # MOT15 PETS09-S2L1 seqinfo.ini
WEIGHTS_DIR = ROOT / "src" / "probyolox" / "weights"
# the bundled model before this run (evaluated next to the new one; installing replaces it)
PREVIOUS = WEIGHTS_DIR / "pets09-person.pt"
FIXTURE = ROOT / "tests" / "data" / "pets09_person" / "detections_398_400.json"
FIXTURE_POSITIONS = (398, 401)  # the first three frames of the second half
QUALITY_SCORE_THRESHOLD = 0.1
MATCH_IOU = 0.5
ENERGY_SAMPLES = 1000
#: What a run's results.json hands to the model card.
CARD_FIELDS = ("data", "command", "train_seconds", "train_config", "loss_config",
               "augment_config", "calibration", "environment", "evaluation")  # fmt: skip


class Tee:
    """Print to stdout and append to a log file."""

    def __init__(self, path: Path | None) -> None:
        self.fh = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self.fh = path.open("w", encoding="utf-8")

    def __call__(self, *parts: object) -> None:
        text = " ".join(str(p) for p in parts)
        print(text, flush=True)
        if self.fh is not None:
            self.fh.write(text + "\n")
            self.fh.flush()


def split_positions() -> dict[str, tuple[int, int]]:
    """0-based video positions [start, stop) of the MOT half split of PETS09-S2L1."""
    from utrack_core.eval import half_split_range

    first = half_split_range(SEQ_LENGTH, "first_half")
    second = half_split_range(SEQ_LENGTH, "second_half")
    return {"train": (first[0] - 1, first[1]), "val": (second[0] - 1, second[1])}


def environment(threads: int) -> dict:
    import cv2

    import probyolox
    import utrack_core

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = bool(
            subprocess.run(
                ["git", "status", "--porcelain"], cwd=ROOT, capture_output=True, text=True
            ).stdout.strip()
        )
    except (OSError, subprocess.CalledProcessError):
        sha, dirty = "unknown", True
    return {
        "python": sys.version.split()[0],
        "torch": str(torch.__version__),
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "probyolox": probyolox.__version__,
        "utrack_core": utrack_core.__version__,
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "torch_threads": threads,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "git_sha": sha + (" (uncommitted changes)" if dirty else ""),
    }


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def compact_state(state: dict) -> dict:
    """float16 storage for floating tensors with >= 2 dims; 1-D (bn, bias) stay float32."""
    return {
        k: (
            v.half()
            if v.is_floating_point() and v.ndim >= 2
            else v.float()
            if v.is_floating_point()
            else v
        )
        for k, v in state.items()
    }


def ground_truth(frames: range) -> tuple[dict, dict]:
    from utrack_core.io import read_mot_ground_truth

    gt, ignore = {}, {}
    wanted = set(frames)
    for frame, ann in read_mot_ground_truth(GT, frames=wanted):
        gt[frame] = np.asarray(ann.boxes)
        ignore[frame] = np.asarray(ann.ignore, dtype=bool)
    for f in wanted:
        gt.setdefault(f, np.zeros((0, 4)))
        ignore.setdefault(f, np.zeros(0, dtype=bool))
    return gt, ignore


def matched_pairs(pairs: list, gt: dict, ignore: dict) -> tuple[np.ndarray, ...]:
    """Means (N, 4), covariances (N, 4, 4), gt boxes (N, 4) of the matched detections.

    Detections with score >= 0.1, matched one-to-one to the non-ignored gt at IoU >= 0.5
    (``utrack_core.eval.match_boxes_by_iou``), all frames concatenated.
    """
    from utrack_core.eval import match_boxes_by_iou

    means, covs, targets = [np.zeros((0, 4))], [np.zeros((0, 4, 4))], [np.zeros((0, 4))]
    for frame, dets in pairs:
        keep = dets.scores >= QUALITY_SCORE_THRESHOLD
        g = gt[frame][~ignore[frame]]
        if not keep.any() or len(g) == 0:
            continue
        boxes, cov = dets.boxes[keep], dets.covariances[keep]
        match = match_boxes_by_iou(boxes, g, iou_threshold=MATCH_IOU)
        means.append(boxes[match[:, 0]])
        covs.append(cov[match[:, 0]])
        targets.append(g[match[:, 1]])
    return np.concatenate(means), np.concatenate(covs), np.concatenate(targets)


def detection_metrics(pairs: list, gt: dict, ignore: dict) -> dict:
    """AP50 over all detections; NLL/ES/coverage of matched detections with score >= 0.1."""
    from probyolox.metrics import average_precision
    from utrack_core.eval import probabilistic_quality

    ap = average_precision(
        ((f, d.boxes, d.scores) for f, d in pairs), gt, iou_threshold=MATCH_IOU, ignore=ignore
    )
    means, covs, targets = matched_pairs(pairs, gt, ignore)
    q = probabilistic_quality(
        means, covs, targets, rng=np.random.default_rng(0), num_samples=ENERGY_SAMPLES
    )
    invalid = sum(
        int((~np.isfinite(d.covariances).all(axis=(1, 2))).sum())
        + int((np.linalg.eigvalsh(d.covariances) <= 0).any(axis=1).sum())
        for _, d in pairs
        if len(d)
    )
    sd = np.sqrt(np.diagonal(covs, axis1=1, axis2=2))
    return {
        "ap50": ap.ap,
        "num_gt": ap.num_gt,
        "num_det": ap.num_det,
        "matched": q.num_matched,
        "nll": q.nll,
        "energy_score": q.energy_score,
        "coverage95_corner": q.coverage.corner_rate,
        "coverage95_both": q.coverage.both_rate,
        "mean_sd_px": float(sd.mean()),
        "invalid_covariances": invalid,
    }


def detect(detector, frames: tuple[int, int]) -> list:
    return list(detector.detect_source(VIDEO, frames=frames))


def reset_variance(state: dict) -> dict:
    """The same weights with the log-variance branch back at its untrained prior."""
    from probyolox.models.head import DEFAULT_LOGVAR_INIT

    out = dict(state)
    for k, v in state.items():
        if k.startswith("head.logvar_preds."):
            out[k] = (
                torch.zeros_like(v)
                if k.endswith("weight")
                else torch.full_like(v, DEFAULT_LOGVAR_INIT)
            )
    return out


def evaluate(
    label: str, checkpoint, log: Tee, frames: tuple[int, int], gt, ignore, **postprocess
) -> dict:
    """Detect over video `frames` and score; `postprocess` overrides PostprocessConfig keys."""
    from probyolox import Detector, PostprocessConfig

    detector = Detector.from_checkpoint(
        checkpoint, device="cpu", postprocess=PostprocessConfig(**postprocess)
    )
    t0 = time.perf_counter()
    pairs = detect(detector, frames)
    seconds = time.perf_counter() - t0
    metrics = detection_metrics(pairs, gt, ignore)
    metrics["covariance_scale"] = detector.postprocess_config.covariance_scale
    metrics["detect_seconds"] = seconds
    log(
        f"  {label:<36} AP50 {metrics['ap50']:.4f}  NLL {metrics['nll']:8.3f}  "
        f"ES {metrics['energy_score']:7.3f} px  cov95 corners {metrics['coverage95_corner']:.3f}"
        f" both {metrics['coverage95_both']:.3f}  matched {metrics['matched']}  "
        f"({seconds:.0f} s)"
    )
    return metrics


def write_fixture(checkpoint: Path, path: Path) -> None:
    """Detections of the first three second-half frames, for the reproduction test."""
    from probyolox import Detector

    detector = Detector.from_checkpoint(checkpoint, device="cpu")
    frames = []
    for frame, dets in detect(detector, FIXTURE_POSITIONS):
        frames.append(
            {
                "frame": frame,
                "boxes": dets.boxes.round(4).tolist(),
                "scores": dets.scores.round(6).tolist(),
                "covariances": dets.covariances.round(4).tolist(),
            }
        )
    payload = {
        "what": "probyolox detect --checkpoint pets09-person on vtest.avi positions 398-400 "
        "(gt frames 399-401), default post-processing, 416 px, CPU",
        "checkpoint_sha256": sha256(checkpoint),
        "torch": str(torch.__version__),
        "frames": frames,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=1) + "\n", encoding="utf-8")


LICENCE = (
    "Weights derived from YOLOX-nano (Apache-2.0, (c) Megvii Inc.) and trained on "
    "PETS 2009 S2.L1 footage (University of Reading; research use) with MOT15 ground truth "
    "(CC BY-NC-SA 3.0: attribution, non-commercial, share alike). Use for research and "
    "non-commercial purposes only, and credit PETS 2009 and MOTChallenge."
)


def evaluation_runs(shipped: Path, baseline: Path, prior: Path, *, final: bool, calibrated: bool):
    """(key -> (label, checkpoint, PostprocessConfig overrides)) of one evaluation table."""
    runs: dict[str, tuple[str, Path, dict]] = {
        "baseline (COCO person, untrained variance)": (
            "baseline: COCO person, prior variance", baseline, {}
        ),
        "fine-tuned, variance reset to the prior": ("fine-tuned means, prior variance", prior, {}),
    }
    if final and PREVIOUS.is_file():
        runs["previous pets09-person"] = ("previous pets09-person", PREVIOUS, {})
    runs["fine-tuned, uncalibrated"] = ("fine-tuned, uncalibrated", shipped, {"calibration": "none"})
    if calibrated:
        runs["fine-tuned + calibration (pets09-person)"] = ("fine-tuned + calibration", shipped, {})
    if final:
        runs["fine-tuned, fusion=bayesian, uncalibrated"] = (
            "fusion=bayesian, uncalibrated", shipped, {"fusion": "bayesian", "calibration": "none"}
        )
        if calibrated:
            runs["fine-tuned + calibration, fusion=bayesian"] = (
                "fusion=bayesian + calibration", shipped, {"fusion": "bayesian"}
            )
    return runs


def evaluation_block(frames: range, positions: tuple[int, int], metrics: dict) -> dict:
    return {
        "frames": f"gt {frames[0]}..{frames[-1]} (video positions {positions[0]}..{positions[1] - 1})",
        "ap": "AP50 over all detections (score >= 0.01), VOC all-point, probyolox.metrics",
        "quality": f"detections with score >= {QUALITY_SCORE_THRESHOLD} matched greedily at IoU >= "
        f"{MATCH_IOU}; NLL nats, Energy Score px ({ENERGY_SAMPLES} samples, rng 0), 95 % corner "
        "ellipses",
        "metrics": metrics,
    }


def install(shipped: Path, card_fields: dict, log: Tee) -> None:
    """Copy `shipped` into the package; write its cards (keeping the previous model's) and fixture."""
    previous = None
    card_path = WEIGHTS_DIR / "pets09-person.json"
    if card_path.is_file():
        old = json.loads(card_path.read_text(encoding="utf-8"))
        keys = ("sha256", "bytes", "command", "train_seconds", "train_config", "calibration",
                "selection", "evaluation", "evaluation_issue_check", "previous")  # fmt: skip
        # reinstalling the same file keeps the record of the model before it; a new file
        # keeps the old card (with its own `previous`, so the whole chain stays on record)
        same = old.get("sha256") == sha256(shipped)
        previous = old.get("previous") if same else {k: old.get(k) for k in keys if k in old}
    WEIGHTS_DIR.mkdir(parents=True, exist_ok=True)
    dst = WEIGHTS_DIR / "pets09-person.pt"
    shutil.copyfile(shipped, dst)
    card = {
        "name": "pets09-person",
        "file": dst.name,
        "sha256": sha256(dst),
        "bytes": dst.stat().st_size,
        "architecture": "YOLOX-nano + Prob-YOLOX log-variance head, 1 class (person), test size 416",
        "init": "COCO YOLOX-nano (Megvii-BaseDetection/YOLOX, Apache-2.0), converted from "
        "../shared/models/yolox_nano_coco/yolox_nano.onnx; person row of the class head kept",
        **card_fields,
        "licence": LICENCE,
        "previous": previous,
    }
    tmp = card_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(card, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, card_path)
    write_markdown_card(card, WEIGHTS_DIR / "pets09-person.md")
    write_fixture(dst, FIXTURE)
    log(f"installed {dst}, its card and the fixture {FIXTURE.relative_to(ROOT)}")


#: Post-processing variants of the shipped model scored in one network pass (--install-run).
FINAL_VARIANTS = {
    "fine-tuned + calibration (pets09-person)": {},
    "fine-tuned, uncalibrated": {"calibration": "none"},
    "fine-tuned + calibration, fusion=bayesian": {"fusion": "bayesian"},
    "fine-tuned, fusion=bayesian, uncalibrated": {"fusion": "bayesian", "calibration": "none"},
}


def detect_variants(checkpoint: Path, positions: tuple[int, int], variants: dict) -> dict:
    """One network pass over `positions`, post-processed once per variant (overrides)."""
    from probyolox import Detector, PostprocessConfig
    from probyolox.adapter import to_detections
    from probyolox.letterbox import letterbox_batch
    from probyolox.postprocess import postprocess
    from probyolox.sources import open_source

    detector = Detector.from_checkpoint(checkpoint, device="cpu")
    configs = {  # resolved as `probyolox detect` would (stored calibration included)
        name: Detector.from_checkpoint(
            checkpoint, device="cpu", postprocess=PostprocessConfig(**pp)
        ).postprocess_config
        for name, pp in variants.items()
    }
    out: dict[str, list] = {name: [] for name in variants}
    with open_source(VIDEO) as src, torch.inference_mode():
        for position, image in src.frames(*positions):
            batch, geometries = letterbox_batch([image], detector.input_size)
            output = detector.model(batch)
            for name, config in configs.items():
                out[name].append((position + 1, to_detections(postprocess(output, geometries, config)[0])))
    return {"configs": configs, "pairs": out}


#: The shipped model's row in a card's metrics (cards before issue #18 / since).
SHIPPED_ROWS = ("fine-tuned + calibration (pets09-person)", "fine-tuned (pets09-person)")


def _shipped_row(metrics: dict) -> dict | None:
    return next((metrics[k] for k in SHIPPED_ROWS if k in metrics), None)


def previous_rows(card: dict, label: str) -> dict:
    """Rows of the earlier models for one evaluation block, from the card being replaced.

    The baseline and the earlier checkpoints are deterministic and were scored by the same
    code, so their rows are copied, not recomputed: ``second half`` takes the baseline, the
    replaced model and the models before it (the ``previous`` chain); ``issue check`` the
    replaced model's ``evaluation_issue_check`` row where its card has one.
    """
    rows: dict[str, dict] = {}
    if label == "issue check":
        row = _shipped_row((card.get("evaluation_issue_check") or {}).get("metrics", {}))
        if row is not None:
            rows[f"previous pets09-person {card['sha256'][:8]} (from its card)"] = row
        return rows
    metrics = card["evaluation"]["metrics"]
    key = "baseline (COCO person, untrained variance)"
    if key in metrics:
        rows[key] = metrics[key]
    entry: dict | None = card
    while entry:
        row = _shipped_row(entry.get("evaluation", {}).get("metrics", {}))
        if row is not None:
            rows[f"previous pets09-person {entry['sha256'][:8]} (from its card)"] = row
        entry = entry.get("previous")
    return rows


def _finished_run(run_dir: Path) -> tuple[dict, Path]:
    """``results.json`` of a finished run and its checkpoint, checked against each other."""
    summary = json.loads((run_dir / "results.json").read_text(encoding="utf-8"))
    shipped = run_dir / "pets09-person.pt"
    if sha256(shipped) != summary["checkpoint_sha256"]:
        raise SystemExit(f"{shipped} is not the checkpoint its results.json describes")
    return summary, shipped


def cross_fit_calibration(run_dir: Path, holdout_dir: Path, log: Tee, threads: int) -> int:
    """Rescale a finished run's stored calibration by a holdout run's seen/unseen ratio.

    The calibration of ``run_dir`` was fitted on its own training frames, which its
    weights have seen. `holdout_dir` is a ``--holdout`` run of the same recipe: its model is
    detected (uncalibrated) on its training frames and on its holdout frames (all inside the
    first half), both fits are made with the method of the stored calibration, and the
    stored scale is multiplied by ``holdout fit / training fit``. Nothing of the second half
    is read. The checkpoint and ``results.json`` of `run_dir` are rewritten (the
    training-frame fit stays in the metadata as ``covariance_calibration_training_fit``).
    """
    import dataclasses

    from probyolox import Detector, PostprocessConfig
    from probyolox.calibration import (
        CALIBRATION_KEY,
        CovarianceCalibration,
        fit_covariance_calibration,
    )
    from probyolox.checkpoint import load_checkpoint, save_checkpoint

    torch.set_num_threads(threads)
    summary, shipped = _finished_run(run_dir)
    ckpt = load_checkpoint(shipped)
    if CALIBRATION_KEY not in ckpt.metadata:
        raise SystemExit(f"{shipped} has no stored calibration to rescale")
    if "covariance_calibration_training_fit" in ckpt.metadata:
        raise SystemExit(f"{shipped} was cross-fitted already")
    stored = CovarianceCalibration.from_mapping(ckpt.metadata[CALIBRATION_KEY])
    held = json.loads((holdout_dir / "results.json").read_text(encoding="utf-8"))
    if "--holdout" not in held["command"]:
        raise SystemExit(f"{holdout_dir} is not a --holdout run")
    log(f"cross-fitting the calibration of {run_dir} with the holdout run {holdout_dir}")
    log(f"  run:          {summary['command']}")
    log(f"  holdout run:  {held['command']}")
    frames_of = held["evaluation"]["frames"]  # "gt A..B (video positions a..b)"
    positions = frames_of.split("video positions ")[1].rstrip(")").split("..")
    val = (int(positions[0]), int(positions[1]) + 1)
    train = (split_positions()["train"][0], val[0])
    raw = Detector.from_checkpoint(
        holdout_dir / "pets09-person.pt",
        device="cpu",
        postprocess=PostprocessConfig(calibration="none"),
    )
    fits = {}
    for label, pos in (("training frames", train), ("holdout frames", val)):
        frames = range(pos[0] + 1, pos[1] + 1)
        gt, ignore = ground_truth(frames)
        pairs = matched_pairs(detect(raw, pos), gt, ignore)
        fits[label] = fit_covariance_calibration(
            *pairs, method=stored.method, per_coordinate=stored.per_coordinate
        )
        log(f"  holdout run, fit on its {label} (gt {frames[0]}..{frames[-1]}, "
            f"{len(pairs[0])} pairs): {[round(v, 4) for v in fits[label].scale]}")  # fmt: skip
    ratio = [u / t for u, t in zip(fits["holdout frames"].scale, fits["training frames"].scale,
                                   strict=True)]  # fmt: skip
    new = dataclasses.replace(
        stored,
        scale=tuple(s * r for s, r in zip(stored.scale, ratio, strict=True)),
        fitted_on=f"{stored.fitted_on}; cross-fitted: times {[round(r, 4) for r in ratio]}, the "
        f"ratio of the fits on the holdout and on the training frames of the holdout run "
        f"{held['command']!r} (frames inside the first half only)",
    )
    log(f"  stored scale {[round(v, 4) for v in stored.scale]} x {[round(r, 4) for r in ratio]}"
        f" -> {[round(v, 4) for v in new.scale]}")  # fmt: skip
    meta = {k: v for k, v in ckpt.metadata.items()
            if k not in ("format_version", "model_config", "class_names")}  # fmt: skip
    meta["covariance_calibration_training_fit"] = stored.to_dict()
    meta[CALIBRATION_KEY] = new.to_dict()
    tmp = shipped.with_suffix(".pt.tmp")
    # the file stores float16 weights; loading upcast them, compact_state casts back exactly
    save_checkpoint(tmp, compact_state(ckpt.state_dict), model_config=ckpt.model_config,
                    class_names=ckpt.class_names, metadata=meta)  # fmt: skip
    os.replace(tmp, shipped)
    summary["checkpoint_sha256"] = sha256(shipped)
    summary["calibration"] = new.to_dict()
    summary["calibration_training_fit"] = stored.to_dict()
    summary["cross_fit_command"] = " ".join(shlex.quote(a) for a in sys.argv)
    tmp_json = run_dir / "results.json.tmp"
    tmp_json.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    os.replace(tmp_json, run_dir / "results.json")
    log(f"  rewrote {shipped} (sha256 {summary['checkpoint_sha256']})")
    return 0


def install_run(
    run_dir: Path,
    log: Tee,
    command: str,
    threads: int,
    limit: int | None = None,
    selection: list[Path] | None = None,
    note: str | None = None,
) -> int:
    """Evaluate a selection run's model on the second half and ship it (``--install-run``).

    One network pass over video positions 397..794 scores the shipped model and its
    post-processing variants on the second half (gt 399..795, the range of the earlier
    cards) and on gt 398..795 (issue #18's check, ``probyolox detect --frames 398:795``; gt
    frame 398 is the last frame of the first half). The baseline and the previous model
    are deterministic and were scored on gt 399..795 by the same code: their rows come from
    the previous card.
    """
    torch.set_num_threads(threads)
    summary, shipped = _finished_run(run_dir)
    from probyolox.checkpoint import load_checkpoint

    ckpt = load_checkpoint(shipped)
    halves = split_positions()
    if limit is not None:  # smoke test
        halves["val"] = (halves["val"][0], halves["val"][0] + limit)
    log(f"selected run {run_dir}: {summary['command']}")
    t0 = time.perf_counter()
    found = detect_variants(shipped, (halves["val"][0] - 1, halves["val"][1]), FINAL_VARIANTS)
    log(f"detected video positions {halves['val'][0] - 1}..{halves['val'][1] - 1} "
        f"({time.perf_counter() - t0:.0f} s)")  # fmt: skip
    ranges = {
        "second half": range(halves["val"][0] + 1, halves["val"][1] + 1),
        "issue check": range(halves["val"][0], halves["val"][1] + 1),
    }
    blocks = {}
    old_card = json.loads((WEIGHTS_DIR / "pets09-person.json").read_text(encoding="utf-8"))
    for label, frames in ranges.items():
        gt, ignore = ground_truth(frames)
        log(f"{label}: gt frames {frames[0]}..{frames[-1]} ({len(frames)} frames)")
        metrics = {}
        # the card being replaced, or on a reinstall of the same file the one before it
        replaced = old_card if old_card.get("sha256") != sha256(shipped) else old_card.get("previous")
        if replaced:
            metrics.update(previous_rows(replaced, label))
        for name, pairs in found["pairs"].items():
            m = detection_metrics([p for p in pairs if p[0] in frames], gt, ignore)
            m["covariance_scale"] = found["configs"][name].covariance_scale
            metrics[name] = m
        for name, m in metrics.items():
            log(
                f"  {name:<44} AP50 {m['ap50']:.4f}  NLL {m['nll']:8.3f}  ES "
                f"{m['energy_score']:7.3f} px  cov95 corners {m['coverage95_corner']:.3f} both "
                f"{m['coverage95_both']:.3f}  matched {m['matched']}  invalid "
                f"{m.get('invalid_covariances', 'n/a')}"
            )
        blocks[label] = evaluation_block(frames, (frames[0] - 1, frames[-1]), metrics)
    (run_dir / "results_second_half.json").write_text(
        json.dumps(blocks, indent=1) + "\n", encoding="utf-8"
    )
    fields = {k: summary.get(k) for k in CARD_FIELDS if k != "evaluation"}
    for key in ("calibration_training_fit", "cross_fit_command"):  # --cross-fit-calibration
        if key in summary:
            fields[key] = summary[key]
    if note:
        fields["note"] = note
    from probyolox.calibration import CALIBRATION_KEY

    fields["calibration"] = ckpt.metadata.get(CALIBRATION_KEY)  # what the file really holds
    if fields["data"] is None:  # results.json of a run before the "data" entry existed
        data = ckpt.metadata.get("data", {})
        fields["data"] = (
            f"{data.get('sequence')}: trained on {data.get('video')} = gt frames "
            f"{data.get('gt_frames')}; model selection on the rest of the first half"
        )
    chosen = {}
    for d in selection or []:
        sel = json.loads((d / "results.json").read_text(encoding="utf-8"))
        chosen[sel["command"]] = sel["evaluation"]
    if not chosen and summary["evaluation"]["metrics"]:
        chosen[summary["command"]] = summary["evaluation"]
    install(
        shipped,
        {**fields, "install_command": command, "selection": chosen,
         "evaluation": blocks["second half"], "evaluation_issue_check": blocks["issue check"]},
        log,
    )  # fmt: skip
    return 0


def _metric_rows(metrics: dict) -> str:
    rows = [
        "| model | AP50 | NLL | ES (px) | 95 % coverage, corners (both) | invalid cov. |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for label, m in metrics.items():
        rows.append(
            f"| {label} | {m['ap50']:.4f} | {m['nll']:.2f} | {m['energy_score']:.3f} | "
            f"{m['coverage95_corner']:.3f} ({m['coverage95_both']:.3f}) | "
            f"{m.get('invalid_covariances', 'n/a')} |"
        )
    return "\n".join(rows)


def write_markdown_card(card: dict, path: Path) -> None:
    """A human-readable twin of the JSON card."""
    ev = card["evaluation"]
    sections = [f"""Second half of PETS09-S2L1 ({ev["frames"]}). {ev["ap"]};
{ev["quality"]}.

{_metric_rows(ev["metrics"])}"""]
    if card.get("evaluation_issue_check"):
        check = card["evaluation_issue_check"]
        sections.append(
            f"The range of issue #18's check ({check['frames']}):\n\n{_metric_rows(check['metrics'])}"
        )
    for run, sel in (card.get("selection") or {}).items():
        sections.append(
            f"Model selection inside the first half ({sel['frames']}), run `{run}`:\n\n"
            f"{_metric_rows(sel['metrics'])}"
        )
    cal = card.get("calibration")
    calibration = (
        "none"
        if not cal
        else f"variance scale {[round(v, 4) for v in cal['scale']]} ({cal['method']}), fitted on "
        f"{cal['fitted_on']}"
    )
    previous = card.get("previous") or {}
    note = ""
    if card.get("calibration_training_fit"):
        fit = card["calibration_training_fit"]
        note += (f"- the training-frame fit before cross-fitting: variance scale "
                 f"{[round(v, 4) for v in fit['scale']]}\n")  # fmt: skip
    if card.get("note"):
        note += f"- note: {card['note']}\n"
    text = f"""# `{card["name"]}`

{card["architecture"]}.

- file: `{card["file"]}` ({card["bytes"]} bytes), sha256 `{card["sha256"]}`
- initial weights: {card["init"]}
- data: {card["data"]}
- command: `{card["command"]}` ({card["train_seconds"] / 60:.1f} min of training)
- installed with: `{card.get("install_command", card["command"])}`
- covariance calibration (stored in the checkpoint, applied by `Detector`): {calibration}
{note}- environment: torch {card["environment"]["torch"]}, {card["environment"]["cpu"]},
  {card["environment"]["torch_threads"]} thread(s)
- previous model: sha256 `{previous.get("sha256")}`, `{previous.get("command")}` (its
  numbers: the "previous" row; its full card is under `previous` in the JSON card)

{(chr(10) * 2).join(sections)}

**Licence.** {card["licence"]}

Written by `benchmarks/train_pets09.py` (`--install` or `--install-run`); the JSON card next
to this file is what `probyolox.weights` reads.
"""
    path.write_text(text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--epochs", type=int, default=8)
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--trainable", default="variance", choices=["variance", "head", "neck", "all"])
    parser.add_argument("--input-size", default="320,416", help="training input H,W")
    parser.add_argument("--num-samples", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads for training")
    parser.add_argument(
        "--eval-threads",
        type=int,
        default=1,
        help="torch threads for the evaluation (1 avoids OpenMP stalls on a shared machine)",
    )
    parser.add_argument("--max-iterations", type=int, default=None, help="smoke test")
    parser.add_argument(
        "--val-limit", type=int, default=None, help="smoke test: first N val frames"
    )
    parser.add_argument("--set", action="append", default=[], metavar="[SECTION.]KEY=VALUE")
    parser.add_argument(
        "--holdout",
        type=float,
        default=None,
        metavar="FRACTION",
        help="model selection: train on the first (1 - FRACTION) of the first half and "
        "evaluate on its last FRACTION only (the second half is never read)",
    )
    parser.add_argument(
        "--calibrate",
        default="nll",
        choices=["none", "nll", "coverage"],
        help="post-hoc covariance calibration fitted on the training frames (stored in the "
        "checkpoint)",
    )
    parser.add_argument(
        "--per-coordinate", action="store_true", help="four calibration scales instead of one"
    )
    parser.add_argument(
        "--skip-evaluation",
        action="store_true",
        help="train (and calibrate) only; score and ship later with --install-run",
    )
    parser.add_argument(
        "--selection",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="with --install-run: --holdout runs whose holdout results go into the card",
    )
    parser.add_argument(
        "--score-detections",
        type=Path,
        default=None,
        metavar="FILE",
        help="score a `probyolox detect` output file against the MOT15 gt of its frames "
        "(AP50, NLL, ES, coverage, invalid covariances) and exit",
    )
    parser.add_argument(
        "--install-run",
        type=Path,
        default=None,
        metavar="DIR",
        help="evaluate the model of a finished --holdout run (its --output-dir) on the second "
        "half and install it",
    )
    parser.add_argument(
        "--cross-fit-calibration",
        type=Path,
        nargs=2,
        default=None,
        metavar=("RUN_DIR", "HOLDOUT_DIR"),
        help="rescale the stored calibration of the finished run RUN_DIR by the ratio of the "
        "fits on the holdout and on the training frames of the --holdout run HOLDOUT_DIR "
        "(first half only), then exit",
    )
    parser.add_argument(
        "--note", default=None, help="with --install-run: a remark for the model card"
    )
    parser.add_argument("--install", action="store_true", help="ship the result in the package")
    parser.add_argument("--evaluate-only", default=None, metavar="CKPT")
    parser.add_argument(
        "--output-dir", type=Path, default=ROOT / "benchmarks" / "results" / "train_pets09"
    )
    parser.add_argument(
        "--log",
        type=Path,
        default=None,
        help="default benchmarks/logs/train_pets09.log (evaluate_pets09.log with --evaluate-only)",
    )
    args = parser.parse_args(argv)

    from probyolox.checkpoint import load_checkpoint, save_checkpoint
    from probyolox.config import config_from_mapping, parse_assignment
    from probyolox.onnx_convert import convert_onnx
    from probyolox.train import (
        AugmentConfig,
        LossConfig,
        MOTChallengeDataset,
        TrainConfig,
        Trainer,
        prepare_model,
    )

    torch.set_num_threads(args.threads)
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    if args.log is None:
        name = "evaluate_pets09.log" if args.evaluate_only else "train_pets09.log"
        args.log = ROOT / "benchmarks" / "logs" / name
    log = Tee(args.log)
    command = "nice -n 10 .venv/bin/python benchmarks/train_pets09.py " + " ".join(
        shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])
    )
    env = environment(torch.get_num_threads())
    log(f"command: {command}")
    log(f"started: {time.strftime('%Y-%m-%d %H:%M:%S %Z')}")
    log("environment: " + json.dumps(env))
    if args.cross_fit_calibration is not None:
        return cross_fit_calibration(*args.cross_fit_calibration, log, args.eval_threads)
    if args.install_run is not None:
        return install_run(
            args.install_run, log, command, args.eval_threads, args.val_limit, args.selection,
            args.note,
        )
    if args.score_detections is not None:
        from utrack_core.io import read_detections

        pairs = list(read_detections(args.score_detections))
        frames = [f for f, _ in pairs]
        gt, ignore = ground_truth(range(frames[0], frames[-1] + 1))
        metrics = detection_metrics(pairs, gt, ignore)
        log(f"{args.score_detections}: gt frames {frames[0]}..{frames[-1]} ({len(frames)} frames)")
        log(json.dumps(metrics))
        return 0
    halves = split_positions()
    if args.holdout is not None:
        if not 0 < args.holdout < 1 or args.install:
            parser.error("--holdout takes a fraction in (0, 1), without --install")
        start, stop = halves["train"]
        cut = start + round((stop - start) * (1 - args.holdout))
        halves = {"train": (start, cut), "val": (cut, stop)}
        log(f"model selection: holdout = last {stop - cut} frames of the first half")
    if args.val_limit is not None:
        halves["val"] = (halves["val"][0], halves["val"][0] + args.val_limit)
    log(f"video positions: train {halves['train']}, val {halves['val']} (gt frame = position + 1)")
    val_frames = range(halves["val"][0] + 1, halves["val"][1] + 1)
    gt, ignore = ground_truth(val_frames)

    if args.evaluate_only is not None:
        torch.set_num_threads(args.eval_threads)
        where = "the holdout" if args.holdout is not None else "the second half"
        log(f"evaluating {args.evaluate_only} on {where} ({len(val_frames)} frames):")
        metrics = evaluate(args.evaluate_only, args.evaluate_only, log, halves["val"], gt, ignore)
        (out / "evaluate_only.json").write_text(json.dumps(metrics, indent=1) + "\n")
        return 0

    # 1. baseline: COCO nano, person row only, untrained variance
    conv = convert_onnx(ONNX)
    coco = save_checkpoint(
        out / "yolox_nano_coco.pth",
        conv.state_dict,
        model_config=conv.model_config,
        class_names=conv.class_names,
        metadata=conv.metadata,
    )
    model, model_config, class_names, provenance = prepare_model(coco, classes=["person"])
    baseline = save_checkpoint(
        out / "baseline_person.pt",
        model.state_dict(),
        model_config=model_config,
        class_names=class_names,
        metadata={
            "provenance": provenance,
            "note": "COCO YOLOX-nano, person row, untrained variance",
        },
    )

    # 2. fine-tune on the first half
    settings: dict[str, dict] = {"train": {}, "loss": {}, "augment": {}}
    settings["train"].update(
        epochs=args.epochs,
        batch_size=args.batch_size,
        warmup_epochs=1.0,
        no_aug_epochs=1,
        trainable=args.trainable,
        freeze_bn=True,
        input_size=[int(v) for v in args.input_size.split(",")],
        seed=args.seed,
        checkpoint_interval=max(args.epochs, 1),
        variance_lr_scale=10.0,
        ema_horizon=0.1,
    )
    settings["loss"].update(num_samples=args.num_samples)
    for item in args.set:
        key, value = parse_assignment(item)
        section, _, name = key.rpartition(".")
        settings[section or "train"][name] = value
    train_cfg = config_from_mapping(TrainConfig, settings["train"])
    loss_cfg = config_from_mapping(LossConfig, settings["loss"])
    aug_cfg = config_from_mapping(AugmentConfig, settings["augment"])
    log("train config: " + json.dumps(train_cfg.to_dict()))
    log("loss config: " + json.dumps(loss_cfg.to_dict()))
    log("augment config: " + json.dumps(aug_cfg.to_dict()))
    t0 = time.perf_counter()
    data = (
        f"PETS09-S2L1 (MOT15): trained on vtest.avi positions {halves['train'][0]}.."
        f"{halves['train'][1] - 1} = gt frames {halves['train'][0] + 1}..{halves['train'][1]}"
        + (
            f"; model selection on the rest of the first half, gt frames "
            f"{halves['val'][0] + 1}..{halves['val'][1]}"
            if args.holdout is not None
            else ""
        )
    )
    dataset = MOTChallengeDataset(VIDEO, GT, frames=halves["train"], classes=(1,))
    log(
        f"training set: {len(dataset)} frames, {sum(len(dataset.load(i).boxes) for i in range(len(dataset)))} boxes "
        f"(decoded in {time.perf_counter() - t0:.1f} s)"
    )
    run_dir = out / "run"
    if run_dir.exists() and args.max_iterations is None:
        shutil.rmtree(run_dir)
    trainer = Trainer(
        model,
        model_config,
        dataset,
        run_dir,
        config=train_cfg,
        loss=loss_cfg,
        augment=aug_cfg,
        class_names=class_names,
        device="cpu",
        metadata={
            "provenance": provenance,
            "data": {
                "sequence": "PETS09-S2L1 (MOT15), first half",
                "video": f"vtest.avi positions {halves['train'][0]}..{halves['train'][1] - 1}",
                "gt_frames": f"{halves['train'][0] + 1}..{halves['train'][1]}",
            },
            "command": command,
        },
    )
    epoch_seen = [-1]

    def progress(p) -> None:
        if p.iteration % 10 == 0 or p.iteration == p.total_iterations or p.epoch != epoch_seen[0]:
            epoch_seen[0] = p.epoch
            t = p.terms
            log(
                f"  ep {p.epoch + 1}/{p.epochs} it {p.iteration:4d}/{p.total_iterations} "
                f"lr {p.lr:.2e} loss {t['total']:.4f} (box {t['box']:.4f} es {t['regression']:.4f} "
                f"obj {t['obj']:.4f} cls {t['cls']:.4f}) fg {t['num_fg']:.0f}  {p.elapsed / 60:5.1f} min"
            )

    log(f"training: {trainer.total_iters} iterations ({trainer.iters_per_epoch} per epoch)")
    result = trainer.fit(progress=progress, max_iterations=args.max_iterations)
    train_seconds = result.seconds
    log(
        f"trained in {train_seconds / 60:.1f} min ({train_seconds / max(result.iterations, 1):.2f} s/iteration)"
    )

    # 3. compact checkpoint
    final = load_checkpoint(result.model_path)
    shipped_meta = {
        k: v
        for k, v in final.metadata.items()
        if k not in ("format_version", "model_config", "class_names")
    }
    shipped_meta["storage"] = (
        "float16 for tensors with >= 2 dims, float32 otherwise; loading upcasts"
    )
    shipped_meta["train"]["seconds"] = train_seconds
    shipped_meta["environment"] = env
    def write_shipped() -> Path:
        return save_checkpoint(
            out / "pets09-person.pt",
            compact_state(final.state_dict),
            model_config=final.model_config,
            class_names=final.class_names,
            metadata=shipped_meta,
        )

    shipped = write_shipped()
    digest = sha256(shipped)
    log(f"checkpoint: {shipped} ({shipped.stat().st_size / 1e6:.2f} MB, sha256 {digest})")

    # 4. post-hoc covariance calibration, fitted on the training frames
    torch.set_num_threads(args.eval_threads)
    calibration = None
    if args.calibrate != "none":
        from probyolox import Detector, PostprocessConfig
        from probyolox.calibration import CALIBRATION_KEY, fit_covariance_calibration

        t0 = time.perf_counter()
        train_frames = range(halves["train"][0] + 1, halves["train"][1] + 1)
        train_gt, train_ignore = ground_truth(train_frames)
        raw = Detector.from_checkpoint(
            shipped, device="cpu", postprocess=PostprocessConfig(calibration="none")
        )
        train_pairs = matched_pairs(detect(raw, halves["train"]), train_gt, train_ignore)
        fitted_on = (
            f"PETS09-S2L1 gt frames {train_frames[0]}..{train_frames[-1]} (the training "
            f"frames), {len(train_pairs[0])} detections with score >= {QUALITY_SCORE_THRESHOLD} "
            f"matched at IoU >= {MATCH_IOU}"
        )
        calibration = fit_covariance_calibration(
            *train_pairs,
            method=args.calibrate,
            per_coordinate=args.per_coordinate,
            fitted_on=fitted_on,
        )
        log(
            f"calibration ({args.calibrate}, {'per coordinate' if args.per_coordinate else 'one scale'}): "
            f"variance scale {[round(v, 4) for v in calibration.scale]} on {fitted_on} "
            f"({time.perf_counter() - t0:.0f} s)"
        )
        if args.holdout is not None:
            # how far a fit on the frames the weights saw is from one on unseen frames
            held = matched_pairs(detect(raw, halves["val"]), gt, ignore)
            unseen = fit_covariance_calibration(
                *held, method=args.calibrate, per_coordinate=args.per_coordinate
            )
            log(
                "  the same fit on the holdout frames (diagnostic only, not used): "
                f"{[round(v, 4) for v in unseen.scale]}"
            )
        shipped_meta[CALIBRATION_KEY] = calibration.to_dict()
        shipped = write_shipped()
        digest = sha256(shipped)
        log(f"checkpoint with calibration: {shipped} (sha256 {digest})")

    # 5. evaluation on the second half (the holdout in selection runs)
    where = "the holdout" if args.holdout is not None else "the second half"
    log(
        f"evaluation on {where} ({len(val_frames)} frames, gt frames {val_frames[0]}..{val_frames[-1]}):"
    )
    ckpt = load_checkpoint(shipped)
    prior = save_checkpoint(
        out / "finetuned_prior_variance.pt",
        reset_variance(ckpt.state_dict),
        model_config=ckpt.model_config,
        class_names=ckpt.class_names,
    )
    runs = evaluation_runs(
        shipped, baseline, prior, final=args.holdout is None, calibrated=calibration is not None
    )
    metrics = {
        key: evaluate(label, path, log, halves["val"], gt, ignore, **pp)
        for key, (label, path, pp) in runs.items()
        if not args.skip_evaluation
    }
    summary = {
        "command": command,
        "environment": env,
        "train_seconds": train_seconds,
        "iterations": result.iterations,
        "train_config": train_cfg.to_dict(),
        "loss_config": loss_cfg.to_dict(),
        "augment_config": aug_cfg.to_dict(),
        "checkpoint_sha256": digest,
        "checkpoint_bytes": shipped.stat().st_size,
        "calibration": None if calibration is None else calibration.to_dict(),
        "data": data,
        "evaluation": evaluation_block(val_frames, halves["val"], metrics),
    }
    (out / "results.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")

    if args.install:
        install(shipped, {k: summary[k] for k in CARD_FIELDS}, log)
    log(f"finished: {time.strftime('%Y-%m-%d %H:%M:%S %Z')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
