"""Issue #27: ``utrack track --camera-motion``: the GMC line convention and one test per mistake.

Real files in ``tmp_path``, ``main(argv)`` in-process; a mistake exits non-zero with one
line naming the file and line (never a traceback), a correct file changes the tracks.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from utrack_core.cli import main
from utrack_core.io import read_mot_results
from utrack_core.io.gmc import find_gmc_file, read_gmc, warp_into_frame, write_gmc

from ..conftest import shared_path
from .test_conventions import det_file, seqinfo


def run(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def gmc(path: Path, n: int, *, shift: tuple[float, float] = (0.0, 0.0)) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    w = np.tile(np.eye(2, 3), (n, 1, 1))
    w[1:, :, 2] = shift
    write_gmc(path, w)
    return path


def test_line_convention_mot_frame_f_uses_line_f_minus_1(tmp_path: Path) -> None:
    path = tmp_path / "GMC-S.txt"
    path.write_text("0\t1\t0\t0\t0\t1\t0\t\n1\t1\t0\t7.5\t0\t1\t0\t\n2\t1\t0\t-3\t0\t1\t0\t\n")
    warps = read_gmc(path, frames=3)
    assert warp_into_frame(warps, 1)[0, 2] == 0.0  # MOT frame 1: line 0, the identity
    assert warp_into_frame(warps, 2)[0, 2] == 7.5  # frame 1 -> 2 is line 1 (frame column 1)
    assert warp_into_frame(warps, 3)[0, 2] == -3.0


def test_shared_gmc_files_fit_the_ground_truth_best_with_line_f_minus_1() -> None:
    # The warp on line f - 1 moves ground-truth centres of MOT frame f - 1 onto frame f
    # better than its neighbours' lines do (MOT17-13: a fast-moving camera).
    root = shared_path("data", "MOT17")
    gt = np.loadtxt(root / "train" / "MOT17-13-FRCNN" / "gt" / "gt.txt", delimiter=",")
    gt = gt[(gt[:, 6] == 1) & (gt[:, 7] == 1)]
    warps = read_gmc(root / "gmc" / "GMC-MOT17-13.txt", frames=750)
    err = {off: [] for off in (-1, 0, 1)}
    for f in range(3, 749):
        a, b = gt[gt[:, 0] == f - 1], gt[gt[:, 0] == f]
        ids = np.intersect1d(a[:, 1], b[:, 1])
        ca = np.array([a[a[:, 1] == i][0, 2:4] + a[a[:, 1] == i][0, 4:6] / 2 for i in ids])
        cb = np.array([b[b[:, 1] == i][0, 2:4] + b[b[:, 1] == i][0, 4:6] / 2 for i in ids])
        for off in err:
            A = warp_into_frame(warps, f + off)
            err[off].append(np.median(np.abs(ca @ A[:, :2].T + A[:, 2] - cb)))
    mean = {k: float(np.mean(v)) for k, v in err.items()}
    assert mean[0] < 0.85 * min(mean[-1], mean[1]), mean


def test_detector_suffix_finds_the_sequence_file(tmp_path: Path) -> None:
    gmc(tmp_path / "GMC-MOT17-09.txt", 3)
    for name in ("MOT17-09-SDP", "MOT17-09-FRCNN", "MOT17-09"):
        assert find_gmc_file(tmp_path, name).name == "GMC-MOT17-09.txt"


def _track(tmp_path: Path, capsys: pytest.CaptureFixture[str], cmc: object, *extra: object
           ) -> tuple[int, str, str]:
    det = det_file(tmp_path / "dets" / "S.txt", range(1, 11))
    ini = seqinfo(tmp_path / "gt", "S", 10)
    return run(capsys, "track", "--tracker", "bytetrack", "--detections", det, "--seqinfo", ini,
               "--output", tmp_path / "out.txt", "--camera-motion", cmc, *extra)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("0\t1\t0\t0\t0\t1\t0\n2\t1\t0\t0\t0\t1\t0\n",
         r"GMC-S.txt:2: frame 2 where frame 1 was expected"),
        ("0\t1\t0\t0\t0\t1\n", r"GMC-S.txt:1: 6 fields, expected 7"),
        ("0\t1\t0\tnan\t0\t1\t0\n", r"GMC-S.txt:1: the warp contains NaN"),
        ("0\t1\t0\tx\t0\t1\t0\n", r"GMC-S.txt:1: 'x' is not a number"),
        ("0\t1\t1\t0\t1\t1\t0\n", r"GMC-S.txt:1: the warp is not an orientation-keeping "
                                  r"invertible warp \(det 0"),
        ("", r"GMC-S.txt: empty"),
    ],
)
def test_bad_gmc_lines(tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str,
                       message: str) -> None:
    path = tmp_path / "GMC-S.txt"
    path.write_text(content)
    code, _, err = _track(tmp_path, capsys, path)
    assert code == 1
    assert err.count("\n") == 1
    assert "utrack track: error: --camera-motion: " in err
    assert re.search(message, err), err


def test_wrong_length_names_file_and_seqinfo(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                             ) -> None:
    code, _, err = _track(tmp_path, capsys, gmc(tmp_path / "GMC-S.txt", 9))
    assert code == 1
    assert "GMC-S.txt:9: 9 lines for a sequence of 10 frames (seqinfo.ini)" in err


def test_missing_file_in_folder_lists_what_is_there(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gmc(tmp_path / "g" / "GMC-OTHER.txt", 10)
    code, _, err = _track(tmp_path, capsys, tmp_path / "g")
    assert code == 1
    assert "no camera-motion file for sequence S (looked for GMC-S.txt; GMC files there: " \
           "GMC-OTHER.txt)" in err
    assert not (tmp_path / "out.txt").exists()


def test_missing_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _track(tmp_path, capsys, tmp_path / "nope")
    assert code == 1
    assert "--camera-motion " in err and "no such file or folder" in err


def test_one_file_for_a_folder_of_sequences(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                            ) -> None:
    det_file(tmp_path / "dets" / "S.txt", range(1, 11))
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections",
                       tmp_path / "dets", "--output", tmp_path / "out",
                       "--camera-motion", gmc(tmp_path / "GMC-S.txt", 10))
    assert code == 2
    assert "one file for a folder of sequences" in err


def test_identity_file_gives_the_same_results_and_a_shift_changes_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = det_file(tmp_path / "dets" / "S.txt", range(1, 11))
    ini = seqinfo(tmp_path / "gt", "S", 10)
    base = ["track", "--tracker", "bytetrack", "--detections", det, "--seqinfo", ini,
            "--decimals", "full"]
    assert run(capsys, *base, "--output", tmp_path / "plain.txt")[0] == 0
    assert run(capsys, *base, "--output", tmp_path / "eye.txt",
               "--camera-motion", gmc(tmp_path / "g" / "GMC-S.txt", 10))[0] == 0
    assert run(capsys, *base, "--output", tmp_path / "shift.txt",
               "--camera-motion", gmc(tmp_path / "h" / "GMC-S.txt", 10, shift=(5.0, 0.0))
               )[0] == 0
    assert (tmp_path / "plain.txt").read_bytes() == (tmp_path / "eye.txt").read_bytes()
    assert (tmp_path / "plain.txt").read_bytes() != (tmp_path / "shift.txt").read_bytes()
    assert len(read_mot_results(tmp_path / "shift.txt")) == len(
        read_mot_results(tmp_path / "plain.txt"))
    assert run(capsys, *base, "--output", tmp_path / "inn.txt",
               "--camera-motion", "innovations")[0] == 0


def test_subpixel_noise_of_a_still_camera_changes_nothing_by_default(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = det_file(tmp_path / "dets" / "S.txt", range(1, 11))
    ini = seqinfo(tmp_path / "gt", "S", 10)
    noisy = gmc(tmp_path / "g" / "GMC-S.txt", 10, shift=(0.3, -0.2))  # corners move 0.36 px
    base = ["track", "--tracker", "bytetrack", "--detections", det, "--seqinfo", ini,
            "--decimals", "full"]
    assert run(capsys, *base, "--output", tmp_path / "plain.txt")[0] == 0
    assert run(capsys, *base, "--output", tmp_path / "db.txt", "--camera-motion", noisy)[0] == 0
    assert run(capsys, *base, "--output", tmp_path / "exact.txt", "--camera-motion", noisy,
               "--camera-motion-min-shift", "0")[0] == 0
    assert (tmp_path / "plain.txt").read_bytes() == (tmp_path / "db.txt").read_bytes()
    assert (tmp_path / "plain.txt").read_bytes() != (tmp_path / "exact.txt").read_bytes()
    code, _, err = run(capsys, *base, "--output", tmp_path / "x.txt", "--camera-motion", noisy,
                       "--camera-motion-min-shift", "-1")
    assert code == 2
    assert "--camera-motion-min-shift must be >= 0, got -1.0" in err
