"""``utrack track --workers N``: byte-identical to serial, failures by name, killed workers.

Ray (``--ray``) is tested in tests/parallel/.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ..conftest import shared_path
from .test_cli import ENV, _synthetic, utrack


def _folder(root: Path, n: int, frames: int) -> Path:
    dets = root / "dets"
    dets.mkdir()
    for k in range(n):
        _synthetic(dets / f"seq{k}.txt", frames=frames + 7 * k)
    return dets


def _track(dets: Path, out: Path, *extra: object, check: bool = True):
    return utrack(
        "track", "--tracker", "ut-bytetrack", "--detections", dets, "--output", out,
        "--quiet", *extra, check=check,
    )  # fmt: skip


def _same_files(a: Path, b: Path) -> None:
    names = sorted(p.name for p in a.glob("*.txt"))
    assert names == sorted(p.name for p in b.glob("*.txt")) and names
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


def test_workers_write_the_serial_bytes(tmp_path):
    dets = _folder(tmp_path, 4, 60)
    serial = json.loads(_track(dets, tmp_path / "s", "--json").stdout)
    parallel = json.loads(_track(dets, tmp_path / "w", "--workers", "2", "--json").stdout)
    _same_files(tmp_path / "s", tmp_path / "w")
    assert list(parallel["sequences"]) == [f"seq{k}" for k in range(4)]  # folder order
    for name, entry in serial["sequences"].items():
        other = parallel["sequences"][name]
        for key in ("frames", "rows", "input_detections", "frame_range"):
            assert entry[key] == other[key]
    # a rerun resumes: every file exists, so nothing is tracked again
    again = json.loads(_track(dets, tmp_path / "w", "--workers", "2", "--json").stdout)
    assert {e["skipped"] for e in again["sequences"].values()} == {
        "finished with the same settings and input"
    }


def test_a_failing_sequence_is_named_and_the_others_are_written(tmp_path):
    dets = _folder(tmp_path, 3, 40)
    (dets / "seq1.txt").write_text("1,-1,10,10,5,5,0.9,-1,-1,-1\nnot,a,row\n")
    proc = _track(dets, tmp_path / "w", "--workers", "2", check=False)
    assert proc.returncode == 1
    assert "1 of 3 sequence(s) failed" in proc.stderr
    assert f"seq1: {dets / 'seq1.txt'}:2:" in proc.stderr  # name, then file:line
    assert sorted(p.name for p in (tmp_path / "w").glob("*.txt")) == ["seq0.txt", "seq2.txt"]
    _track(dets, tmp_path / "s", check=False)  # serial: the same outcome
    _same_files(tmp_path / "s", tmp_path / "w")


def test_workers_are_checked():
    proc = utrack("track", "--tracker", "bytetrack", "--detections", "x", "--output", "y",
                  "--workers", "0", check=False)  # fmt: skip
    assert proc.returncode == 2 and "expected an integer >= 1, got 0" in proc.stderr


def _spawned_workers(parent: int) -> list[int]:
    """Pids of the multiprocessing workers (not the resource tracker) of `parent`."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            cmdline = (stat.parent / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == parent and b"spawn_main" in cmdline:
            pids.append(int(stat.parent.name))
    return pids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="finds workers through /proc")
def test_a_killed_worker_then_a_rerun_gives_the_serial_files(tmp_path):
    # Long enough sequences (~0.4 s of tracking each) that the kill, made as soon as the
    # first file appears, lands while others are in flight even on a loaded machine.
    dets = _folder(tmp_path, 6, 2000)
    _track(dets, tmp_path / "s")
    out = tmp_path / "w"
    args = ["track", "--tracker", "ut-bytetrack", "--detections", dets, "--output", out,
            "--quiet", "--workers", "2"]  # fmt: skip
    proc = subprocess.Popen(
        [sys.executable, "-m", "utrack_core.cli", *map(str, args)],
        env=ENV,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    killed = None
    while time.time() < deadline and killed is None and proc.poll() is None:
        workers = _spawned_workers(proc.pid)
        if out.is_dir() and any(out.glob("seq*.txt")) and workers:
            killed = workers[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.02)
    _, stderr = proc.communicate(timeout=300)
    assert killed is not None, "no worker to kill: the run ended too early"
    assert proc.returncode == 1, stderr
    assert "worker process died" in stderr and "sequence(s) failed" in stderr
    # every file present is complete (atomic writes); a killed task's file may exist
    # (killed after its write, before it returned), the rerun then skips it
    _track(dets, out, "--workers", "2")  # resumes: only the missing ones
    _same_files(tmp_path / "s", out)


def test_eval_with_workers_gives_the_serial_scores(tmp_path):
    pytest.importorskip("trackeval")
    gt = shared_path("reference", "gt_val_half")
    res = shared_path("reference", "bytetrack_plain")
    seqs = ["MOT17-05-FRCNN", "MOT17-09-FRCNN"]
    common = ["eval", "--gt", gt, "--results", res, "--sequences", *seqs, "--quiet"]
    utrack(*common, "--json", tmp_path / "s.json")
    utrack(*common, "--json", tmp_path / "w.json", "--workers", "2")
    serial, parallel = (json.loads((tmp_path / n).read_text()) for n in ("s.json", "w.json"))
    assert serial == parallel
    assert sorted(serial["sequences"]) == seqs
    # a bad sequence is named (a frame beyond seqLength; found before any worker starts)
    bad = tmp_path / "bad"
    bad.mkdir()
    for s in seqs:
        (bad / f"{s}.txt").write_bytes((res / f"{s}.txt").read_bytes())
    with (bad / "MOT17-09-FRCNN.txt").open("a") as fh:
        fh.write("9999,1,10,10,20,20,0.9,-1,-1,-1\n")
    proc = utrack(*common[:4], bad, *common[5:], "--workers", "2", check=False)
    assert proc.returncode == 1
    assert "MOT17-09-FRCNN.txt: has frame 9999" in proc.stderr
