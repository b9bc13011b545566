"""One picture per frame from all layers, and writing pictures: PNG files and videos.

:func:`render_frame` draws, bottom to top: ground truth (when no results are compared),
detections, their relaxed boxes, their 95 % corner ellipses, then either the error
colouring of tracker results against gt or the plain tracks with trails, the legend and
a caption. Every writer is atomic: a PNG goes through
:func:`~utrack_core.io.atomic.atomic_write`, a video is written to a temporary file next
to the target and renamed when complete.
"""

from __future__ import annotations

import contextlib
import io
import os
import secrets
from collections.abc import Mapping
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray
from ..detections import Detections
from ..errors import UtrackError
from ..io.annotations import Annotations
from ..io.atomic import atomic_write
from . import colors
from ._deps import require_cv2, require_pillow
from .draw import ImageArray, _Canvas, _check_image
from .errors import FrameErrors

__all__ = [
    "LOW_SCORE",
    "MIN_SHADE",
    "VIDEO_CODECS",
    "VideoWriter",
    "encode_png",
    "render_frame",
    "resize_image",
    "score_shades",
    "write_png",
]

#: Detections scoring below this are drawn dashed: ByteTrack's high-score threshold
#: (``--track_thresh`` 0.6), below which a box only serves its second, low-score round.
LOW_SCORE = 0.6
#: Brightness of a score-0 detection relative to a score-1 one (the colour fades linearly
#: towards the background between them), so that weak boxes do not look like confident ones.
MIN_SHADE = 0.3


def score_shades(
    scores: FloatArray, color: colors.RGB = colors.DETECTION
) -> list[colors.RGB]:
    """Colours of detections by score: `color` at 1, faded towards the background below.

    Parameters
    ----------
    scores : ndarray of float64, shape (N,)
        Scores in [0, 1].
    color : (r, g, b)
        Colour of a score-1 detection.

    Returns
    -------
    list of (r, g, b)
        One colour per detection.

    Examples
    --------
    >>> score_shades(np.array([1.0, 0.0]))
    [(255, 255, 255), (99, 99, 99)]
    """
    weight = MIN_SHADE + (1.0 - MIN_SHADE) * np.clip(np.asarray(scores, dtype=np.float64), 0, 1)
    bg = np.asarray(colors.BACKGROUND, dtype=np.float64)
    rgb = np.rint(bg + weight[:, None] * (np.asarray(color, dtype=np.float64) - bg))
    return [(int(r), int(g), int(b)) for r, g, b in rgb.astype(np.int64).tolist()]


#: FourCC codes OpenCV writes for each video file ending.
VIDEO_CODECS = {".mp4": "mp4v", ".avi": "MJPG"}


def render_frame(
    image: ImageArray,
    *,
    detections: Detections | None = None,
    errors: FrameErrors | None = None,
    tracks: Annotations | None = None,
    gt: Annotations | None = None,
    trails: Mapping[int, FloatArray] | None = None,
    ellipses: bool = True,
    relaxed: bool = False,
    prob: float = 0.95,
    legend: bool = True,
    caption: str | None = None,
    line_width: int = 2,
) -> ImageArray:
    """Draw every layer of one frame.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        Background (a video frame or a blank canvas), RGB.
    detections : Detections, optional, keyword-only
        Drawn as thin boxes whose brightness grows with the score (:func:`score_shades`),
        dashed below :data:`LOW_SCORE`; with covariances also their ellipses and relaxed
        boxes.
    errors : FrameErrors, optional, keyword-only
        The frame's CLEAR decisions (:func:`~utrack_core.viz.clear_frame_errors`): the
        tracks coloured by error. Takes the place of `tracks` and `gt`.
    tracks : Annotations, optional, keyword-only
        Tracker output of the frame (ids and xyxy boxes), drawn in id colours with ids.
    gt : Annotations, optional, keyword-only
        Ground truth drawn as grey dashed boxes (when `errors` is not given).
    trails : mapping of int to ndarray of shape (L, 2), optional, keyword-only
        Past centres per track id (:func:`~utrack_core.viz.track_trails`).
    ellipses : bool, keyword-only
        Draw the 95 % corner ellipses of detections with covariances.
    relaxed : bool, keyword-only
        Draw the relaxed boxes of detections with covariances.
    prob : float, keyword-only
        Probability mass of the ellipses and relaxed boxes.
    legend : bool, keyword-only
        Draw a legend of what is shown, in the corner where it covers the fewest boxes
        (top left when free). Labels likewise avoid covering other boxes.
    caption : str, optional, keyword-only
        Text for the bottom-right corner (e.g. ``"frame 12"``).
    line_width : int, keyword-only
        Width of track and error boxes, pixels (detections: 1).

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        A new image.

    Raises
    ------
    UtrackError
        On an invalid image or layer.

    Examples
    --------
    >>> from utrack_core.viz import blank_image
    >>> dets = Detections(boxes=[[10, 10, 40, 60]], scores=[0.9],
    ...                   covariances=np.eye(4)[None] * 9.0)
    >>> out = render_frame(blank_image(100, 80), detections=dets, relaxed=True)
    >>> out.shape, bool((out != blank_image(100, 80)).any())
    ((80, 100, 3), True)
    """
    if line_width < 1:
        raise UtrackError(f"line_width must be >= 1, got {line_width!r}")
    canvas = _Canvas(image)
    entries: list[tuple[str, colors.RGB, str]] = []
    if gt is not None and errors is None and len(gt):
        canvas.boxes(gt.boxes, colors.GROUND_TRUTH, 1, dashed=True)
        entries.append(("ground truth", colors.GROUND_TRUTH, "dashed"))
    if detections is not None and len(detections):
        shades = score_shades(detections.scores)
        low = detections.scores < LOW_SCORE
        for part, dashed in ((~low, False), (low, True)):
            if part.any():
                canvas.boxes(detections.boxes[part], [shades[k] for k in np.flatnonzero(part)],
                             1, dashed=dashed)
        entries.append(("detection (brighter = higher score)", colors.DETECTION, "solid"))
        if low.any():
            entries.append((f"detection, score < {LOW_SCORE:g}", colors.DETECTION, "dashed"))
        if detections.covariances is not None:
            if relaxed:
                from ..ellipse import relax_boxes

                rb = relax_boxes(detections.boxes, detections.covariances, prob=prob)
                canvas.boxes(rb, colors.RELAXED, 1, dashed=True)
                entries.append(("relaxed box", colors.RELAXED, "dashed"))
            if ellipses:
                canvas.corner_ellipses(detections.boxes, detections.covariances, prob,
                                       colors.ELLIPSE, 1)
                entries.append((f"{100 * prob:g} % corner ellipse", colors.ELLIPSE, "solid"))
    if errors is not None:
        if trails:
            for tid, pts in trails.items():
                canvas.line(np.asarray(pts, dtype=np.float64), colors.id_color(tid),
                            max(1, line_width - 1))
        canvas.errors(errors, line_width, True)
        entries += [
            ("track (id colour, id)", colors.id_color(1), "solid"),
            ("FN: missed gt", colors.FALSE_NEGATIVE, "dashed"),
            ("FP: track on no gt", colors.FALSE_POSITIVE, "solid"),
            ("IDSW: id switch", colors.ID_SWITCH, "solid"),
        ]
        if errors.gt_ignored.any() or errors.track_ignored.any():
            entries.append(("ignored", colors.IGNORED, "dashed"))
    elif tracks is not None:
        canvas.tracks(tracks.ids.tolist(), tracks.boxes, line_width, trails, True)
        if len(tracks):
            entries.append(("track (id colour, id)", colors.id_color(1), "solid"))
    if legend and entries:
        canvas.legend(entries)
    if caption:
        canvas.caption(caption)
    return canvas.array()


def resize_image(image: ImageArray, scale: float) -> ImageArray:
    """Resize by a factor (Lanczos), e.g. to make documentation pictures small.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.
    scale : float
        Factor > 0; the new size is rounded, at least 1 x 1 pixel.

    Returns
    -------
    ndarray of uint8, shape (round(H * scale), round(W * scale), 3)

    Examples
    --------
    >>> resize_image(np.zeros((10, 20, 3), np.uint8), 0.5).shape
    (5, 10, 3)
    """
    arr = _check_image(image)
    s = float(scale)
    if not (np.isfinite(s) and s > 0):
        raise UtrackError(f"scale must be a positive number, got {scale!r}")
    if s == 1.0:
        return arr.copy()
    Image, _, _ = require_pillow()
    h, w = arr.shape[:2]
    size = (max(1, round(w * s)), max(1, round(h * s)))
    out: ImageArray = np.array(Image.fromarray(arr, mode="RGB").resize(size, Image.LANCZOS))
    return out


def encode_png(image: ImageArray) -> bytes:
    r"""Encode an RGB image as PNG bytes.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.

    Returns
    -------
    bytes
        A PNG file.

    Examples
    --------
    >>> encode_png(np.zeros((2, 2, 3), np.uint8))[:8]
    b'\x89PNG\r\n\x1a\n'
    """
    arr = _check_image(image)
    Image, _, _ = require_pillow()
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(arr), mode="RGB").save(buf, format="PNG")
    return buf.getvalue()


def write_png(path: str | os.PathLike[str], image: ImageArray) -> None:
    """Write an RGB image as a PNG file, atomically.

    Parameters
    ----------
    path : str or PathLike
        Target file (its folder must exist).
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.
    """
    data = encode_png(image)
    with atomic_write(path, "wb") as fh:
        fh.write(data)


class VideoWriter:
    """Write RGB frames to an ``.mp4`` or ``.avi`` file with OpenCV, atomically.

    Frames go to a temporary file next to the target (same ending, so OpenCV picks the
    container); :meth:`close` renames it over the target. Leaving the ``with`` block by
    an exception removes the temporary file and keeps any old target.

    Parameters
    ----------
    path : str or PathLike
        Target; its ending (``.mp4``: MPEG-4 Part 2 ``mp4v``; ``.avi``: Motion JPEG)
        selects the codec.
    width, height : int
        Frame size in pixels; every frame must have it.
    fps : float
        Frames per second.

    Raises
    ------
    UtrackError
        On an unsupported ending, a bad size or rate, or when OpenCV cannot write.
    ImportError
        If OpenCV is not installed.
    """

    def __init__(self, path: str | os.PathLike[str], width: int, height: int, fps: float) -> None:
        self.path = os.fspath(path)
        ext = os.path.splitext(self.path)[1].lower()
        if ext not in VIDEO_CODECS:
            raise UtrackError(f"{self.path}: video files must end in {' or '.join(VIDEO_CODECS)}")
        if width < 1 or height < 1 or not (np.isfinite(fps) and fps > 0):
            raise UtrackError(f"bad video size {width}x{height} or rate {fps!r}")
        cv2 = require_cv2("writing a video")
        directory, name = os.path.split(self.path)
        self._tmp = os.path.join(directory, f".{name}.{secrets.token_hex(6)}.tmp{ext}")
        self.size = (int(width), int(height))
        self._writer: Any = cv2.VideoWriter(
            self._tmp, cv2.VideoWriter_fourcc(*VIDEO_CODECS[ext]), float(fps), self.size
        )
        if not self._writer.isOpened():
            self._discard()
            raise UtrackError(f"{self.path}: OpenCV cannot write this video (codec "
                              f"{VIDEO_CODECS[ext]!r} unavailable?)")
        self.frames = 0

    def write(self, image: npt.NDArray[np.uint8]) -> None:
        """Append one RGB frame of shape (height, width, 3)."""
        arr = _check_image(image)
        if (arr.shape[1], arr.shape[0]) != self.size:
            raise UtrackError(
                f"frame size {arr.shape[1]}x{arr.shape[0]} differs from the video's "
                f"{self.size[0]}x{self.size[1]}"
            )
        if self._writer is None:
            raise UtrackError(f"{self.path}: the video is closed")
        self._writer.write(np.ascontiguousarray(arr[:, :, ::-1]))
        self.frames += 1

    def _discard(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        with contextlib.suppress(OSError):
            os.unlink(self._tmp)

    def close(self) -> None:
        """Finish the file and move it to the target path."""
        if self._writer is None:
            return
        self._writer.release()
        self._writer = None
        if self.frames == 0:
            with contextlib.suppress(OSError):
                os.unlink(self._tmp)
            raise UtrackError(f"{self.path}: no frames were written")
        os.replace(self._tmp, self.path)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self._discard()
