"""Frame sources and writers: blank canvas, image folder, video (OpenCV), PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from utrack_core.errors import UtrackError
from utrack_core.viz import (
    BlankFrames,
    ImageFolderFrames,
    VideoFrames,
    VideoWriter,
    encode_png,
    resize_image,
    write_png,
)

pytest.importorskip("PIL", reason="drawing needs Pillow (pip install 'utrack-core[draw]')")


def frame(i: int, w: int = 64, h: int = 48) -> np.ndarray:
    img = np.zeros((h, w, 3), np.uint8)
    img[:, : 8 * (i + 1)] = (200, 40, 40)  # a red band whose width tells the index
    return img


def band(img: np.ndarray) -> int:
    red = (img[:, :, 0] > 128) & (img[:, :, 1] < 100)
    return int(red[img.shape[0] // 2].sum())


def test_blank_frames() -> None:
    with BlankFrames(30, 20, color=(1, 2, 3)) as src:
        img = src.read(5)
        assert img.shape == (20, 30, 3) and img[0, 0].tolist() == [1, 2, 3]
        assert src.length is None and (src.width, src.height) == (30, 20)
        img[0, 0] = 0
        assert src.read(5)[0, 0].tolist() == [1, 2, 3]  # a copy each time
        with pytest.raises(UtrackError, match="no frame index -1"):
            src.read(-1)


def test_png_round_trip(tmp_path: Path) -> None:
    from PIL import Image

    img = frame(2)
    write_png(tmp_path / "a.png", img)
    with Image.open(tmp_path / "a.png") as im:
        np.testing.assert_array_equal(np.asarray(im.convert("RGB")), img)
    assert encode_png(img)[:4] == b"\x89PNG"
    assert list(tmp_path.iterdir()) == [tmp_path / "a.png"]  # no temporary left


def test_image_folder(tmp_path: Path) -> None:
    for i in (2, 0, 1):
        write_png(tmp_path / f"{i + 1:06d}.png", frame(i))
    (tmp_path / "notes.txt").write_text("not an image")
    src = ImageFolderFrames(tmp_path)
    assert src.length == 3 and (src.width, src.height) == (64, 48)
    assert [band(src.read(i)) for i in range(3)] == [8, 16, 24]
    with pytest.raises(UtrackError, match=r"no frame index 3 \(indices 0..2\)"):
        src.read(3)
    write_png(tmp_path / "000004.png", frame(0, w=32))
    with pytest.raises(UtrackError, match="differs from the first image"):
        ImageFolderFrames(tmp_path).read(3)


def test_image_folder_errors(tmp_path: Path) -> None:
    with pytest.raises(UtrackError, match="no images"):
        ImageFolderFrames(tmp_path)
    with pytest.raises(UtrackError, match="not a folder"):
        ImageFolderFrames(tmp_path / "missing")


def test_video_write_then_read(tmp_path: Path) -> None:
    pytest.importorskip("cv2", reason="needs OpenCV (pip install 'utrack-core[draw]')")
    path = tmp_path / "v.avi"
    with VideoWriter(path, 64, 48, 5.0) as out:
        for i in range(4):
            out.write(frame(i))
        with pytest.raises(UtrackError, match="differs from the video"):
            out.write(frame(0, w=32))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.avi"]
    with VideoFrames(path) as src:
        assert (src.length, src.width, src.height) == (4, 64, 48)
        assert src.frame_rate == pytest.approx(5.0)
        # sequential, then a backward seek, then a forward one (MJPEG: exact)
        assert [band(src.read(i)) for i in (0, 1, 3, 1, 2)] == pytest.approx(
            [8, 16, 32, 16, 24], abs=2)
        with pytest.raises(UtrackError, match="no frame index 4"):
            src.read(4)


def test_video_writer_failure_keeps_nothing(tmp_path: Path) -> None:
    pytest.importorskip("cv2", reason="needs OpenCV")
    path = tmp_path / "v.mp4"

    def interrupted() -> None:
        with VideoWriter(path, 64, 48, 5.0) as out:
            out.write(frame(0))
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        interrupted()
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(UtrackError, match=r"\.mp4 or \.avi"):
        VideoWriter(tmp_path / "v.mkv", 64, 48, 5.0)


def test_video_errors(tmp_path: Path) -> None:
    pytest.importorskip("cv2", reason="needs OpenCV")
    with pytest.raises(UtrackError, match="no such video"):
        VideoFrames(tmp_path / "missing.avi")
    bad = tmp_path / "bad.avi"
    bad.write_bytes(b"not a video at all")
    with pytest.raises(UtrackError, match="cannot open"):
        VideoFrames(bad)


def test_resize() -> None:
    assert resize_image(frame(0), 0.5).shape == (24, 32, 3)
    with pytest.raises(UtrackError, match="positive"):
        resize_image(frame(0), 0.0)
