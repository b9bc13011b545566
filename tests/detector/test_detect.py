"""The detector and ``probyolox detect`` on real frames of PETS09-S2L1 (vtest.avi)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox import Detector  # noqa: E402
from probyolox.cli import main  # noqa: E402
from probyolox.nms import box_iou  # noqa: E402
from probyolox.partial import PartialFile  # noqa: E402
from utrack_core.io import read_detections, read_mot_ground_truth  # noqa: E402


@pytest.fixture(scope="module")
def detector(nano_checkpoint: Path) -> Detector:
    return Detector.from_checkpoint(nano_checkpoint, classes=["person"], device="cpu")


def _detect_args(ckpt: Path, source: Path, output: Path, *extra: str) -> list[str]:
    # 320 px keeps the command-line tests fast; the API tests run at the model's 416 px
    return [
        "detect", "--checkpoint", str(ckpt), "--source", str(source), "--output", str(output),
        "--classes", "person", "--no-progress", "--input-size", "320", *extra,
    ]  # fmt: skip


def test_api_finds_the_people_of_the_first_frame(
    detector: Detector, vtest_frames: list, pets_gt_path: Path
) -> None:
    dets = detector.detect(vtest_frames[0])[0]
    assert dets.covariances is not None and dets.covariances.shape == (len(dets), 4, 4)
    assert set(dets.labels.tolist()) == {0}
    assert np.all(np.diff(dets.scores) <= 0)
    gt = dict(read_mot_ground_truth(pets_gt_path))[1].boxes  # video frame 0 = gt frame 1
    confident = torch.tensor(dets.boxes[dets.scores >= 0.3])
    iou = box_iou(torch.tensor(gt), confident).numpy()
    assert (iou.max(axis=1) >= 0.5).sum() >= len(gt) - 1  # PETS frame 1: 3 people


def test_detect_source_numbers_frames_from_one(detector: Detector, vtest_path: Path) -> None:
    frames = [f for f, _ in detector.detect_source(vtest_path, frames=(10, 13), batch_size=2)]
    assert frames == [11, 12, 13]


def test_cli_writes_a_readable_file(
    nano_checkpoint: Path, vtest_path: Path, tmp_path: Path
) -> None:
    output = tmp_path / "dets.txt"
    assert main(_detect_args(nano_checkpoint, vtest_path, output, "--frames", "11:12")) == 0
    pairs = list(read_detections(output))
    assert [f for f, _ in pairs] == [11, 12]
    for _, dets in pairs:
        assert dets.covariances is not None and set(dets.labels.tolist()) == {0}
    assert not output.with_name("dets.txt.partial").exists()
    # an existing output is not replaced silently
    assert main(_detect_args(nano_checkpoint, vtest_path, output, "--frames", "11:12")) == 1
    assert main(_detect_args(nano_checkpoint, vtest_path, output, "--frames", "11:12",
                             "--overwrite")) == 0  # fmt: skip


def test_interrupted_run_resumes_to_the_same_bytes(
    nano_checkpoint: Path, vtest_path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
) -> None:  # fmt: skip
    args = ("--frames", "1:2", "--batch-size", "1")
    straight = tmp_path / "straight.txt"
    assert main(_detect_args(nano_checkpoint, vtest_path, straight, *args)) == 0

    resumed = tmp_path / "resumed.txt"
    original = PartialFile.append
    calls = []

    def interrupt_after_first_batch(self: PartialFile, items: list) -> None:
        if calls:
            raise KeyboardInterrupt
        calls.append(len(items))
        original(self, items)

    monkeypatch.setattr(PartialFile, "append", interrupt_after_first_batch)
    assert main(_detect_args(nano_checkpoint, vtest_path, resumed, *args)) == 130
    assert "rerun the same command to resume" in capsys.readouterr().err
    partial = resumed.with_name("resumed.txt.partial")
    assert partial.exists() and not resumed.exists()
    # the thread count is not a setting a resume must match (it changes no detection)
    assert b'"threads"' not in partial.read_bytes().split(b"\n")[1]
    monkeypatch.setattr(PartialFile, "append", original)

    # other settings: refused, naming what differs
    assert main(_detect_args(nano_checkpoint, vtest_path, resumed, *args,
                             "--set", "score_threshold=0.2")) == 1  # fmt: skip
    assert "differs in: postprocess" in capsys.readouterr().err

    # a torn record at the end (a crash while appending) is dropped
    with partial.open("ab") as fh:
        fh.write(b"FR\x01\x02")
    assert main(_detect_args(nano_checkpoint, vtest_path, resumed, *args)) == 0
    assert "2 frames (1 resumed)" in capsys.readouterr().out
    assert resumed.read_bytes() == straight.read_bytes()
    assert not partial.exists()


def test_image_folder_gives_the_video_result(
    nano_checkpoint: Path, vtest_path: Path, vtest_frames: list, tmp_path: Path
) -> None:
    import cv2

    folder = tmp_path / "img1"
    folder.mkdir()
    for i, frame in enumerate(vtest_frames[:2]):
        cv2.imwrite(str(folder / f"{i + 1:06d}.png"), frame)  # lossless
    from_video, from_images = tmp_path / "v.txt", tmp_path / "i.txt"
    assert main(_detect_args(nano_checkpoint, vtest_path, from_video, "--frames", "1:2")) == 0
    assert main(_detect_args(nano_checkpoint, folder, from_images)) == 0
    assert from_video.read_bytes() == from_images.read_bytes()


def test_cli_errors(
    nano_checkpoint: Path, vtest_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "x.txt"
    cases = [
        (["--frames", "5:2"], "--frames 5:2: the last frame is before the first"),
        (["--frames", "0:2"], "the former 0-based START:STOP form '0:2' is now '1:2'"),
        (["--frames", "900:910"], "frames 900-910 are not all in"),
        (["--frames", "790:800"], "which has frames 1-795"),
        (["--classes", "persn"], "did you mean 'person'"),
        (["--set", "score_treshold=0.2"], "unknown PostprocessConfig keys: ['score_treshold']"),
        (["--input-size", "400"], "multiple of 32"),
    ]
    for extra, message in cases:
        assert main(_detect_args(nano_checkpoint, vtest_path, out, *extra)) == 1
        assert message in capsys.readouterr().err
    not_ckpt = tmp_path / "notes.txt"
    not_ckpt.write_text("x")
    assert main(_detect_args(not_ckpt, vtest_path, out)) == 1
    assert "is not a PyTorch checkpoint" in capsys.readouterr().err
    assert main(_detect_args(nano_checkpoint, tmp_path / "nothing", out)) == 1
    assert "does not exist" in capsys.readouterr().err
    assert main(_detect_args(nano_checkpoint, vtest_path, tmp_path)) == 1
    assert "is a folder; give a file name" in capsys.readouterr().err
    assert not out.exists()  # every error came before any work


def test_progress_bar_without_a_terminal() -> None:
    import io

    from probyolox.cli import _Progress

    stream = io.StringIO()
    bar = _Progress(stream, enabled=True)
    for done in range(0, 21):
        bar(done, 20)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11  # one line per 10 %, no carriage returns in a log file
    assert lines[-1].startswith("[" + "#" * 30 + "] 20/20 frames")
    silent = io.StringIO()
    _Progress(silent, enabled=False)(5, 10)
    assert silent.getvalue() == ""
