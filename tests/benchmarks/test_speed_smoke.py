"""Smoke run of benchmarks/speed.py: it runs with our package only and writes its report.

Only the structure of the output is checked; no timing is asserted.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BACKENDS = ["numpy"] + (["numba"] if importlib.util.find_spec("numba") else [])
OURS = {
    f"utrack {t} [{b}]"
    for t in ("ByteTrack", "UT-ByteTrack", "UT-ByteTrack-cal", "OC-SORT", "UT-OC-SORT")
    for b in BACKENDS
} | {"utrack ByteTrack [numpy, NumPy-only solver]"}


def test_speed_quick_writes_a_complete_report(tmp_path):
    out = tmp_path / "speed.json"
    res = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "speed.py"), "--quick", "--ours-only",
         "--output", str(out)],
        capture_output=True, text=True, timeout=300, cwd=REPO, check=False,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    for line in ("command:", "versions:", "seed:", "import utrack_core:", "Targets:"):
        assert line in res.stdout
    report = json.loads(out.read_text())
    for key in ("command", "config", "environment", "import_time", "startup", "results", "per_n",
                "profile_ms", "targets", "uncertainty_extra_ms", "skipped"):
        assert key in report
    env = report["environment"]
    assert {"python", "numpy"} <= set(env["versions"]) and env["cpu_count"] >= 1
    assert report["config"]["n"] == [10, 50] and report["config"]["seed"] == 0
    rows = report["results"]
    assert {r["tracker"] for r in rows} == OURS
    for r in rows:
        assert not r["error"], r
        assert r["ms_per_frame"] > 0 and r["fps"] > 0 and r["timed_frames"] > 0
        for key in ("vs_fastest_same_algorithm_peer", "vs_fastest_peer", "median_frame_ms"):
            assert key in r
    assert report["import_time"]["heavy_modules_loaded"] == []
    assert report["import_time"]["own_ms"] > 0
    for n in ("10", "50"):
        per = report["per_n"][n]
        assert set(per["empty_frame_ms"]) == OURS
        assert per["detections_construction_ms"]["with_covariances"] > 0
        for name in OURS:
            prof = report["profile_ms"][n][name]
            assert set(prof) == {
                "predict", "costs", "matching", "update", "ellipses", "other", "total"
            }
            assert prof["total"] > 0
    assert out.with_suffix(".csv").read_text().startswith("tracker,family,ours,n,ms_per_frame")
