"""The utrack command line, run as a subprocess (as a user would)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.io import read_detections, read_mot_results, write_detections

from ..conftest import shared_path

ENV = {**os.environ, "PYTHONWARNINGS": "error"}


def utrack(*args, check=True, timeout=300):
    proc = subprocess.run(
        [sys.executable, "-m", "utrack_core.cli", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
    )
    if check and proc.returncode != 0:
        raise AssertionError(
            f"exit {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
        )
    return proc


def _synthetic(path: Path, frames=30, with_cov=True):
    rng = np.random.default_rng(3)
    start = np.array([[50.0, 60.0, 90.0, 160.0], [300.0, 80.0, 340.0, 200.0]])
    pairs = []
    for f in range(1, frames + 1):
        boxes = start + np.array([2.0, 0.0, 2.0, 0.0]) * f + rng.normal(0, 0.5, size=(2, 4))
        covs = np.stack([np.diag([4.0, 4.0, 4.0, 4.0])] * 2) if with_cov else None
        pairs.append((f, Detections(boxes=boxes, scores=[0.9, 0.85], covariances=covs)))
    write_detections(path, pairs)


def test_help_lists_commands_and_examples():
    out = utrack("--help").stdout
    for cmd in ("track", "eval", "calibrate", "show", "demo"):
        assert cmd in out
    assert "examples:" in utrack("track", "--help").stdout


@pytest.mark.parametrize("tracker", ["bytetrack", "ocsort", "ut-bytetrack", "ut-ocsort"])
def test_track_file(tmp_path, tracker):
    det = tmp_path / "seq.txt"
    _synthetic(det)
    out = tmp_path / "res" / "seq.txt"
    proc = utrack(
        "track", "--tracker", tracker, "--detections", det, "--output", out, "--json", "--quiet"
    )
    summary = json.loads(proc.stdout)
    assert summary["sequences"]["seq"]["frames"] == 30
    rows = read_mot_results(out)
    ids = {int(i) for _, r in rows for i in r.ids}
    assert ids == {1, 2}  # two objects, two stable ids


def test_track_overrides_and_bad_keys(tmp_path):
    det = tmp_path / "seq.txt"
    _synthetic(det)
    ok = utrack(
        "track",
        "--tracker",
        "ut-ocsort",
        "--detections",
        det,
        "--output",
        tmp_path / "o.txt",
        "--set",
        "uncertainty.tau1=0.5",
        "--set",
        "min_hits=1",
        "--json",
        "--quiet",
    )
    cfg = json.loads(ok.stdout)["config"]
    assert cfg["uncertainty"]["tau1"] == 0.5 and cfg["min_hits"] == 1
    bad = utrack(
        "track",
        "--tracker",
        "bytetrack",
        "--detections",
        det,
        "--output",
        tmp_path / "x.txt",
        "--set",
        "no_such_key=1",
        check=False,
    )
    assert bad.returncode == 2
    assert "unknown ByteTrackConfig key 'no_such_key'" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    missing = utrack(
        "track",
        "--tracker",
        "bytetrack",
        "--detections",
        tmp_path / "nope.txt",
        "--output",
        tmp_path / "x.txt",
        check=False,
    )
    assert missing.returncode == 1 and "no such file" in missing.stderr


def test_track_reports_malformed_rows_with_file_and_line(tmp_path):
    det = tmp_path / "bad.txt"
    det.write_text("1,-1,10,10,20,20,0.9,-1,-1,-1\n2,-1,10,10,-5,20,0.9,-1,-1,-1\n")
    proc = utrack(
        "track",
        "--tracker",
        "bytetrack",
        "--detections",
        det,
        "--output",
        tmp_path / "o.txt",
        check=False,
    )
    assert proc.returncode == 1
    assert f"{det}:2:" in proc.stderr
    assert not (tmp_path / "o.txt").exists()  # nothing half-written


def test_track_folder_resumes_after_sigkill(tmp_path):
    dets = tmp_path / "dets"
    dets.mkdir()
    for k in range(6):
        _synthetic(dets / f"seq{k}.txt", frames=400)
    out = tmp_path / "out"
    ref = tmp_path / "ref"
    utrack("track", "--tracker", "ut-bytetrack", "--detections", dets, "--output", ref, "--quiet")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "utrack_core.cli",
            "track",
            "--tracker",
            "ut-bytetrack",
            "--detections",
            str(dets),
            "--output",
            str(out),
            "--quiet",
        ],
        env=ENV,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not (out.exists() and any(out.glob("seq*.txt"))):
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = sorted(p.name for p in out.glob("seq*.txt"))
    # every file present is complete (atomic writes); finish the run
    utrack("track", "--tracker", "ut-bytetrack", "--detections", dets, "--output", out, "--quiet")
    for k in range(6):
        assert (out / f"seq{k}.txt").read_bytes() == (ref / f"seq{k}.txt").read_bytes()
    assert len(done_before) <= 6
    # a SIGKILL may leave a stale temporary file (of a result or of the settings record,
    # utrack-run.json), never a partial file under a real name
    for stale in out.glob(".*"):
        assert stale.name.startswith((".seq", ".utrack-run.json.")), stale.name
        assert stale.name.endswith(".tmp"), stale.name


def test_eval_json_and_csv(tmp_path):
    gt = shared_path("reference", "gt_val_half")
    res = shared_path("reference", "bytetrack_plain")
    pytest.importorskip("trackeval")
    js, cs = tmp_path / "s.json", tmp_path / "s.csv"
    proc = utrack(
        "eval",
        "--gt",
        gt,
        "--results",
        res,
        "--sequences",
        "MOT17-09-FRCNN",
        "--json",
        js,
        "--csv",
        cs,
    )
    data = json.loads(js.read_text())
    c = data["combined"]
    assert set(c) >= {"HOTA", "DetA", "AssA", "MOTA", "IDF1", "FP", "FN", "IDs"}
    assert c["IDs"] == 14 and round(c["HOTA"], 2) == 65.35  # reference table, MOT17-09
    assert "MOT17-09-FRCNN" in data["sequences"]
    assert cs.read_text().splitlines()[0].startswith("sequence,")
    assert "COMBINED" in proc.stdout


def test_eval_compare_prints_a_paired_bootstrap(tmp_path):
    gt = shared_path("reference", "gt_val_half")
    byte = shared_path("reference", "bytetrack_plain")
    oc = shared_path("reference", "ocsort_plain")
    pytest.importorskip("trackeval")
    summary = json.loads(shared_path("reference", "trackeval_summary.json").read_text())
    seqs = ["MOT17-05-FRCNN", "MOT17-09-FRCNN"]
    js = tmp_path / "s.json"
    proc = utrack("eval", "--gt", gt, "--results", byte, "--compare", oc, "--sequences", *seqs,
                  "--bootstrap", "500", "--json", js)
    cmp_ = json.loads(js.read_text())["comparison"]
    ids = cmp_["metrics"]["IDs"]
    want = {s: summary["bytetrack_plain"][s]["IDSW"] - summary["ocsort_plain"][s]["IDSW"]
            for s in seqs}
    assert ids["per_sequence"] == pytest.approx(want)
    assert ids["difference"] == pytest.approx(sum(want.values()))
    assert ids["ci_low"] <= ids["difference"] <= ids["ci_high"]
    assert cmp_["n_resamples"] == 500 and cmp_["seed"] == 0
    assert 0.0 <= cmp_["metrics"]["HOTA"]["prob_better"] <= 1.0
    assert "paired bootstrap over sequences, 500 resamples" in proc.stdout
    assert "better on" in proc.stdout and "of 2" not in proc.stdout
    bad = utrack("eval", "--gt", gt, "--results", byte, "--compare", oc, "--sequences", *seqs,
                 "--bootstrap", "10", check=False)
    assert bad.returncode == 1 and "n_resamples must be an integer >= 100" in bad.stderr
    one = utrack("eval", "--gt", gt, "--results", byte, "--compare", oc, "--sequences", seqs[0],
                 check=False)
    assert one.returncode == 1 and "at least 2 sequences" in one.stderr


def test_eval_compare_needs_the_mot_format(tmp_path):
    proc = utrack("eval", "--format", "bdd100k", "--gt", tmp_path, "--results", tmp_path,
                  "--compare", tmp_path, check=False)
    assert proc.returncode == 1 and "--compare needs --format mot" in proc.stderr


def test_eval_missing_result_file(tmp_path):
    gt = shared_path("reference", "gt_val_half")
    pytest.importorskip("trackeval")
    (tmp_path / "empty").mkdir()
    proc = utrack("eval", "--gt", gt, "--results", tmp_path / "empty", check=False)
    assert proc.returncode == 1 and "utrack eval: error:" in proc.stderr


def test_calibrate_fit_apply_evaluate(tmp_path):
    data = shared_path("data", "MOT17")
    dets = data / "detections" / "yolox_x_ablation"
    model = tmp_path / "m.json"
    utrack(
        "calibrate",
        "fit",
        "--detections",
        dets,
        "--gt",
        data / "train",
        "--split",
        "first-half",
        "--exclude",
        "MOT17-02",
        "MOT17-04",
        "MOT17-10",
        "MOT17-11",
        "MOT17-13",
        "--output",
        model,
        "--quiet",
    )
    meta = json.loads(model.read_text())["metadata"]
    assert meta["sequences"] == ["MOT17-05-FRCNN", "MOT17-09-FRCNN"]
    out = tmp_path / "dets_cov.txt"
    utrack(
        "calibrate",
        "apply",
        "--model",
        model,
        "--detections",
        dets / "MOT17-09-SDP.txt",
        "--output",
        out,
        "--image-size",
        1920,
        1080,
        "--min-score",
        0.1,
        "--quiet",
    )
    frames = list(read_detections(out))
    assert len(frames) == 525 and all(d.covariances is not None for _, d in frames)
    ev = utrack(
        "calibrate",
        "evaluate",
        "--model",
        model,
        "--detections",
        dets,
        "--gt",
        data / "train",
        "--split",
        "second-half",
        "--exclude",
        "MOT17-02",
        "MOT17-04",
        "MOT17-05",
        "MOT17-10",
        "MOT17-11",
        "MOT17-13",
        "--json",
        "--quiet",
        "--samples",
        "20",
    )
    res = json.loads(ev.stdout)
    assert 0.5 < res["MOT17-09-FRCNN"]["coverage_95"] <= 1.0


def test_demo_runs_on_the_bundled_sample():
    pytest.importorskip("trackeval")
    proc = utrack("demo", "--json", "--quiet")
    data = json.loads(proc.stdout)
    assert set(data["scores"]) == {"bytetrack", "ut-bytetrack", "ut-bytetrack cal.", "ocsort",
                                   "ut-ocsort", "ut-ocsort cal."}  # fmt: skip
    # the baseline on this val half is the reference ByteTrack result (IDs 14, HOTA 65.35)
    assert data["scores"]["bytetrack"]["IDs"] == 14
    assert round(data["scores"]["bytetrack"]["HOTA"], 2) == 65.35


def test_track_and_eval_bdd100k(tmp_path):
    sample = shared_path("data", "BDD100K", "box_track_sample")
    pytest.importorskip("trackeval")
    out = tmp_path / "tracks.json"
    proc = utrack(
        "track",
        "--format",
        "bdd100k",
        "--dataset",
        "bdd100k",
        "--tracker",
        "bytetrack",
        "--detections",
        sample / "track_predictions.json",
        "--output",
        out,
        "--json",
        "--quiet",
    )
    (video,) = json.loads(proc.stdout)["videos"].values()
    assert video["frames"] == 202 and video["rows"] > 1000
    records = json.loads(out.read_text())
    assert {r["videoName"] for r in records} == {"b1c66a42-6f7d68ca"}
    ev = utrack(
        "eval",
        "--format",
        "bdd100k",
        "--gt",
        sample / "track_sample_anns.json",
        "--results",
        out,
        "--print-json",
        "--quiet",
    )
    data = json.loads(ev.stdout)
    assert set(data["per_class"]) >= {"pedestrian", "car"}
    assert 0 < data["combined"]["MOTA"] < 100  # the class mean (mMOTA)
