"""Our trackers side by side with roboflow ``trackers``' BoT-SORT on a moving-camera clip (#27).

  python benchmarks/botsort_side_by_side.py --output DIR --part botsort   # needs `trackers`
  python benchmarks/botsort_side_by_side.py --output DIR                  # ours, then scores

The clip is ``benchmarks/camera_motion_video.py``'s: the PETS09-S2L1 video seen through a
480x360 window that shakes sinusoidally (up to 19 px/frame), 200 frames, its ground truth
and SORT's Faster R-CNN detections moved into the window (``--scores rescale``). Every
tracker gets the same detections; the camera motion comes from the clip's frames:

- ours: ByteTrack / OC-SORT and their calibrated UncertaintyTrack variants, with no CMC,
  the true warps, and the warps ``utrack_core.viz.camera_motion`` estimates from the frames
  (detection boxes masked); the rows "estimated + warp_uncertainty" of docs/camera_motion.md
  were run with git 556d8f5, whose trackers could add the warp's own covariance (it changed
  nothing and was removed);
- roboflow ``BoTSORTTracker`` (``trackers`` 2.6.1: IoU association, no appearance model)
  with its own CMC from the frames (``cmc_method="sparseOptFlow"``, its default) and with
  ``enable_cmc=False``; its constructor defaults otherwise, except ``frame_rate=30`` so its
  lost-track buffer is 30 frames like ours (the clip's 7 fps would cut it to 7).

The calibrated variants use covariances from a model fitted on the other ten MOT15 train
sequences (SORT's Faster R-CNN, PETS09-S2L1 left out), so nothing is fitted on the clip.
Scores: TrackEval MOT15 rules via ``utrack_core.eval``. Nothing is random or tuned.
``--part botsort`` runs in an environment with ``trackers`` (it skips with a message
without it) and writes ``DIR/out_botsort*/SYN.txt``; the default part scores every result
folder it finds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from _bench import SHARED, environment, missing_shared, print_environment, table
from camera_motion_video import FRAMES, HEIGHT, WIDTH, build

ROW_ORDER = [
    ("bytetrack", "none"), ("bytetrack", "true"), ("bytetrack", "est"),
    ("ut-bytetrack-calibrated", "none"), ("ut-bytetrack-calibrated", "est"),
    ("ocsort", "none"), ("ocsort", "true"), ("ocsort", "est"), ("ut-ocsort-calibrated", "est"),
    ("botsort", "none"), ("botsort", "own"),
]
CMC_NAMES = {"none": "none", "true": "true warps", "est": "estimated (utrack_core.viz.camera_motion)",
             "own": "its own (sparseOptFlow)"}


def _frames(root: Path) -> list[Path]:
    return sorted((root / "gt" / "SYN" / "img1").glob("*.png"))


def _ensure_clip(data: Path, root: Path) -> None:
    if len(_frames(root)) != FRAMES:
        build(data, root)


def _write_mot(path: Path, rows: list[tuple[int, int, np.ndarray, float]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as fh:
        for f, i, b, s in rows:
            fh.write(f"{f},{i},{b[0]:.2f},{b[1]:.2f},{b[2] - b[0]:.2f},{b[3] - b[1]:.2f},"
                     f"{s:.3f},-1,-1,-1\n")


# ------------------------------------------------------------------------- roboflow BoT-SORT
def run_botsort(data: Path, root: Path) -> None:
    try:
        import supervision as sv
        import trackers
    except ImportError:
        print("skipped: roboflow `trackers` is not installed (pip install trackers==2.6.1); "
              "the other rows need no such package")
        return
    from importlib.metadata import version

    import cv2

    from utrack_core.io import iter_frames, read_detections

    _ensure_clip(data, root)
    frames = _frames(root)
    for name, cmc in (("own", True), ("none", False)):
        tracker = trackers.BoTSORTTracker(frame_rate=30.0, enable_cmc=cmc)
        rows = []
        pairs = iter_frames(read_detections(root / "dets" / "SYN.txt", scores="rescale"),
                            1, FRAMES)
        for f, d in pairs:
            bgr = cv2.imread(str(frames[f - 1]))  # BoT-SORT takes BGR frames
            det = sv.Detections(xyxy=d.boxes.copy(), confidence=d.scores.copy(),
                                class_id=np.zeros(len(d), dtype=int))
            out = tracker.update(det, frame=bgr)
            for b, i, s in zip(out.xyxy, out.tracker_id, out.confidence, strict=True):
                if i >= 0:  # -1: not confirmed yet
                    rows.append((f, int(i) + 1, b, float(s)))
        _write_mot(root / f"out_botsort_{name}" / "SYN.txt", rows)
        print(f"BoTSORTTracker (trackers {version('trackers')}, enable_cmc={cmc}): "
              f"{len(rows)} rows")


# ------------------------------------------------------------------------------------ ours
def _estimate(root: Path) -> tuple[np.ndarray, np.ndarray]:
    """Warps (N, 2, 3) and their covariances (N, 4, 4), cached beside the clip."""
    cache = root / "est_covariances.npz"
    if cache.exists():
        z = np.load(cache)
        return z["warps"], z["covariances"]
    import cv2

    from utrack_core.io import read_detections
    from utrack_core.viz.camera_motion import estimate_camera_motion

    boxes = dict(read_detections(root / "dets" / "SYN.txt", scores="rescale"))
    frames = (cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB) for p in _frames(root))
    est = estimate_camera_motion(frames, (boxes[f].boxes if f in boxes else None
                                          for f in range(1, FRAMES + 1)))
    np.savez(cache, warps=est.warps, covariances=est.covariances, rms=est.rms,
             inliers=est.inliers)
    return est.warps, est.covariances


def _calibrated_detections(data: Path, root: Path) -> Path:
    """SYN's detections with covariances from a model fitted on MOT15 without PETS09-S2L1."""
    from utrack_core.cli import main

    out = root / "dets_calibrated" / "SYN.txt"
    if out.exists():
        return out
    model = root / "mot15_loo_pets09.model.json"
    mot15 = data / "MOT15"
    assert main(["calibrate", "fit", "--detections", str(mot15 / "detections" / "sort_frcnn"),
                 "--gt", str(mot15 / "train"), "--exclude", "PETS09-S2L1", "--scores",
                 "rescale", "--output", str(model), "--overwrite", "--quiet"]) == 0
    assert main(["calibrate", "apply", "--model", str(model), "--detections",
                 str(root / "dets" / "SYN.txt"), "--seqinfo",
                 str(root / "gt" / "SYN" / "seqinfo.ini"), "--scores", "rescale",
                 "--output", str(out), "--overwrite", "--quiet"]) == 0
    return out


def _config(name: str) -> object:
    from utrack_core.presets import baseline, uncertaintytrack

    base = name.split("-")[1] if name.startswith("ut-") else name
    return uncertaintytrack(base, variant="calibrated") if name.startswith("ut-") else baseline(base)


def run_ours(data: Path, root: Path) -> None:
    from utrack_core.io import iter_frames, read_detections, write_mot_results
    from utrack_core.io.gmc import read_gmc
    from utrack_core.io.runner import build_tracker

    warps, _ = _estimate(root)
    true = read_gmc(root / "true" / "GMC-SYN.txt")
    for name, cmc in ROW_ORDER:
        if name == "botsort":
            continue
        dets = (_calibrated_detections(data, root) if name.startswith("ut-")
                else root / "dets" / "SYN.txt")
        tracker = build_tracker(_config(name))

        def tracked(tracker=tracker, dets=dets, cmc=cmc):
            pairs = iter_frames(read_detections(dets, scores="rescale"), 1, FRAMES)
            for f, d in pairs:
                A = {"none": None, "true": true[f - 1]}.get(cmc, warps[f - 1])
                yield f, tracker.update(d, camera_motion=A)

        out = root / f"out_{name}_{cmc}" / "SYN.txt"
        out.parent.mkdir(parents=True, exist_ok=True)
        write_mot_results(out, tracked(), decimals=2, score_decimals=3)


def _warp_consistency(root: Path) -> str:
    """How well the LS covariance describes the estimate's real error (vs the true warps)."""
    from utrack_core.camera_motion import warp_points, warp_position_covariance
    from utrack_core.io.gmc import read_gmc

    warps, covs = _estimate(root)
    true = read_gmc(root / "true" / "GMC-SYN.txt")
    c = np.array([[WIDTH / 2, HEIGHT / 2]])
    nees, sd = [], []
    for k in range(1, FRAMES):
        e = (warp_points(c, warps[k]) - warp_points(c, true[k]))[0]
        S = warp_position_covariance(c, covs[k])[0]
        nees.append(float(e @ np.linalg.solve(S, e)))
        sd.append(float(np.sqrt(np.trace(S) / 2)))
    return (f"warp covariance at the centre: median std {np.median(sd):.3f} px per axis; "
            f"NEES of the real error (chi2(2) mean 2): mean {np.mean(nees):.1f}, "
            f"median {np.median(nees):.1f}")


def score(root: Path) -> None:
    from utrack_core import eval as ev

    rows = []
    for name, cmc in ROW_ORDER:
        folder = root / (f"out_botsort_{cmc}" if name == "botsort" else f"out_{name}_{cmc}")
        if not (folder / "SYN.txt").exists():
            print(f"no {folder}/SYN.txt: run --part botsort in an environment with "
                  "`trackers` first" if name == "botsort" else f"missing {folder}")
            continue
        s = ev.evaluate_mot_challenge(root / "gt", folder, sequences=["SYN"],
                                      benchmark="MOT15").combined
        label = "BoT-SORT (roboflow trackers)" if name == "botsort" else name
        rows.append([label, CMC_NAMES[cmc], f"{s.HOTA:.2f}", f"{s.AssA:.2f}", f"{s.DetA:.2f}",
                     f"{s.IDF1:.2f}", f"{s.MOTA:.2f}", s.IDs])
    print(table(["tracker", "camera motion", "HOTA", "AssA", "DetA", "IDF1", "MOTA", "IDs"],
                rows))
    print(_warp_consistency(root))
    (root / "scores.json").write_text(json.dumps({"rows": rows, "env": environment()}))


def _cli() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", type=Path, default=SHARED / "data")
    p.add_argument("--output", type=Path, required=True,
                   help="the clip, results and scores go here (reused when present)")
    p.add_argument("--part", choices=["botsort", "ours"], default="ours",
                   help="botsort: roboflow's tracker only (needs `trackers`); ours: our "
                   "trackers, then score every result present (needs trackeval)")
    args = p.parse_args()
    missing = missing_shared(args.data / "opencv-samples" / "vtest.avi",
                             args.data / "MOT15" / "train" / "PETS09-S2L1")
    if missing:
        sys.exit(missing)
    print_environment(environment())
    args.output.mkdir(parents=True, exist_ok=True)
    if args.part == "botsort":
        run_botsort(args.data, args.output)
        return
    _ensure_clip(args.data, args.output)
    run_ours(args.data, args.output)
    score(args.output)


if __name__ == "__main__":
    _cli()
