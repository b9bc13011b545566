"""Smoke run of benchmarks/revision_ab.py on the stream: HEAD against the working tree.

Only the structure of the report is checked (and that one revision's output agrees with
itself); no timing is asserted.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def test_revision_ab_compares_two_trees(tmp_path):
    if subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True,
                      check=False).returncode != 0:
        pytest.skip("not a git checkout: revision_ab.py exports a revision with git archive")
    res = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "revision_ab.py"), "--base", "HEAD",
         "--rounds", "1", "--data", "stream", "--solver", "numpy", "--n", "10"],
        capture_output=True, text=True, timeout=300, cwd=tmp_path, check=False,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert "# command:" in res.stdout and "# base: HEAD" in res.stdout
    rows = [line.split() for line in res.stdout.splitlines() if line.startswith("stream N=10")]
    assert len(rows) == 1
    frames, base_ms, new_ms = int(rows[0][3]), float(rows[0][4]), float(rows[0][5])
    assert frames == 300 and base_ms > 0 and new_ms > 0
    # The working tree may differ from HEAD while one edits; on a clean checkout (CI) the
    # two are the same code and must give the same digest.
    dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "src"],
                           capture_output=True, text=True, check=True).stdout.strip()
    if not dirty:
        assert rows[0][-1] == "identical"
