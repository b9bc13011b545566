"""Records written by a command name the words of *this* invocation, also in-process."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import numpy as np
import pytest

from utrack_core.cli import main


def _write_sequence(root: Path) -> tuple[Path, Path]:
    """One tiny MOTChallenge sequence: detections near the ground truth, seqinfo.ini."""
    rng = np.random.default_rng(0)
    seq = root / "gt" / "SEQ-01"
    (seq / "gt").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text(
        "[Sequence]\nname=SEQ-01\nframeRate=30\nseqLength=40\nimWidth=640\nimHeight=480\n"
    )
    gt_rows, det_rows = [], []
    for f in range(1, 41):
        for tid in range(1, 7):
            x, y = 40.0 + 80 * tid + 2 * f, 100.0 + 10 * tid
            w, h = 40.0, 100.0
            gt_rows.append(f"{f},{tid},{x},{y},{w},{h},1,1,1")
            dx, dy = rng.normal(0, 3, 2)
            det_rows.append(f"{f},-1,{x + dx:.2f},{y + dy:.2f},{w},{h},0.9,-1,-1,-1")
    (seq / "gt" / "gt.txt").write_text("\n".join(gt_rows) + "\n")
    dets = root / "dets"
    dets.mkdir()
    (dets / "SEQ-01.txt").write_text("\n".join(det_rows) + "\n")
    return dets, root / "gt"


def test_calibrate_fit_records_its_own_command_in_process(tmp_path, monkeypatch):
    dets, gt = _write_sequence(tmp_path)
    monkeypatch.setattr(sys, "argv", ["pytest", "-q", "something", "else"])  # not ours
    out = tmp_path / "model.json"
    argv = ["calibrate", "fit", "--detections", str(dets / "SEQ-01.txt"), "--gt", str(gt),
            "--kind", "constant", "--output", str(out)]
    code = main(argv)
    if code != 0:
        pytest.fail(f"calibrate fit failed with {code}")
    meta = json.loads(out.read_text())["metadata"]
    assert meta["command"] == "utrack " + shlex.join(argv)  # not the runner's sys.argv
