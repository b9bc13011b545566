"""benchmarks/offline_refinement.py --part reference: the figures docs/offline.md quotes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from ..conftest import shared_path

REPO = Path(__file__).resolve().parents[2]


def test_reference_part_reproduces_the_documented_figures(tmp_path):
    shared_path("reference", "bytetrack_plain")
    res = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "offline_refinement.py"), "--part",
         "reference", "--output", str(tmp_path)],
        capture_output=True, text=True, timeout=600, cwd=REPO, check=False,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    recs = {r["variant"]: r for r in json.loads((tmp_path / "reference.json").read_text())[
        "reference"]}
    assert recs["bytetrack_plain"]["switches"] == {
        "disjoint, gap <= max_gap + 1": 21, "disjoint, longer gap": 18, "overlapping": 223}
    assert recs["bytetrack_plain"]["links"] == {
        "same person": 10, "different people": 19, "unknown": 27}
    assert recs["ocsort_plain"]["switches"]["disjoint, gap <= max_gap + 1"] == 41
    assert recs["ocsort_plain"]["links"] == {
        "same person": 16, "different people": 36, "unknown": 26}
