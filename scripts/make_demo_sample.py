"""Build the sample bundled with the package (src/utrack_core/data/sample/).

Contents, all derived from ../shared/data (MOT17, CC BY-NC-SA 3.0):
- MOT17-09-FRCNN val half (MOT17 half-val protocol: original frames 264-525, renumbered
  1-262): the YOLOX-X ablation detections with score >= 0.1 (MOTChallenge det format),
  the ground truth and seqinfo.ini;
- a covariance model fitted by `utrack calibrate` on the val halves of the OTHER six
  MOT17 train sequences (leave-one-out: nothing of MOT17-09 is seen by the fit).

Run from the repository root:  python scripts/make_demo_sample.py

``--fit-range-only`` leaves every file as it is and only (re)writes the model's ``fit_range``
(the domain check of ``utrack calibrate apply``) from the same fit data: a refit on another
NumPy/BLAS build can differ in the last bits of the coefficients, and the demo's numbers must
not change.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
from pathlib import Path

import numpy as np

from utrack_core.calibration import (
    FitRange,
    HeteroscedasticModel,
    MatchedDetections,
    collect_matches,
    find_sequences,
    fit_model,
    load_model,
)
from utrack_core.calibration.data import split_frames
from utrack_core.eval import sequence_length, slice_mot_file, write_half_split_gt

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "MOT17"
OUT = REPO / "src" / "utrack_core" / "data" / "sample"
SEQ = "MOT17-09-FRCNN"


def _fit_data(dets_dir: Path, gt_dir: Path) -> tuple[list[str], MatchedDetections]:
    """Leave-one-out fit data: val halves of the six sequences other than SEQ."""
    sources = [s for s in find_sequences(dets_dir, gt_dir) if s.name != SEQ]
    parts = [collect_matches(s, split_frames(s.gt_dir, "second_half")) for s in sources]
    return [s.name for s in sources], MatchedDetections.concatenate(parts)


def add_fit_range(dets_dir: Path, gt_dir: Path) -> int:
    """Write the fit range into the bundled model, its coefficients unchanged."""
    path = OUT / SEQ / "covariance_model.json"
    model = load_model(path)
    assert isinstance(model, HeteroscedasticModel)
    metadata = json.loads(path.read_text(encoding="utf-8"))["metadata"]
    names, data = _fit_data(dets_dir, gt_dir)
    if names != metadata["fitted_on"] or len(data) != metadata["matched_detections"]:
        print(f"{path}: fit data differ from the model's metadata", file=sys.stderr)
        return 1
    metadata["fit_range"] = "scripts/make_demo_sample.py --fit-range-only"
    model = dataclasses.replace(model, fit_range=FitRange.from_features(data.features))
    model.save(path, metadata=metadata)
    print(f"fit range of {len(data)} detections written to {path}")
    return 0


def main() -> int:
    if not SHARED.is_dir():
        print(f"needs {SHARED}", file=sys.stderr)
        return 1
    dets_dir = SHARED / "detections" / "yolox_x_ablation"
    gt_dir = SHARED / "train"
    if "--fit-range-only" in sys.argv[1:]:
        return add_fit_range(dets_dir, gt_dir)
    if OUT.exists():
        shutil.rmtree(OUT)
    (OUT / SEQ).mkdir(parents=True)
    # ground truth of the val half (+ seqinfo with the val-half length)
    tmp = OUT / "_gt"
    write_half_split_gt(gt_dir, tmp, split="second_half", sequences=[SEQ])
    shutil.copytree(tmp / SEQ, OUT / SEQ, dirs_exist_ok=True)
    shutil.rmtree(tmp)
    # detections of the val half, renumbered, score >= 0.1
    length = sequence_length(gt_dir / SEQ)
    det_tmp = OUT / "_det.txt"
    slice_mot_file(dets_dir / "MOT17-09-SDP.txt", det_tmp, num_frames=length, split="second_half")
    rows = np.loadtxt(det_tmp, delimiter=",", ndmin=2)
    rows = rows[rows[:, 6] >= 0.1]
    with open(OUT / SEQ / "det.txt", "w") as fh:
        for r in rows:
            fh.write(
                f"{int(r[0])},-1,{r[2]:.1f},{r[3]:.1f},{r[4]:.1f},{r[5]:.1f},{r[6]:.2f},-1,-1,-1\n"
            )
    det_tmp.unlink()
    # leave-one-out covariance model: val halves of the other six sequences
    names, data = _fit_data(dets_dir, gt_dir)
    model = fit_model(data.features, data.errors, data.boxes)
    model.save(
        OUT / SEQ / "covariance_model.json",
        metadata={
            "fitted_on": names,
            "split": "second-half",
            "matched_detections": len(data),
            "detector": "YOLOX-X ablation (ByteTrack), detections from corfyi/UCMCTrack",
            "made_by": "scripts/make_demo_sample.py",
        },
    )
    print(f"sample written to {OUT} ({len(rows)} detections; model on {len(data)} pairs)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
