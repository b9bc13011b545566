"""Is this file a video at all? Checked before OpenCV reads it as one.

``utrack show --video`` and ``probyolox detect --source`` run :func:`check_video_file`.
OpenCV's FFmpeg backend opens more than videos: a MOT ``det.txt`` is opened by FFmpeg's
``tty`` demuxer and rendered as a 640x400 picture of its text (codec ``ansi``), so without
this check a detection file given as the video is drawn on, or detected over, with exit 0.
:func:`check_video_file` refuses a file unless its name ends in a known video (or image)
extension, OpenCV opens it, its codec is not a text renderer, and its first frame decodes
to a colour image of sane size. NumPy-only at import; OpenCV is imported when called.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import UtrackError
from ._deps import require_cv2

__all__ = [
    "IMAGE_EXTENSIONS",
    "MAX_FRAME_SIDE",
    "MIN_FRAME_SIDE",
    "TEXT_CODECS",
    "VIDEO_EXTENSIONS",
    "check_video_file",
]

#: File name endings (case-insensitive) read as images.
IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")
#: File name endings (case-insensitive) read as videos.
VIDEO_EXTENSIONS = (
    ".avi", ".mp4", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv",
    ".ts", ".mts", ".m2ts", ".flv", ".3gp", ".ogv", ".mjpeg", ".mjpg", ".y4m",
)  # fmt: skip
#: Smallest frame side (pixels) taken as a real frame.
MIN_FRAME_SIDE = 2
#: Largest frame side (pixels) taken as a real frame (beyond any camera; a damaged header).
MAX_FRAME_SIDE = 32768
#: FourCCs of FFmpeg decoders that render text files as pictures (the ``tty`` demuxer).
TEXT_CODECS = frozenset({"ansi"})


def _fourcc(value: float) -> str:
    code = int(value)
    if code <= 0:
        return ""
    return code.to_bytes(4, "little").decode("ascii", errors="replace").strip("\0 ").lower()


def check_video_file(path: str | os.PathLike[str], *, images: bool = False) -> None:
    """Refuse `path` unless it is a video (or, with `images`, an image) OpenCV decodes.

    Parameters
    ----------
    path : str or PathLike
        The file (existence is the caller's check).
    images : bool
        Also accept :data:`IMAGE_EXTENSIONS` (a single image read as a one-frame video).

    Raises
    ------
    UtrackError
        ``"<path>: ..."`` naming the reason: an unknown extension, a file OpenCV cannot
        open ("cannot open video"), a text codec, or a first frame that does not decode to an
        (H, W, 3) image with sides in [:data:`MIN_FRAME_SIDE`, :data:`MAX_FRAME_SIDE`].
    ImportError
        If OpenCV is not installed.

    Examples
    --------
    >>> check_video_file("dets.txt")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    utrack_core.errors.UtrackError: dets.txt: not a video (ending '.txt'; expected ...
    """
    p = Path(path)
    allowed = VIDEO_EXTENSIONS + (IMAGE_EXTENSIONS if images else ())
    ext = p.suffix.lower()
    if ext not in allowed:
        what = "a video or an image" if images else "a video"
        raise UtrackError(
            f"{p}: not {what} (ending {ext or 'none'!r}; expected one of {', '.join(allowed)})"
        )
    cv2 = require_cv2("reading a video")
    capture = cv2.VideoCapture(os.fspath(p))
    try:
        if not capture.isOpened():
            raise UtrackError(f"{p}: cannot open video (unknown codec, damaged, or not a video)")
        codec = _fourcc(capture.get(cv2.CAP_PROP_FOURCC))
        if codec in TEXT_CODECS:
            raise UtrackError(f"{p}: a text file (FFmpeg decodes it as {codec!r}), not a video")
        ok, image = capture.read()
    finally:
        capture.release()
    shape: tuple[int, ...] = tuple(getattr(image, "shape", ())) if ok else ()
    sane = len(shape) == 3 and shape[2] == 3 and all(
        MIN_FRAME_SIDE <= side <= MAX_FRAME_SIDE for side in shape[:2])  # fmt: skip
    if not sane:
        got = f"a {'x'.join(map(str, shape))} array" if shape else "nothing"
        raise UtrackError(
            f"{p}: the first frame decodes to {got}, not a colour image; the file is "
            "empty, damaged or not a video"
        )
