"""Smoke test of examples/supervision_video.py on the first frames of vtest.avi."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from ..conftest import REPO, shared_path

EXAMPLE = REPO / "examples" / "supervision_video.py"


def _load_example():
    spec = importlib.util.spec_from_file_location("supervision_video", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_supervision_video_on_four_frames(tmp_path: Path, capsys) -> None:
    video = shared_path("data", "opencv-samples", "vtest.avi")
    pytest.importorskip("torch", reason="the example runs the probyolox detector")
    pytest.importorskip("supervision", reason="the example draws with supervision")
    cv2 = pytest.importorskip("cv2", reason="reading and writing videos needs OpenCV")
    out = tmp_path / "tracked.mp4"
    status = _load_example().main(["--video", str(video), "--frames", "1:4", "--output", str(out)])
    assert status == 0
    printed = capsys.readouterr().out
    match = re.match(r"(\d+) frames, (\d+) track ids -> ", printed)
    assert match, printed
    frames, ids = int(match[1]), int(match[2])
    assert frames == 4 and ids >= 1  # PETS09 people are tracked from the first frame
    written, raw = cv2.VideoCapture(str(out)), cv2.VideoCapture(str(video))
    try:
        count = 0
        while True:
            ok, image = written.read()
            if not ok:
                break
            ok_raw, original = raw.read()
            assert ok_raw and image.shape == original.shape
            # the annotators drew on every frame (codec noise alone stays far below this)
            changed = np.abs(image.astype(int) - original.astype(int)).max(axis=2) > 80
            assert changed.sum() > 500
            count += 1
    finally:
        written.release()
        raw.release()
    assert count == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tracked.mp4"]  # atomic write
