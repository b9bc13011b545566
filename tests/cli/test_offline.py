"""``utrack track --offline`` / ``--offline-steps`` and ``utrack refine``: what they write, and
one test per mistake message."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from utrack_core.io import read_mot_results

from .test_conventions import det_file, one_error_line, run


def gap_det_file(path: Path) -> Path:
    """Two people walking; the first is missed in frames 12-15."""
    det_file(path, range(1, 31))
    rows = [r for r in path.read_text().splitlines()
            if not (12 <= int(r.split(",")[0]) <= 15 and r.split(",")[2].startswith("1"))]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_without_offline_the_output_is_unchanged(tmp_path, capsys):
    dets = gap_det_file(tmp_path / "MOT17-09.txt")
    args = ["track", "--tracker", "bytetrack", "--detections", dets, "--quiet"]
    assert run(capsys, *args, "--output", tmp_path / "a.txt")[0] == 0
    from utrack_core.io.runner import build_tracker, track_file
    from utrack_core.presets import baseline

    track_file(build_tracker(baseline("bytetrack")), dets, tmp_path / "b.txt", decimals=1,
               score_decimals=2)
    assert (tmp_path / "a.txt").read_bytes() == (tmp_path / "b.txt").read_bytes()


@pytest.mark.parametrize("flags", [["--offline"], ["--offline-steps", "interpolate"],
                                   ["--offline-steps", "stitch,smooth"]])
def test_offline_fills_the_missed_frames(tmp_path, capsys, flags):
    dets = gap_det_file(tmp_path / "MOT17-09.txt")
    base = ["track", "--tracker", "bytetrack", "--detections", dets, "--quiet"]
    assert run(capsys, *base, "--output", tmp_path / "plain.txt")[0] == 0
    assert run(capsys, *base, "--output", tmp_path / "off.txt", *flags)[0] == 0
    plain = dict(read_mot_results(tmp_path / "plain.txt"))
    off = dict(read_mot_results(tmp_path / "off.txt"))
    assert sum(len(a.ids) for a in off.values()) > sum(len(a.ids) for a in plain.values())
    for f in (12, 13, 14, 15):  # the missed person is back in the output, one id per person
        assert len(off[f].ids) == 2
    ids = {int(i) for a in off.values() for i in a.ids}
    assert len(ids) == 2
    # the filled box lies on the person's path (x = 100 + 2 f, the ByteTrack posterior)
    k = int(np.argmin(off[13].boxes[:, 0]))
    assert abs(off[13].boxes[k, 0] - 126.0) < 2.0


@pytest.mark.parametrize(
    ("steps", "message"),
    [
        ("stich", r"--offline-steps: unknown offline step 'stich'; did you mean 'stitch'\?"),
        ("smooth,stitch", r"--offline-steps: offline steps 'smooth,stitch' out of order: they "
                          r"run as stitch,interpolate,smooth"),
        ("stitch,stitch", r"--offline-steps: offline step listed twice in 'stitch,stitch'"),
        ("", r"--offline-steps: unknown offline step ''"),
    ],
)
def test_offline_steps_mistakes(tmp_path, capsys, steps, message):
    dets = det_file(tmp_path / "MOT17-09.txt", range(1, 5))
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", dets,
                       "--output", tmp_path / "o.txt", "--offline-steps", steps)
    assert code == 2
    assert __import__("re").search(message, one_error_line(err, "track"))
    assert not (tmp_path / "o.txt").exists()


def test_offline_with_bdd100k_is_refused(tmp_path, capsys):
    src = tmp_path / "d.json"
    src.write_text("[]")
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--format", "bdd100k",
                       "--detections", src, "--output", tmp_path / "o.json", "--offline")
    assert code == 2
    assert "--offline refines MOT result files; --format bdd100k has none" in one_error_line(
        err, "track")


# ------------------------------------------------------------------------------ utrack refine
def tracked(tmp_path: Path, capsys) -> Path:
    dets = gap_det_file(tmp_path / "dets" / "MOT17-09.txt")
    out = tmp_path / "res" / "MOT17-09.txt"
    assert run(capsys, "track", "--tracker", "bytetrack", "--detections", dets, "--output", out,
               "--quiet", "--decimals", "full")[0] == 0
    return out


def test_refine_equals_track_offline_from_the_written_file(tmp_path, capsys):
    res = tracked(tmp_path, capsys)
    dets = tmp_path / "dets" / "MOT17-09.txt"
    assert run(capsys, "track", "--tracker", "bytetrack", "--detections", dets, "--output",
               tmp_path / "off.txt", "--offline-steps", "interpolate", "--quiet")[0] == 0
    code, _, err = run(capsys, "refine", "--results", res.parent, "--output", tmp_path / "ref",
                       "--steps", "interpolate")
    assert code == 0, err
    assert "MOT17-09.txt: " in err and "(interpolate)" in err
    assert (tmp_path / "ref" / "MOT17-09.txt").read_text() == (tmp_path / "off.txt").read_text()


def test_refine_native_keeps_covariances(tmp_path, capsys):
    from utrack_core.refine.native import read_track_results

    res = tracked(tmp_path, capsys)
    out = tmp_path / "ref.txt"
    assert run(capsys, "refine", "--results", res, "--output", out, "--steps", "smooth",
               "--format", "native", "--quiet")[0] == 0
    back = read_track_results(out)
    assert back.covariances is not None and len(back) == 30 * 2
    assert (back.covariances[:, [0, 1, 2, 3], [0, 1, 2, 3]] > 0).all()
    assert sorted(back.frames[back.origin == 1].tolist()) == [12, 13, 14, 15]


@pytest.mark.parametrize(
    ("make", "argv", "message"),
    [
        (lambda p: p / "missing.txt", [], r"--results .*missing.txt: no such file or folder"),
        (lambda p: (p / "empty").mkdir() or p / "empty", [],
         r"--results .*empty: no <seq>.txt result files in this folder"),
        (lambda p: p / "res" / "MOT17-09.txt", ["--steps", "smoth"],
         r"--steps: unknown offline step 'smoth'; did you mean 'smooth'\?"),
    ],
)
def test_refine_mistakes(tmp_path, capsys, make, argv, message):
    tracked(tmp_path, capsys)
    code, _, err = run(capsys, "refine", "--results", make(tmp_path), "--output",
                       tmp_path / "o.txt", *argv)
    assert code in (1, 2)
    assert __import__("re").search(message, one_error_line(err, "refine")), err
    assert not (tmp_path / "o.txt").exists()


def test_refine_refuses_to_overwrite_and_bad_rows(tmp_path, capsys):
    res = tracked(tmp_path, capsys)
    code, _, err = run(capsys, "refine", "--results", res, "--output", res)
    assert code == 1
    assert "exists; pass --overwrite to replace it" in one_error_line(err, "refine")
    bad = tmp_path / "bad.txt"
    bad.write_text("1,1,10,20,30,40,0.9,-1,-1,-1\n2,1,10,20,-30,40,0.9,-1,-1,-1\n")
    code, _, err = run(capsys, "refine", "--results", bad, "--output", tmp_path / "o.txt")
    assert code == 1
    assert one_error_line(err, "refine").startswith(f"utrack refine: error: {bad}:2: ")
    assert not (tmp_path / "o.txt").exists()
