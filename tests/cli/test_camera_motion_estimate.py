"""Issue #27: ``utrack camera-motion``: a GMC file from a video, resume, and one test per mistake.

Real files in ``tmp_path`` (an image folder or MJPG video of a panning noise texture),
``main(argv)`` in-process; a mistake exits non-zero with one line naming the option, the
file and what to do (never a traceback).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from utrack_core.cli import main
from utrack_core.cli.camera_motion import partial_paths, residuals_path
from utrack_core.io.gmc import read_gmc
from utrack_core.viz import camera_motion as cmc_video

from ..conftest import write_video
from .test_conventions import det_file

cv2 = pytest.importorskip("cv2", reason="utrack camera-motion needs OpenCV (draw extra)")

PAN = (3.0, 2.0)  # the window moves right and down: the scene moves by -PAN per frame


def run(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _frames(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur((rng.random((300, 400, 3)) * 255).astype(np.uint8), (5, 5), 1.5)
    return [texture[int(20 + PAN[1] * t):int(20 + PAN[1] * t) + 200,
                    int(20 + PAN[0] * t):int(20 + PAN[0] * t) + 320].copy() for t in range(n)]


def image_dir(folder: Path, n: int = 8) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for t, frame in enumerate(_frames(n)):
        cv2.imwrite(str(folder / f"{t + 1:06d}.png"), frame)
    return folder


def test_image_folder_gives_a_gmc_file_the_reader_accepts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "gmc" / "GMC-S.txt"
    code, _, err = run(capsys, "camera-motion", "--video", image_dir(tmp_path / "img1"),
                       "--output", out)
    assert code == 0, err
    warps = read_gmc(out, frames=8)
    assert np.array_equal(warps[0], np.eye(2, 3))  # frame 1's line: the identity
    assert np.allclose(warps[1:, :, 2], -np.array(PAN), atol=0.1), warps[:, :, 2]
    assert np.allclose(warps[1:, :, :2], np.eye(2), atol=2e-3)
    lines = residuals_path(out).read_text().splitlines()
    assert lines[0] == "frame,inliers,rms_px" and lines[1] == "0,0,nan" and len(lines) == 9
    assert all(int(r.split(",")[1]) > 100 and float(r.split(",")[2]) < 0.5 for r in lines[2:])
    assert "8 frames" in err and f"wrote {out} (8 lines" in err
    assert not any(p.exists() for p in partial_paths(out))


def test_video_file_and_detections(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = tmp_path / "clip.avi"
    write_video(video, _frames(6))
    det = det_file(tmp_path / "det.txt", range(1, 7))
    out = tmp_path / "gmc.txt"
    code, _, err = run(capsys, "camera-motion", "--video", video, "--detections", det,
                       "--output", out)
    assert code == 0, err
    assert np.allclose(read_gmc(out, frames=6)[1:, :, 2], -np.array(PAN), atol=0.3)


def test_interrupted_run_resumes_from_its_last_complete_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    video = image_dir(tmp_path / "img1")
    whole = tmp_path / "whole.txt"
    assert run(capsys, "camera-motion", "--video", video, "--output", whole)[0] == 0
    out = tmp_path / "gmc.txt"
    original = cmc_video.SparseFlowEstimator.step
    calls = {"n": 0}

    def interrupted(self: cmc_video.SparseFlowEstimator, *a: object, **k: object) -> object:
        calls["n"] += 1
        if calls["n"] == 6:
            raise KeyboardInterrupt
        return original(self, *a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(cmc_video.SparseFlowEstimator, "step", interrupted)
    code, _, err = run(capsys, "camera-motion", "--video", video, "--output", out)
    assert code == 130 and "re-run to resume" in err
    assert not out.exists()
    lines_path, _ = partial_paths(out)
    assert len(lines_path.read_text().splitlines()) == 5
    monkeypatch.setattr(cmc_video.SparseFlowEstimator, "step", original)
    code, _, err = run(capsys, "camera-motion", "--video", video, "--output", out)
    assert code == 0 and "resuming" in err and "frame index 5 (MOT frame 6)" in err
    assert out.read_bytes() == whole.read_bytes()
    assert residuals_path(out).read_bytes() == residuals_path(whole).read_bytes()
    assert not lines_path.exists()


def test_partial_run_of_other_settings_starts_again(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    video = image_dir(tmp_path / "img1")
    out = tmp_path / "gmc.txt"
    lines_path, record = partial_paths(out)
    lines_path.write_text("0\t1.0\t0.0\t0.0\t0.0\t1.0\t0.0\t0\tnan\n1\t1.0\t0.0\t99.0\t0.0\t1.0"
                          "\t0.0\t50\t0.1\n")
    record.write_text('{"command": "utrack camera-motion", "downscale": 3.0}')
    code, _, err = run(capsys, "camera-motion", "--video", video, "--output", out)
    assert code == 0 and "warning:" in err and "other inputs or settings; starting again" in err
    assert read_gmc(out)[1, 0, 2] == pytest.approx(-PAN[0], abs=0.1)


@pytest.mark.parametrize(
    ("make", "expect"),
    [
        (lambda p: p / "det.txt", r"--video .*det\.txt: not a video \(ending '\.txt'"),
        (lambda p: p / "none.avi", r"--video .*none\.avi: no such file or folder"),
        (lambda p: p / "empty", r"--video .*empty: no images"),
    ],
)
def test_not_a_video(tmp_path: Path, capsys: pytest.CaptureFixture[str], make: object,
                     expect: str) -> None:
    det_file(tmp_path / "det.txt", range(1, 4))
    (tmp_path / "empty").mkdir()
    video = make(tmp_path)  # type: ignore[operator]
    code, out, err = run(capsys, "camera-motion", "--video", video, "--output", tmp_path / "g.txt")
    assert code == 1 and out == ""
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert re.search(expect, err), err
    assert not (tmp_path / "g.txt").exists()


def test_detections_of_a_longer_video(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = image_dir(tmp_path / "img1", 5)
    det = det_file(tmp_path / "det.txt", range(1, 12))
    code, _, err = run(capsys, "camera-motion", "--video", video, "--detections", det,
                       "--output", tmp_path / "g.txt")
    assert code == 1 and len(err.strip().splitlines()) == 1
    assert f"--detections {det}: has frame 11, but {video} has 5 frames" in err
    assert "give the detections of this video" in err


def test_detections_of_a_shorter_video_warn(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    video = image_dir(tmp_path / "img1", 8)
    det = det_file(tmp_path / "det.txt", range(1, 3))
    code, _, err = run(capsys, "camera-motion", "--video", video, "--detections", det,
                       "--output", tmp_path / "g.txt")
    assert code == 0
    assert "warning: --detections" in err and "last frame is 2 of the video's 8" in err


def test_unwritable_outputs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    video = image_dir(tmp_path / "img1", 3)
    (tmp_path / "file").write_text("x")
    cases = [
        (tmp_path / "file" / "g.txt", "--output {p}: {parent} is a file, not a folder"),
        (tmp_path / "img1", "--output {p}: is a folder; give a file name"),
    ]
    for path, message in cases:
        code, _, err = run(capsys, "camera-motion", "--video", video, "--output", path)
        assert code == 1 and len(err.strip().splitlines()) == 1
        assert message.format(p=path, parent=tmp_path / "file") in err, err
    existing = tmp_path / "g.txt"
    existing.write_text("old")
    code, _, err = run(capsys, "camera-motion", "--video", video, "--output", existing)
    assert code == 1 and "exists; pass --overwrite" in err and existing.read_text() == "old"
    assert run(capsys, "camera-motion", "--video", video, "--output", existing,
               "--overwrite")[0] == 0
    assert len(read_gmc(existing)) == 3


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--downscale", "0.5"], "--downscale must be a number >= 1, got 0.5"),
        (["--min-inliers", "2"], "--min-inliers must be >= 3, got 2"),
    ],
)
def test_bad_settings(tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
                      message: str) -> None:
    code, _, err = run(capsys, "camera-motion", "--video", tmp_path, "--output",
                       tmp_path / "g.txt", *argv)
    assert code == 2 and message in err
