"""benchmarks/covariance_informativeness.py runs end to end on tiny synthetic data."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.eval import half_split_range
from utrack_core.io import write_detections

from ..calibration.test_calibration import _write_sequence

REPO = Path(__file__).resolve().parents[2]


def test_informativeness_script_on_tiny_data(tmp_path):
    pytest.importorskip("probyolox")  # the script records the checkpoint's sha256
    rng = np.random.default_rng(0)
    for name in ("SEQ-A", "SEQ-B", "SEQ-C"):
        dets, gt = _write_sequence(tmp_path, name, 40, rng=rng)
    # a probabilistic detector whose covariance, not its score, tells the poorer boxes
    frames = []
    true = np.array([[40.0, 100.0, 80.0, 210.0], [180.0, 110.0, 225.0, 230.0]])
    for f in range(1, 41):
        std = np.array([1.0, 8.0])  # the second person's box is the poorer one
        boxes = true + rng.normal(0, 1, (2, 4)) * std[:, None] + [[f, 0, f, 0]]
        covs = np.stack([np.eye(4) * s**2 for s in std])
        frames.append((f, Detections(boxes=boxes, scores=[0.85, 0.85], covariances=covs)))
    pets_gt = tmp_path / "pets" / "SEQ-P"
    (pets_gt / "gt").mkdir(parents=True)
    (pets_gt / "seqinfo.ini").write_text(
        "[Sequence]\nname=SEQ-P\nframeRate=7\nseqLength=40\nimWidth=640\nimHeight=480\n"
    )
    (pets_gt / "gt" / "gt.txt").write_text(
        "".join(
            f"{f},{k + 1},{b[0] + f},{b[1]},{b[2] - b[0]},{b[3] - b[1]},1,-1,-1,-1\n"
            for f in range(1, 41)
            for k, b in enumerate(true)
        )
    )
    pets_dets = tmp_path / "pets.dets"
    write_detections(pets_dets, frames)
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "covariance_informativeness.py"),
         "--mot17-detections", str(dets), "--mot17-gt", str(gt), "--pets-gt", str(pets_gt),
         "--pets-detections", str(pets_dets), "--bins", "2", "--output", str(out)],
        capture_output=True, text=True, timeout=600, cwd=REPO,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "# command: " in proc.stdout and "numpy" in proc.stdout
    assert "MOT17 LOO pooled, learned" in proc.stdout and "PETS09 pets09-person" in proc.stdout
    doc = json.loads((out / "informativeness.json").read_text())
    loo = doc["results"]["mot17_loo"]
    assert {"SEQ-A learned", "SEQ-C constant", "pooled learned"} <= set(loo)
    first, last = half_split_range(40, "second_half")
    assert loo["pooled learned"]["n"] == 3 * 4 * (last - first + 1)  # 4 people per frame
    pets = doc["results"]["pets09"]
    assert doc["meta"]["pets09"]["gt_frames"] == [first, last]
    assert len(doc["meta"]["pets09"]["checkpoint_sha256"]) == 64
    # the poorer person's boxes (std 8 px) match less often at IoU 0.5 than the other's
    assert last - first + 1 < pets["n"] <= 2 * (last - first + 1)
    # one score for all: it ranks nothing, the covariances (looked up per box) do
    assert pets["auroc_unsure"] == 0.5
    assert pets["auroc_sigma"] > 0.75 and pets["binned_auroc_sigma"] == pets["auroc_sigma"]
