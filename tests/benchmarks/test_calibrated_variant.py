"""benchmarks/calibrated_variant.py: the identity-switch anatomy on a hand-built scene."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np

from utrack_core import Detections
from utrack_core.io import write_detections
from utrack_core.presets import baseline

REPO = Path(__file__).resolve().parents[2]


def _bench():
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        return importlib.import_module("calibrated_variant")
    finally:
        sys.path.pop(0)


def _scene(tmp_path: Path) -> tuple[Path, Path]:
    """Person 1 walks right, is hidden on frames 8-12 and reappears 300 px further on
    (no overlap with where it was: a new track is born); person 2 stands still."""
    n = 20
    seq = tmp_path / "gt" / "SEQ"
    (seq / "gt").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text(
        f"[Sequence]\nname=SEQ\nframeRate=30\nseqLength={n}\nimWidth=1920\nimHeight=1080\n"
    )
    rows, frames = [], []
    for f in range(1, n + 1):
        x = 100.0 + 2 * f + (300.0 if f >= 13 else 0.0)
        walker = np.array([x, 100.0, x + 50.0, 250.0])
        still = np.array([900.0, 500.0, 950.0, 650.0])
        for pid, b in ((1, walker), (2, still)):
            rows.append(f"{f},{pid},{b[0]},{b[1]},{b[2] - b[0]},{b[3] - b[1]},1,1,1\n")
        boxes = [still] if 8 <= f <= 12 else [walker, still]
        frames.append((f, Detections(boxes=np.array(boxes), scores=[0.9] * len(boxes))))
    (seq / "gt" / "gt.txt").write_text("".join(rows))
    dets = tmp_path / "dets"
    dets.mkdir()
    write_detections(dets / "SEQ.txt", frames)
    return dets, tmp_path / "gt"


def test_switch_after_an_occlusion_to_a_new_track(tmp_path):
    dets, gt = _scene(tmp_path)
    kinds = _bench()._switch_anatomy(baseline("bytetrack"), dets, gt, ["SEQ"])
    assert kinds == {
        "after the person went unmatched, to an id born <= 5 frames ago, old id not output": 1
    }


def test_a_continuous_walk_has_no_switch(tmp_path):
    dets, gt = _scene(tmp_path)
    walk = []
    for f in range(1, 21):
        b = np.array([[100.0 + 2 * f, 100.0, 150.0 + 2 * f, 250.0], [900, 500, 950, 650]])
        walk.append((f, Detections(boxes=b, scores=[0.9, 0.9])))
    write_detections(dets / "SEQ.txt", walk)
    rows = [f"{f},{p + 1},{b[0]},{b[1]},{b[2] - b[0]},{b[3] - b[1]},1,1,1\n"
            for f, d in walk for p, b in enumerate(d.boxes)]
    (gt / "SEQ" / "gt" / "gt.txt").write_text("".join(rows))
    assert _bench()._switch_anatomy(baseline("bytetrack"), dets, gt, ["SEQ"]) == {}
