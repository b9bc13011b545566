"""The ablation benchmark runs end to end (on the bundled sample, so CI can afford it)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from utrack_core.calibration import apply_model, load_model
from utrack_core.cli.demo import sample_dir

REPO = Path(__file__).resolve().parents[2]


def _ablation(tmp_path, *extra):
    """Run benchmarks/ablation.py on the bundled sample; return (stdout, output folder)."""
    pytest.importorskip("trackeval")
    src = sample_dir()
    dets = tmp_path / "dets"
    dets.mkdir()
    apply_model(
        load_model(src / "covariance_model.json"),
        src / "det.txt",
        dets / f"{src.name}.txt",
        (1920.0, 1080.0),
    )
    gt = tmp_path / "gt"
    (gt / src.name / "gt").mkdir(parents=True)
    (gt / src.name / "seqinfo.ini").write_bytes((src / "seqinfo.ini").read_bytes())
    (gt / src.name / "gt" / "gt.txt").write_bytes((src / "gt" / "gt.txt").read_bytes())
    out = tmp_path / "out"
    proc = subprocess.run(
        [
            sys.executable,
            str(REPO / "benchmarks" / "ablation.py"),
            "--detections",
            str(dets),
            "--gt",
            str(gt),
            "--output",
            str(out),
            "--no-extra",
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout, out


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    pytest.importorskip("trackeval")
    return _ablation(tmp_path_factory.mktemp("serial"))


def test_ablation_script_on_the_bundled_sample(serial_run):
    stdout, out = serial_run
    assert "# command:" in stdout  # reproducibility header
    with (out / "table5.csv").open() as fh:
        rows = list(csv.reader(fh))
    labels = [r[1] for r in rows[1:]]
    assert labels[:5] == [
        "baseline",
        "+ KF covariance",
        "+ ellipse filter",
        "+ relaxation",
        "+ greedy (UncertaintyTrack)",
    ]
    assert len(rows) == 1 + 2 * 5  # ByteTrack and OC-SORT
    data = json.loads((out / "results.json").read_text())
    base = data["results"]["bytetrack"][0]
    assert base["IDs"] == 14 and round(base["HOTA"], 2) == 65.35  # reference ByteTrack on MOT17-09
    full = data["results"]["bytetrack"][4]
    assert full["config"]["uncertainty"]["greedy_matching"] is True
    assert (out / "table1.csv").is_file()


def test_ablation_with_workers_gives_the_serial_tables(tmp_path, serial_run):
    _, serial = serial_run
    _, out = _ablation(tmp_path, "--workers", "2")
    for name in ("table1.csv", "table5.csv"):
        assert (out / name).read_text() == (serial / name).read_text()
