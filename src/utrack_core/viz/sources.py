"""Where the pictures' backgrounds come from: a video, a folder of images, or a blank canvas.

Every source hands out frames by a 0-based index as RGB arrays of shape (H, W, 3),
dtype uint8, all of the source's size. MOTChallenge files number frames from 1; the
caller maps file frame ``f`` to index ``f - 1 + offset`` (``utrack show --frame-offset``).
"""

from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from ..errors import UtrackError
from . import colors
from ._deps import require_cv2, require_pillow
from .draw import ImageArray, blank_image
from .media import IMAGE_EXTENSIONS, check_video_file

__all__ = ["IMAGE_EXTENSIONS", "BlankFrames", "FrameSource", "ImageFolderFrames", "VideoFrames"]


class FrameSource:
    """Base class: frames by 0-based index; a context manager that releases the source.

    Attributes
    ----------
    width, height : int
        Frame size in pixels.
    length : int or None
        Number of frames (None: unlimited, a blank canvas).
    frame_rate : float or None
        Frames per second when the source knows it.
    """

    width: int
    height: int
    length: int | None
    frame_rate: float | None = None

    def read(self, index: int) -> ImageArray:
        """Return frame `index` (0-based) as (H, W, 3) uint8 RGB."""
        raise NotImplementedError

    def _check_index(self, index: int) -> int:
        i = int(index)
        if i < 0 or (self.length is not None and i >= self.length):
            have = "unlimited" if self.length is None else f"0..{self.length - 1}"
            raise UtrackError(f"{self.describe()}: no frame index {i} (indices {have})")
        return i

    def describe(self) -> str:
        """Return a short name for messages."""
        return type(self).__name__

    def close(self) -> None:
        """Release the source (idempotent)."""

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class BlankFrames(FrameSource):
    """A blank canvas for every index.

    Parameters
    ----------
    width, height : int
        Size in pixels.
    color : (r, g, b)
        Background colour.

    Examples
    --------
    >>> BlankFrames(64, 48).read(10).shape
    (48, 64, 3)
    """

    def __init__(self, width: int, height: int, color: colors.RGB = colors.BACKGROUND) -> None:
        self._image = blank_image(width, height, color=color)
        self.height, self.width = self._image.shape[:2]
        self.length = None

    def read(self, index: int) -> ImageArray:
        """Return a copy of the canvas (any index >= 0)."""
        self._check_index(index)
        return self._image.copy()

    def describe(self) -> str:
        """Return a short name for messages."""
        return f"blank {self.width}x{self.height} canvas"


class ImageFolderFrames(FrameSource):
    """The images of a folder, in sorted file-name order: index 0 is the first file.

    Parameters
    ----------
    folder : str or PathLike
        Holds image files (endings in :data:`IMAGE_EXTENSIONS`), e.g. MOTChallenge
        ``img1/`` with ``000001.jpg`` ...; every image must have the first one's size.

    Raises
    ------
    UtrackError
        If the folder holds no images.
    OSError
        If the folder cannot be listed.
    """

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise UtrackError(f"{self.folder}: not a folder")
        self.files = sorted(
            p for p in self.folder.iterdir()
            if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS
        )
        if not self.files:
            raise UtrackError(
                f"{self.folder}: no images (looked for {', '.join(IMAGE_EXTENSIONS)})"
            )
        self.length = len(self.files)
        first = self._load(0)
        self.height, self.width = first.shape[:2]

    def _load(self, index: int) -> ImageArray:
        Image, _, _ = require_pillow()
        path = self.files[index]
        try:
            with Image.open(path) as im:
                arr: ImageArray = np.array(im.convert("RGB"), dtype=np.uint8)
        except (OSError, ValueError) as exc:
            raise UtrackError(f"{path}: cannot read the image ({exc})") from None
        return arr

    def read(self, index: int) -> ImageArray:
        """Return image `index` of the sorted file list."""
        arr = self._load(self._check_index(index))
        if arr.shape[:2] != (self.height, self.width):
            raise UtrackError(
                f"{self.files[index]}: size {arr.shape[1]}x{arr.shape[0]} differs from the "
                f"first image's {self.width}x{self.height}"
            )
        return arr

    def describe(self) -> str:
        """Return a short name for messages."""
        return f"image folder {self.folder}"


class VideoFrames(FrameSource):
    """The frames of a video file, read with OpenCV; index 0 is the first frame.

    Consecutive indices are read sequentially; any other index seeks first (exact for
    intra-frame codecs such as MJPEG, approximate for some long-GOP files, as OpenCV's
    ``CAP_PROP_POS_FRAMES`` is).

    Parameters
    ----------
    path : str or PathLike
        A video OpenCV can open (``.avi``, ``.mp4``, ...; see
        :func:`~utrack_core.viz.media.check_video_file`).

    Raises
    ------
    UtrackError
        If the file is not a video (its ending, a text codec, no decodable first frame)
        or OpenCV cannot open it.
    ImportError
        If OpenCV is not installed.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise UtrackError(f"{self.path}: no such video file")
        check_video_file(self.path)  # e.g. a det.txt, which FFmpeg would render as text
        cv2 = require_cv2("reading a video")
        self._cv2 = cv2
        self._cap: Any = cv2.VideoCapture(os.fspath(self.path))
        if not self._cap.isOpened():
            raise UtrackError(f"{self.path}: OpenCV cannot open this video")
        count = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT))
        self.length = count if count > 0 else None
        self.width = int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = float(self._cap.get(cv2.CAP_PROP_FPS))
        self.frame_rate = fps if fps > 0 else None
        self._next = 0

    def read(self, index: int) -> ImageArray:
        """Return frame `index` of the video as RGB."""
        i = self._check_index(index)
        if self._cap is None:
            raise UtrackError(f"{self.path}: the video is closed")
        if i != self._next:
            self._cap.set(self._cv2.CAP_PROP_POS_FRAMES, i)
        ok, bgr = self._cap.read()
        if not ok or bgr is None:
            self._next = -1
            raise UtrackError(f"{self.path}: cannot read frame index {i}")
        self._next = i + 1
        rgb: ImageArray = np.ascontiguousarray(bgr[:, :, ::-1], dtype=np.uint8)
        if rgb.shape[:2] != (self.height, self.width):  # header size unknown or wrong
            self.height, self.width = rgb.shape[:2]
        return rgb

    def describe(self) -> str:
        """Return a short name for messages."""
        return f"video {self.path}"

    def close(self) -> None:
        """Release the OpenCV capture."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None
