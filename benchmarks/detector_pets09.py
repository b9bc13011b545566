"""AP50 and speed of Prob-YOLOX (converted COCO YOLOX-nano, person) on PETS09-S2L1.

Reproduce (from the repository root, data in ../shared):

    .venv/bin/python benchmarks/detector_pets09.py                 # whole video, 416 px, CPU
    .venv/bin/python benchmarks/detector_pets09.py --frames 0:100 --variants

What it does:

1. converts ``../shared/models/yolox_nano_coco/yolox_nano.onnx`` to a checkpoint (unless
   ``--checkpoint`` is given);
2. runs ``probyolox detect`` (the real command line, in-process) over ``vtest.avi`` with
   ``--classes person`` and times it end to end (decode, letterbox, network, post-processing,
   file);
3. reads the detection file back with ``utrack_core.io.read_detections`` and computes AP50
   against ``MOT15/train/PETS09-S2L1/gt/gt.txt`` (video frame i = gt frame i + 1; gt rows
   with conf 0 are ignored, TrackEval's zero-marked rule; the file's boxes are used as
   written, with no 1-pixel shift, as TrackEval does);
4. with ``--variants``: one more network pass that times network and post-processing per
   frame and scores the other fusion / covariance options on the same network outputs.

Results, the resolved configuration and the environment go to
``benchmarks/results/detector_pets09/`` (git-ignored) and to stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("UTRACK_SHARED_DIR", ROOT.parent / "shared"))
DEFAULTS = {
    "onnx": SHARED / "models" / "yolox_nano_coco" / "yolox_nano.onnx",
    "video": SHARED / "data" / "opencv-samples" / "vtest.avi",
    "gt": SHARED / "data" / "MOT15" / "train" / "PETS09-S2L1" / "gt" / "gt.txt",
    "out": ROOT / "benchmarks" / "results" / "detector_pets09",
}
VARIANTS = {
    "ifci (default)": {},
    "bayesian": {"fusion": "bayesian"},
    "plain NMS": {"fusion": "none"},
    "ifci, monte carlo M=1000": {"covariance": "monte_carlo", "num_samples": 1000},
}


def _environment(threads: int) -> dict:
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
    except (OSError, subprocess.CalledProcessError):
        sha = "unknown (no commit)"
    try:
        import onnxruntime

        ort = onnxruntime.__version__
    except ImportError:
        ort = None
    return {
        "python": sys.version.split()[0],
        "torch": torch.__version__,
        "numpy": np.__version__,
        "opencv": cv2.__version__,
        "onnxruntime": ort,
        "probyolox": probyolox.__version__,
        "utrack_core": utrack_core.__version__,
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "torch_threads": threads,
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "git_sha": sha,
    }


def _ground_truth(path: Path, frames: set[int] | None) -> tuple[dict, dict]:
    from utrack_core.io import read_mot_ground_truth

    gt, ignore = {}, {}
    for frame, ann in read_mot_ground_truth(path, frames=frames):
        gt[frame] = np.asarray(ann.boxes)
        ignore[frame] = np.asarray(ann.ignore, dtype=bool)
    return gt, ignore


def _ap50(pairs, gt: dict, ignore: dict) -> dict:
    from probyolox.metrics import average_precision

    result = average_precision(
        ((f, d.boxes, d.scores) for f, d in pairs), gt, iou_threshold=0.5, ignore=ignore
    )
    return {"ap50": result.ap, "num_gt": result.num_gt, "num_det": result.num_det}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--onnx", type=Path, default=DEFAULTS["onnx"])
    parser.add_argument("--video", type=Path, default=DEFAULTS["video"])
    parser.add_argument("--gt", type=Path, default=DEFAULTS["gt"])
    parser.add_argument("--frames", default=None, help="START:STOP, 0-based video frames")
    parser.add_argument("--input-size", type=int, default=416)
    parser.add_argument("--batch-size", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--variants", action="store_true", help="also score other options")
    parser.add_argument("--output-dir", type=Path, default=DEFAULTS["out"])
    args = parser.parse_args(argv)

    from probyolox import Detector, PostprocessConfig, config_from_mapping
    from probyolox.checkpoint import save_checkpoint
    from probyolox.cli import main as probyolox_main
    from probyolox.config import parse_assignment
    from probyolox.onnx_convert import convert_onnx
    from probyolox.sources import open_source, parse_frame_range
    from utrack_core.io import read_detections

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    threads = torch.get_num_threads()
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    checkpoint = args.checkpoint
    if checkpoint is None:
        checkpoint = out / "yolox_nano_coco.pth"
        conv = convert_onnx(args.onnx)
        save_checkpoint(
            checkpoint,
            conv.state_dict,
            model_config=conv.model_config,
            class_names=conv.class_names,
            metadata=conv.metadata,
        )
    start, stop = parse_frame_range(args.frames) if args.frames else (0, None)
    detections = out / "detections.txt"
    sets = [item for s in args.set for item in ("--set", s)]
    detect_argv = [
        "detect", "--checkpoint", str(checkpoint), "--source", str(args.video),
        "--output", str(detections), "--classes", "person", "--input-size", str(args.input_size),
        "--batch-size", str(args.batch_size), "--device", args.device, "--threads", str(threads),
        "--restart", "--overwrite", "--no-progress", *sets,
        *(["--frames", args.frames] if args.frames else []),
    ]  # fmt: skip
    command = "probyolox " + shlex.join(detect_argv)
    print(f"benchmark command: {shlex.join([sys.executable, *sys.argv])}")
    print(f"detector command:  {command}")

    t0 = time.perf_counter()
    status = probyolox_main(detect_argv)
    wall = time.perf_counter() - t0
    if status != 0:
        return status
    pairs = list(read_detections(detections))
    with open_source(args.video) as src:
        n_video = len(src)
    stop_eff = n_video if stop is None else min(stop, n_video)
    n_frames = stop_eff - start
    gt, ignore = _ground_truth(args.gt, set(range(start + 1, stop_eff + 1)))
    main_ap = _ap50(pairs, gt, ignore)
    results = {
        "sequence": "PETS09-S2L1 (vtest.avi)",
        "frames": [start, stop_eff],
        "num_frames": n_frames,
        "input_size": args.input_size,
        "batch_size": args.batch_size,
        "device": args.device,
        "command": command,
        "ap50": main_ap,
        "end_to_end_fps": n_frames / wall,
        "end_to_end_seconds": wall,
    }

    overrides = dict(parse_assignment(s) for s in args.set)
    if args.variants:
        detector = Detector.from_checkpoint(
            checkpoint, classes=["person"], input_size=args.input_size, device=args.device
        )
        base = {
            **PostprocessConfig().to_dict(),
            **overrides,
            "classes": list(detector.postprocess_config.classes),
        }
        configs = {
            k: config_from_mapping(PostprocessConfig, {**base, **v}) for k, v in VARIANTS.items()
        }
        per_variant = {k: [] for k in configs}
        t_net, t_post = [], []
        from probyolox.adapter import to_detections
        from probyolox.letterbox import letterbox_batch
        from probyolox.postprocess import postprocess

        with open_source(args.video) as src, torch.inference_mode():
            for position, image in src.frames(start, stop_eff):
                a = time.perf_counter()
                batch, geometries = letterbox_batch(
                    [image], detector.input_size, device=detector.device
                )
                output = detector.model(batch)
                b = time.perf_counter()
                for name, config in configs.items():
                    c = time.perf_counter()
                    result = postprocess(output, geometries, config)[0]
                    dets = to_detections(result)
                    if name == "ifci (default)":
                        t_post.append(time.perf_counter() - c)
                    per_variant[name].append((position + 1, dets))
                t_net.append(b - a)
        results["variants"] = {k: _ap50(v, gt, ignore) for k, v in per_variant.items()}
        results["network_ms_median"] = 1e3 * float(np.median(t_net))
        results["postprocess_ms_median"] = 1e3 * float(np.median(t_post))
        results["detector_fps"] = 1.0 / (float(np.median(t_net)) + float(np.median(t_post)))

    env = _environment(threads)
    (out / "results.json").write_text(
        json.dumps({"results": results, "environment": env}, indent=2)
    )
    print(json.dumps(env, indent=2))
    print(
        f"PETS09-S2L1 frames {start}:{stop_eff} ({n_frames} frames), person, {args.input_size} px: "
        f"AP50 = {main_ap['ap50']:.4f} ({main_ap['num_det']} detections, {main_ap['num_gt']} gt)"
    )
    fps = results["end_to_end_fps"]
    print(f"end-to-end: {fps:.1f} frames/s ({wall:.1f} s, {args.device}, {threads} threads)")
    if args.variants:
        for name, ap in results["variants"].items():
            print(f"  AP50 {name:28s} {ap['ap50']:.4f}")
        print(
            f"letterbox + network {results['network_ms_median']:.1f} ms + post-processing "
            f"{results['postprocess_ms_median']:.1f} ms per frame (median) = "
            f"{results['detector_fps']:.1f} frames/s"
        )
    print(f"wrote {out / 'results.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
