"""Issue #27: ``utrack track --offline --camera-motion`` and ``utrack refine --camera-motion``.

Real files in ``tmp_path``, ``main(argv)`` in-process. A still person seen by a camera that
pans 20 px a frame while the detector misses the person: the camera-aware fill follows the
pan; ``utrack refine`` of the written tracks equals ``track --offline`` (half splits
included); every mistake exits non-zero with one line naming the file, line or option.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from utrack_core.io import read_mot_results
from utrack_core.io.gmc import write_gmc

from .test_conventions import one_error_line, run, seqinfo

N = 40
PAN = -20.0  # px per frame, into frames 12-15 (the missed ones) and 32-35
MISSED = range(12, 16)


def shift() -> np.ndarray:
    """x translation of frame 1's pixels in each frame (index f - 1)."""
    return np.cumsum(warps()[:, 0, 2])


def warps() -> np.ndarray:
    w = np.tile(np.eye(2, 3), (N, 1, 1))
    w[[*range(11, 15), *range(31, 35)], 0, 2] = PAN
    return w


def scene(tmp_path: Path, name: str = "MOT17-05") -> tuple[Path, Path]:
    """A det file (two still people, the first missed in MISSED) and its GMC file."""
    x = shift()
    rows = []
    for f in range(1, N + 1):
        for k, x0 in enumerate((300.0, 600.0)):
            if k == 0 and f in MISSED:
                continue
            rows.append(f"{f},-1,{x0 + x[f - 1]:.2f},{100.0 + k},40,100,0.9")
    dets = tmp_path / "dets" / f"{name}.txt"
    dets.parent.mkdir(parents=True, exist_ok=True)
    dets.write_text("\n".join(rows) + "\n")
    gmc = tmp_path / "gmc" / f"GMC-{name}.txt"
    gmc.parent.mkdir(parents=True, exist_ok=True)
    write_gmc(gmc, warps())
    return dets, gmc


def track(capsys, dets: Path, out: Path, *flags: object) -> None:
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", dets,
                       "--output", out, "--quiet", *flags)
    assert code == 0, err


def first_person_x(path: Path, frame: int) -> float:
    rows = dict(read_mot_results(path))[frame]
    return float(rows.boxes[:, 0].min())


@pytest.mark.parametrize("steps", ["interpolate", "smooth"])
def test_track_offline_follows_the_camera(tmp_path, capsys, steps):
    dets, gmc = scene(tmp_path)
    track(capsys, dets, tmp_path / "aware.txt", "--camera-motion", gmc, "--offline-steps", steps,
          "--decimals", "full")
    x = shift()
    for f in MISSED:  # the still person, where the panning camera sees it
        assert abs(first_person_x(tmp_path / "aware.txt", f) - (300 + x[f - 1])) < 1.0
    # the same tracks refined in image pixels (no --camera-motion) cut the corner
    track(capsys, dets, tmp_path / "res.txt", "--camera-motion", gmc, "--decimals", "full")
    code, _, err = run(capsys, "refine", "--results", tmp_path / "res.txt", "--output",
                       tmp_path / "plain.txt", "--steps", steps, "--quiet")
    assert code == 0, err
    assert abs(first_person_x(tmp_path / "plain.txt", 13) - (300 + x[12])) > 5.0


def test_refine_with_camera_motion_equals_track_offline(tmp_path, capsys):
    dets, gmc = scene(tmp_path)
    track(capsys, dets, tmp_path / "off.txt", "--camera-motion", gmc, "--offline")
    track(capsys, dets, tmp_path / "res" / "MOT17-05.txt", "--camera-motion", gmc,
          "--decimals", "full")
    code, _, err = run(capsys, "refine", "--results", tmp_path / "res", "--output",
                       tmp_path / "ref", "--camera-motion", gmc.parent, "--quiet")
    assert code == 0, err
    assert (tmp_path / "ref" / "MOT17-05.txt").read_text() == (tmp_path / "off.txt").read_text()


def test_refine_half_split_uses_the_split_lines(tmp_path, capsys):
    # the second half starts at frame 22 (n = 40): result frame 1 is entered with line 21
    dets, gmc = scene(tmp_path, "MOT17-05-FRCNN")
    gt = tmp_path / "gt"
    seqinfo(gt, "MOT17-05-FRCNN", N)
    split = ["--gt", gt, "--split", "second-half", "--camera-motion", gmc.parent]
    track(capsys, dets, tmp_path / "off.txt", *split, "--offline")
    track(capsys, dets, tmp_path / "res" / "MOT17-05-FRCNN.txt", *split, "--decimals", "full")
    code, _, err = run(capsys, "refine", "--results", tmp_path / "res", "--output",
                       tmp_path / "ref", *split, "--quiet")
    assert code == 0, err
    refined = (tmp_path / "ref" / "MOT17-05-FRCNN.txt").read_text()
    assert refined == (tmp_path / "off.txt").read_text()
    # refined without --split, the same file's lines would be those of frames 1-19: different
    code, _, err = run(capsys, "refine", "--results", tmp_path / "res", "--output",
                       tmp_path / "wrong", "--camera-motion", gmc.parent, "--quiet")
    assert code == 0, err
    assert (tmp_path / "wrong" / "MOT17-05-FRCNN.txt").read_text() != refined


def test_track_offline_with_innovations_warns(tmp_path, capsys):
    dets, _ = scene(tmp_path)
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", dets,
                       "--output", tmp_path / "o.txt", "--camera-motion", "innovations",
                       "--offline", "--quiet")
    assert code == 0
    assert ("warning: --offline with --camera-motion innovations: the offline steps work in "
            "image pixels") in err


def _bad_gmc(tmp_path: Path) -> Path:
    path = tmp_path / "gmc" / "GMC-MOT17-05.txt"
    lines = path.read_text().splitlines()
    lines[6] = "6\tnan\t0\t0\t0\t1\t0\t"
    path.write_text("\n".join(lines) + "\n")
    return path


def _short_gmc(tmp_path: Path) -> Path:
    path = tmp_path / "short" / "GMC-MOT17-05.txt"
    path.parent.mkdir()
    write_gmc(path, warps()[:25])
    return path


@pytest.mark.parametrize(
    ("argv", "code", "message"),
    [
        (lambda p: ["--camera-motion", "innovations"], 2,
         r"--camera-motion innovations: utrack refine has no tracker matches to estimate it "
         r"from; give the GMC file \(or folder\) the tracks were tracked with"),
        (lambda p: ["--camera-motion", p / "nope.txt"], 1,
         r"--camera-motion .*nope.txt: no such file or folder"),
        (lambda p: ["--camera-motion", p / "gmc", "--split", "second-half"], 2,
         r"--split needs --gt \(the folder of <seq>/seqinfo.ini\)"),
        (lambda p: ["--gt", p / "gt", "--split", "second-half"], 2,
         r"--split only places the --camera-motion lines; give --camera-motion too"),
        (lambda p: ["--camera-motion", p / "gmc", "--gt", p / "nogt"], 1,
         r"--gt .*nogt: not a folder"),
        (lambda p: ["--camera-motion", p / "gmc", "--gt", p / "gt_other"], 1,
         r"gt_other/MOT17-05/seqinfo.ini: missing, needed for the --camera-motion lines of "
         r".*MOT17-05.txt"),
        (lambda p: ["--camera-motion", _bad_gmc(p)], 1,
         r"--camera-motion: .*GMC-MOT17-05.txt:7: the warp contains NaN or inf"),
        (lambda p: ["--camera-motion", _short_gmc(p)], 1,
         r"--camera-motion: .*GMC-MOT17-05.txt: 25 lines \(frames 0-24\), no line for MOT "
         r"frame 40"),
        (lambda p: ["--camera-motion", _short_gmc(p).parent, "--gt", p / "gt"], 1,
         r"--camera-motion: .*GMC-MOT17-05.txt:25: 25 lines for a sequence of 40 frames"),
        (lambda p: ["--camera-motion", (p / "empty").mkdir() or p / "empty"], 1,
         r"--camera-motion: .*empty: no camera-motion file for sequence MOT17-05 \(looked for "
         r"GMC-MOT17-05.txt; GMC files there: none\)"),
    ],
)
def test_refine_camera_motion_mistakes(tmp_path, capsys, argv, code, message):
    dets, _ = scene(tmp_path)
    track(capsys, dets, tmp_path / "res" / "MOT17-05.txt")
    seqinfo(tmp_path / "gt", "MOT17-05", N)
    (tmp_path / "gt_other").mkdir()
    got, _, err = run(capsys, "refine", "--results", tmp_path / "res" / "MOT17-05.txt",
                      "--output", tmp_path / "ref.txt", *argv(tmp_path))
    assert got == code, err
    assert re.search(message, one_error_line(err, "refine")), err
    assert not (tmp_path / "ref.txt").exists()


def test_refine_one_gmc_file_for_a_folder_is_refused(tmp_path, capsys):
    dets, gmc = scene(tmp_path)
    track(capsys, dets, tmp_path / "res" / "MOT17-05.txt")
    got, _, err = run(capsys, "refine", "--results", tmp_path / "res", "--output",
                      tmp_path / "ref", "--camera-motion", gmc)
    assert got == 2
    assert re.search(r"--camera-motion .*GMC-MOT17-05.txt: one file for a folder of sequences",
                     one_error_line(err, "refine"))
