"""Issue #26: media mistakes of ``utrack show``, the examples and the benchmarks.

Every test writes real files in ``tmp_path`` and runs ``main(argv)`` in-process (or the
script in a subprocess); a mistake must exit non-zero with one line naming the file and the
fix, never a traceback or a silent wrong answer.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from utrack_core import OCSORT, ByteTrack, Detections
from utrack_core.errors import UtrackError
from utrack_core.viz import media
from utrack_core.viz.media import check_video_file

from ..conftest import REPO, shared_path, write_video
from .test_conventions import det_file, one_error_line, run


# ------------------------------------------------------- utrack show --video <not a video>
def test_show_refuses_a_detection_file_as_the_video(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # OpenCV's FFmpeg opens a MOT det.txt (the tty demuxer draws its text at 640x400): this
    # exited 0 with a picture of the text behind the boxes
    dets = det_file(tmp_path / "dets.txt", range(1, 30))
    out = tmp_path / "frame.png"
    code, _, err = run(capsys, "show", "--video", dets, "--detections", dets,
                       "--frames", 1, "--output", out)  # fmt: skip
    line = one_error_line(err, "show")
    assert code == 1
    assert f"--video {dets}: not a video (ending '.txt'; expected one of .avi, .mp4" in line
    assert "leave --video out for a blank canvas" in line
    assert not out.exists()


@pytest.mark.parametrize("content", [b"", b"1,-1,10,10,20,20,0.9\n" * 200])
def test_show_refuses_a_video_ending_that_holds_no_video(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes
) -> None:
    pytest.importorskip("cv2", reason="needs OpenCV")
    fake = tmp_path / "clip.avi"
    fake.write_bytes(content)
    dets = det_file(tmp_path / "dets.txt", range(1, 3))
    code, _, err = run(capsys, "show", "--video", fake, "--detections", dets,
                       "--frames", 1, "--output", tmp_path / "f.png")  # fmt: skip
    assert code == 1
    assert f"--video {fake}: cannot open video (unknown codec, damaged, or not a video)" in (
        one_error_line(err, "show"))  # fmt: skip
    assert not (tmp_path / "f.png").exists()


def test_a_real_video_still_opens(tmp_path: Path) -> None:
    pytest.importorskip("cv2", reason="needs OpenCV")
    frames = [np.full((48, 64, 3), 40 * i, dtype=np.uint8) for i in range(3)]
    write_video(tmp_path / "v.AVI", frames)  # the ending is matched case-insensitively
    check_video_file(tmp_path / "v.AVI")
    from utrack_core.viz import VideoFrames

    with VideoFrames(tmp_path / "v.AVI") as src:
        assert (src.length, src.width, src.height) == (3, 64, 48)


def test_an_image_is_a_video_only_where_asked(tmp_path: Path) -> None:
    cv2 = pytest.importorskip("cv2", reason="needs OpenCV")
    path = tmp_path / "one.png"
    cv2.imwrite(str(path), np.zeros((24, 32, 3), dtype=np.uint8))
    check_video_file(path, images=True)
    with pytest.raises(UtrackError, match=r"one\.png: not a video \(ending '\.png'"):
        check_video_file(path)


def _fake_cv2(monkeypatch: pytest.MonkeyPatch, *, fourcc: str, image: object) -> None:
    """OpenCV whose capture opens, reports `fourcc` and reads `image` (None: fails)."""

    class Capture:
        def __init__(self, path: str) -> None:
            self.released = False

        def isOpened(self) -> bool:  # OpenCV's name
            return True

        def get(self, prop: int) -> float:
            return float(int.from_bytes(fourcc.encode(), "little"))

        def read(self) -> tuple[bool, object]:
            return image is not None, image

        def release(self) -> None:
            self.released = True

    fake = SimpleNamespace(VideoCapture=Capture, CAP_PROP_FOURCC=6)
    monkeypatch.setattr(media, "require_cv2", lambda feature: fake)


@pytest.mark.parametrize(
    ("fourcc", "image", "message"),
    [
        ("ansi", np.zeros((400, 640, 3), np.uint8), r"a text file \(FFmpeg decodes it as 'ansi'\)"),
        ("MJPG", None, r"the first frame decodes to nothing, not a colour image"),
        ("MJPG", np.zeros((1, 1, 3), np.uint8), r"decodes to a 1x1x3 array, not a colour image"),
        ("MJPG", np.zeros((48, 64), np.uint8), r"decodes to a 48x64 array"),
    ],
)
def test_check_video_file_refuses_what_the_decoder_cannot_show(
    monkeypatch: pytest.MonkeyPatch, fourcc: str, image: object, message: str
) -> None:
    _fake_cv2(monkeypatch, fourcc=fourcc, image=image)
    with pytest.raises(UtrackError, match=rf"^clip\.mp4: .*{message}"):
        check_video_file("clip.mp4")


def test_check_video_file_passes_a_sane_frame(monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_cv2(monkeypatch, fourcc="avc1", image=np.zeros((2, 2, 3), np.uint8))
    check_video_file("clip.mp4")  # MIN_FRAME_SIDE = 2 is accepted


# ------------------------------------------------------ to_supervision: OC-SORT newborns
def _two_people(k: int) -> Detections:
    boxes = np.array([[10.0, 10.0, 50.0, 90.0], [100.0, 10.0, 150.0, 90.0]]) + 2.0 * k
    return Detections(boxes=boxes, scores=np.array([0.9, 0.7]))


def test_to_supervision_gives_newborn_ocsort_tracks_their_detection_score() -> None:
    pytest.importorskip("supervision", reason="to_supervision builds sv.Detections")
    from utrack_core.io.adapters import to_supervision

    tracker = OCSORT()
    dets = _two_people(0)
    tracks = tracker.update(dets)
    assert tracks.scores.tolist() == [-1.0, -1.0]  # the reference code's placeholder, kept
    out = to_supervision(tracks, detections=dets)
    # ids [2, 1] come from detection rows [1, 0]: the scores follow the rows
    assert tracks.detection_index.tolist() == [1, 0]
    assert out.confidence.tolist() == [0.7, 0.9]
    alone = to_supervision(tracks)  # no detections: unknown, never -1
    assert np.isnan(alone.confidence).all()
    later = tracker.update(_two_people(1))
    assert to_supervision(later).confidence.tolist() == [0.7, 0.9]  # real scores untouched


def test_to_supervision_keeps_bytetrack_scores_and_checks_detections() -> None:
    pytest.importorskip("supervision", reason="to_supervision builds sv.Detections")
    from utrack_core.io.adapters import to_supervision

    dets = _two_people(0)
    tracks = ByteTrack().update(dets)
    assert to_supervision(tracks).confidence.tolist() == tracks.scores.tolist()
    one = Detections(boxes=dets.boxes[:1], scores=dets.scores[:1])  # not this frame's input
    newborn = OCSORT().update(dets)
    with pytest.raises(UtrackError, match=r"reaches row 1 but detections has 1 rows"):
        to_supervision(newborn, detections=one)
    with pytest.raises(TypeError, match=r"expects utrack_core\.Detections, got ndarray"):
        to_supervision(tracks, detections=np.zeros((2, 6)))


# ------------------------------------------------- examples/supervision_video.py --frames
def _example():
    spec = importlib.util.spec_from_file_location(
        "supervision_video", REPO / "examples" / "supervision_video.py")  # fmt: skip
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    ("frames", "message"),
    [
        ("0:4", r"the former 0-based START:STOP form '0:4' is now '1:4'"),
        ("900:910", r"frames 900-910 are not all in vtest\.avi, which has frames 1-795"),
        ("5:2", r"the last frame is before the first"),
    ],
)
def test_example_frames_count_from_one_like_every_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], frames: str, message: str
) -> None:
    video = shared_path("data", "opencv-samples", "vtest.avi")
    pytest.importorskip("supervision", reason="the example reads the video with supervision")
    out = tmp_path / "t.mp4"
    assert _example().main(["--video", str(video), "--frames", frames, "--output", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("supervision_video: error: --frames") and "\n" not in err, err
    assert re.search(message, err), err
    assert not out.exists()


# ----------------------------------------------------- benchmarks without the shared data
def test_pets09_pipeline_names_the_missing_shared_data(tmp_path: Path) -> None:
    env = {**os.environ, "UTRACK_SHARED_DIR": str(tmp_path / "nowhere")}
    proc = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "pets09_pipeline.py")],
        capture_output=True, text=True, env=env, cwd=tmp_path, check=False,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stdout == ""
    missing = tmp_path / "nowhere" / "data" / "MOT15" / "train" / "PETS09-S2L1" / "seqinfo.ini"
    assert proc.stderr == (
        f"pets09_pipeline: error: {missing} does not exist: this benchmark reads the team's "
        f"shared data folder {tmp_path / 'nowhere'} (default ../shared beside the repository); "
        "set UTRACK_SHARED_DIR to the folder that holds data/ and models/\n"
    )
