"""Frame sources: a video file or a folder of images, read as BGR ``uint8`` arrays.

Frames are addressed by their 0-based position (the first video frame, or the first image
in name order, is 0); ``probyolox detect`` numbers them ``position + 1`` in its output, the
MOTChallenge convention. Videos need OpenCV (``opencv-python-headless``), imported only
when a video is opened; images are read with OpenCV when it is installed, else Pillow.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from utrack_core.errors import UtrackError
from utrack_core.viz.media import IMAGE_EXTENSIONS, check_video_file

from .errors import SourceError

__all__ = [
    "IMAGE_EXTENSIONS",
    "FrameSource",
    "ImageFolderSource",
    "VideoSource",
    "open_source",
    "parse_frame_range",
]

Image = npt.NDArray[np.uint8]


def parse_frame_range(text: str) -> tuple[int, int | None]:
    """Parse ``START:STOP`` (0-based, STOP exclusive, either side may be empty).

    Examples
    --------
    >>> parse_frame_range("10:20"), parse_frame_range(":5"), parse_frame_range("7:")
    ((10, 20), (0, 5), (7, None))
    """
    start_text, sep, stop_text = text.partition(":")
    if not sep:
        raise SourceError(f"--frames expects START:STOP (0-based, STOP exclusive), got {text!r}")
    try:
        start = int(start_text) if start_text.strip() else 0
        stop = int(stop_text) if stop_text.strip() else None
    except ValueError:
        raise SourceError(f"--frames expects integers START:STOP, got {text!r}") from None
    if start < 0 or (stop is not None and stop < 0):
        raise SourceError(f"--frames positions must be >= 0, got {text!r}")
    if stop is not None and stop <= start:
        raise SourceError(f"--frames STOP must be greater than START, got {text!r}")
    return start, stop


def _import_cv2() -> Any:
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "reading videos needs OpenCV: pip install 'utrack-core[draw]' (opencv-python-headless)"
        ) from exc
    return cv2


class FrameSource:
    """Base class: a context manager yielding ``(position, image)``."""

    path: Path

    def __len__(self) -> int:
        raise NotImplementedError

    def frames(
        self, start: int | None = None, stop: int | None = None
    ) -> Iterator[tuple[int, Image]]:
        """Yield ``(position, BGR image (h, w, 3) uint8)`` for ``start <= position < stop``."""
        raise NotImplementedError

    def identity(self) -> dict[str, Any]:
        """Return what identifies the input (for resuming): kind, resolved path, size."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the source."""

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class VideoSource(FrameSource):
    """A video file decoded with OpenCV, sequentially.

    Frames before ``start`` are grabbed and skipped, which is exact where container seeking
    is not. A single image file is read as a one-frame video; anything else that is not a
    video (a ``det.txt``, which FFmpeg would render as a picture of its text) is refused by
    :func:`utrack_core.viz.media.check_video_file`.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        cv2 = _import_cv2()
        try:
            check_video_file(self.path, images=True)
        except UtrackError as exc:
            raise SourceError(f"{exc}; give a video, an image or a folder of images") from None
        self._cv2 = cv2
        self._capture = cv2.VideoCapture(str(self.path))
        if not self._capture.isOpened():
            raise SourceError(f"cannot open video {self.path} (unknown codec or not a video?)")
        self._count = max(int(self._capture.get(cv2.CAP_PROP_FRAME_COUNT)), 0)
        self._position = 0

    def __len__(self) -> int:
        """Frame count from the container (may be approximate for some codecs)."""
        return self._count

    def identity(self) -> dict[str, Any]:
        """Return kind, resolved path and size of the input."""
        return {
            "kind": "video",
            "path": str(self.path.resolve()),
            "bytes": self.path.stat().st_size,
        }

    def frames(
        self, start: int | None = None, stop: int | None = None
    ) -> Iterator[tuple[int, Image]]:
        """Yield ``(position, BGR image)`` for ``start <= position < stop``."""
        start = 0 if start is None else start
        if start < self._position:
            self._capture.set(self._cv2.CAP_PROP_POS_FRAMES, 0)  # rewind, then skip exactly
            self._position = 0
        while self._position < start:
            if not self._capture.grab():
                return
            self._position += 1
        while stop is None or self._position < stop:
            ok, image = self._capture.read()
            if not ok:
                return
            position = self._position
            self._position += 1
            yield position, np.ascontiguousarray(image)

    def close(self) -> None:
        """Release the decoder."""
        self._capture.release()


def _read_image(path: Path) -> Image:
    try:
        cv2 = _import_cv2()
    except ImportError:
        cv2 = None
    if cv2 is not None:
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None:
            raise SourceError(f"cannot read image {path}")
        return np.ascontiguousarray(image)
    from PIL import Image as PILImage

    try:
        with PILImage.open(path) as im:
            rgb = np.asarray(im.convert("RGB"), dtype=np.uint8)
    except OSError as exc:
        raise SourceError(f"cannot read image {path}: {exc}") from None
    return np.ascontiguousarray(rgb[:, :, ::-1])


class ImageFolderSource(FrameSource):
    """The images of one folder (not recursive), in name order."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.files = sorted(
            p for p in self.path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS
        )
        if not self.files:
            raise SourceError(f"{self.path} holds no images ({', '.join(IMAGE_EXTENSIONS)})")

    def __len__(self) -> int:
        """Return the number of images."""
        return len(self.files)

    def identity(self) -> dict[str, Any]:
        """Return kind, resolved path and size of the input."""
        return {
            "kind": "images",
            "path": str(self.path.resolve()),
            "files": len(self.files),
            "bytes": sum(p.stat().st_size for p in self.files),
        }

    def frames(
        self, start: int | None = None, stop: int | None = None
    ) -> Iterator[tuple[int, Image]]:
        """Yield ``(position, BGR image)`` for ``start <= position < stop``."""
        start = 0 if start is None else start
        stop = len(self.files) if stop is None else min(stop, len(self.files))
        for position in range(start, stop):
            yield position, _read_image(self.files[position])


def open_source(path: str | os.PathLike[str]) -> FrameSource:
    """Open a video file or an image folder.

    Raises
    ------
    SourceError
        If the path does not exist, or is neither a readable video nor a folder of images.
    """
    p = Path(path)
    if p.is_dir():
        return ImageFolderSource(p)
    if p.is_file():
        return VideoSource(p)
    raise SourceError(f"source {p} does not exist (expected a video file or an image folder)")
