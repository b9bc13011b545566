"""Drawing on RGB images: detection boxes, corner ellipses, relaxed boxes, tracks, errors.

Every function takes an image as a NumPy array of shape (H, W, 3), dtype uint8, RGB, and
returns a *new* array of the same shape (the input is not modified). Coordinates are
pixels, x right, y down, boxes xyxy; a box partly outside the image is clipped by the
drawing. Drawing uses Pillow (``pip install 'utrack-core[draw]'``), imported when a
function is called.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from .._typing import FloatArray
from .._validation import as_boxes
from ..ellipse import corner_ellipses, relax_boxes
from ..errors import UtrackError
from ..io.annotations import Annotations
from . import colors
from ._deps import require_pillow
from .colors import RGB, id_color
from .errors import FrameErrors

__all__ = [
    "ImageArray",
    "blank_image",
    "draw_boxes",
    "draw_caption",
    "draw_corner_ellipses",
    "draw_errors",
    "draw_legend",
    "draw_relaxed_boxes",
    "draw_tracks",
    "track_trails",
]

#: An RGB image, shape (h, w, 3), uint8.
ImageArray = npt.NDArray[np.uint8]

#: Points on the outline of a drawn ellipse.
ELLIPSE_POINTS = 72
#: Dash and gap lengths of dashed lines, pixels.
DASH_LENGTH = 6.0
DASH_GAP = 4.0
#: Text height of labels, pixels.
FONT_SIZE = 12
#: Positions tried for a label before it may cover another one.
LABEL_TRIES = 4
#: A place where a label would cover another label costs like this many label areas of
#: covered boxes (labels must stay readable; covering a box edge is the lesser evil).
LABEL_OVERLAP_PENALTY = 4.0
#: Clearance between a box outline and a label placed below, inside or beside it, pixels.
LABEL_GAP = 3
#: Background of text labels.
LABEL_BACKGROUND: RGB = (0, 0, 0)
#: Width of the halo around an id-switch box, outside the box, pixels.
HALO_WIDTH = 2
#: Ellipses with a semi-major axis below this (pixels) are drawn as a dot.
_MIN_AXIS = 0.5


def _check_image(image: Any, name: str = "image") -> ImageArray:
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise UtrackError(
            f"{name} must be an RGB array of shape (H, W, 3), got shape {arr.shape}"
        )
    if arr.dtype != np.uint8:
        raise UtrackError(
            f"{name} must have dtype uint8, got {arr.dtype} "
            "(convert with np.clip(image, 0, 255).astype(np.uint8))"
        )
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise UtrackError(f"{name} must not be empty, got shape {arr.shape}")
    return arr


def blank_image(width: int, height: int, *, color: RGB = colors.BACKGROUND) -> ImageArray:
    """Return a canvas of one colour.

    Parameters
    ----------
    width, height : int
        Size in pixels, >= 1.
    color : tuple of int, keyword-only
        ``(r, g, b)`` in [0, 255].

    Returns
    -------
    ndarray of uint8, shape (height, width, 3)

    Examples
    --------
    >>> blank_image(4, 2).shape
    (2, 4, 3)
    """
    w, h = int(width), int(height)
    if w < 1 or h < 1:
        raise UtrackError(f"width and height must be >= 1, got {width} x {height}")
    out = np.empty((h, w, 3), dtype=np.uint8)
    out[:] = np.asarray(color, dtype=np.uint8)
    return out


class _Canvas:
    """A Pillow image and its drawing context over a copy of an array."""

    def __init__(self, image: Any) -> None:
        arr = _check_image(image)
        Image, ImageDraw, ImageFont = require_pillow()
        self.image = Image.fromarray(np.ascontiguousarray(arr), mode="RGB")
        self.draw = ImageDraw.Draw(self.image)
        self._placed: list[tuple[float, float, float, float]] = []  # label rectangles
        # Labels, the legend and the caption are placed last, once every box is known,
        # so that they go where they cover the fewest boxes.
        self._boxes: list[tuple[float, float, float, float]] = []
        self._pending: list[tuple[float, float, str, RGB, tuple[float, ...] | None]] = []
        self._legend: list[tuple[str, RGB, str]] = []
        self._caption: str | None = None
        try:
            self.font = ImageFont.load_default(size=FONT_SIZE)
        except (TypeError, OSError):  # Pillow < 10.1 or without FreeType: bitmap font
            self.font = ImageFont.load_default()

    def array(self) -> ImageArray:
        self._flush()
        out: ImageArray = np.array(self.image, dtype=np.uint8)
        return out

    def _cover(self, rect: tuple[float, float, float, float]) -> float:
        """Area of `rect` over the drawn boxes (its own too) plus a penalty per label hit."""
        x0, y0, x1, y1 = rect
        area = 0.0
        if self._boxes:
            b = np.asarray(self._boxes)
            w = np.clip(np.minimum(x1, b[:, 2]) - np.maximum(x0, b[:, 0]), 0.0, None)
            h = np.clip(np.minimum(y1, b[:, 3]) - np.maximum(y0, b[:, 1]), 0.0, None)
            area = float((w * h).sum())
        hits = sum(x0 < px1 and px0 < x1 and y0 < py1 and py0 < y1
                   for px0, py0, px1, py1 in self._placed)
        return area + LABEL_OVERLAP_PENALTY * (x1 - x0) * (y1 - y0) * hits

    def _fit(self, x: float, y: float, w: float, h: float) -> tuple[float, float]:
        return (min(max(0.0, x), max(0.0, self.image.width - w)),
                min(max(0.0, y), max(0.0, self.image.height - h)))

    def _flush(self) -> None:
        if self._legend:
            self._draw_legend(self._legend)
            self._legend = []
        for x, y, text, color, own in self._pending:
            self._place_label(x, y, text, color, own)
        self._pending = []
        if self._caption is not None:
            left, _, right, _ = self.draw.textbbox((0, 0), self._caption, font=self.font)
            self._place_label(self.image.width - (right - left) - 8, self.image.height - 2,
                              self._caption, (255, 255, 255), None, fixed=True)
            self._caption = None

    # -------------------------------------------------------------- primitives
    def line(
        self, points: FloatArray, color: RGB, width: int, *, dashed: bool = False
    ) -> None:
        """Polyline through `points` (N, 2)."""
        if len(points) < 2:
            return
        if not dashed:
            self.draw.line([tuple(p) for p in points.tolist()], fill=color, width=width,
                           joint="curve")
            return
        period = DASH_LENGTH + DASH_GAP
        offset = 0.0  # distance along the line at the start of the segment
        for a, b in itertools.pairwise(points):
            length = float(np.hypot(*(b - a)))
            if length == 0.0:
                continue
            direction = (b - a) / length
            s = -(offset % period)
            while s < length:
                start, stop = max(s, 0.0), min(s + DASH_LENGTH, length)
                if stop > start:
                    p, q = a + start * direction, a + stop * direction
                    self.draw.line([(p[0], p[1]), (q[0], q[1])], fill=color, width=width)
                s += period
            offset += length

    def rectangle(self, box: FloatArray, color: RGB, width: int, *, dashed: bool = False) -> None:
        x1, y1, x2, y2 = (float(v) for v in box)
        self._boxes.append((x1, y1, x2, y2))
        if not dashed:
            self.draw.rectangle([x1, y1, x2, y2], outline=color, width=width)
            return
        corners = np.array([[x1, y1], [x2, y1], [x2, y2], [x1, y2], [x1, y1]])
        self.line(corners, color, width, dashed=True)

    def ellipse(
        self, center: FloatArray, semi_axes: FloatArray, angle: float, color: RGB, width: int
    ) -> None:
        a, b = float(semi_axes[0]), float(semi_axes[1])
        cx, cy = float(center[0]), float(center[1])
        if a < _MIN_AXIS:
            self.draw.point([(cx, cy)], fill=color)
            return
        t = np.linspace(0.0, 2.0 * np.pi, ELLIPSE_POINTS + 1)
        u = np.array([np.cos(angle), np.sin(angle)])  # major axis; y down
        v = np.array([-np.sin(angle), np.cos(angle)])
        pts = np.array([cx, cy]) + a * np.cos(t)[:, None] * u + b * np.sin(t)[:, None] * v
        self.line(pts, color, width)

    def label(
        self, x: float, y: float, text: str, color: RGB, own: Any = None
    ) -> None:
        """Text on a dark background, preferably with its bottom-left at (x, y).

        Drawn when the picture is finished: of the places above, below, beside or inside
        the top of its box `own` and stacked higher up, it takes the one that covers the
        least box area (its own box included) and the fewest labels, kept inside the image.
        """
        self._pending.append((x, y, text, color, None if own is None else tuple(own)))

    def _place_label(
        self, x: float, y: float, text: str, color: RGB, own: Any, *, fixed: bool = False
    ) -> None:
        left, top, right, bottom = self.draw.textbbox((0, 0), text, font=self.font)
        w, h = right - left + 4, bottom - top + 2
        spots = [(x, y - h)]
        if not fixed:
            spots += [(x, y - h - k * h) for k in range(1, LABEL_TRIES)]
            if own is not None:
                gap = LABEL_GAP
                spots += [(own[0], own[3] + gap), (own[0] + gap, own[1] + gap),
                          (own[2] + gap, own[1])]
        best = self._fit(spots[0][0], spots[0][1], w, h)
        best_cost = np.inf
        for sx, sy in spots:
            x0, y0 = self._fit(sx, sy, w, h)
            cost = self._cover((x0, y0, x0 + w, y0 + h))
            if cost < best_cost:  # the first of equal places wins: above the box
                best, best_cost = (x0, y0), cost
        x0, y0 = best
        self._placed.append((x0, y0, x0 + w, y0 + h))
        self.draw.rectangle([x0, y0, x0 + w - 1, y0 + h - 1], fill=LABEL_BACKGROUND)
        self.draw.text((x0 + 2 - left, y0 + 1 - top), text, fill=color, font=self.font)

    # ------------------------------------------------------------ composites
    def boxes(
        self,
        boxes: FloatArray,
        color: RGB | Sequence[RGB],
        width: int,
        *,
        dashed: bool = False,
        labels: Sequence[str] | None = None,
    ) -> None:
        cols = _colors(color, len(boxes))
        for k, box in enumerate(boxes):
            self.rectangle(box, cols[k], width, dashed=dashed)
            if labels is not None and labels[k]:
                self.label(float(box[0]), float(box[1]), labels[k], cols[k], box)

    def corner_ellipses(
        self, boxes: FloatArray, covariances: Any, prob: float, color: RGB, width: int
    ) -> None:
        if len(boxes) == 0:
            return
        ell = corner_ellipses(boxes, covariances, prob=prob)
        for e in (ell.top_left, ell.bottom_right):
            for k in range(len(boxes)):
                self.ellipse(e.center[k], e.semi_axes[k], float(e.angle[k]), color, width)

    def tracks(
        self,
        ids: Sequence[int],
        boxes: FloatArray,
        width: int,
        trails: Mapping[int, FloatArray] | None,
        show_ids: bool,
    ) -> None:
        if trails:
            for tid, pts in trails.items():
                self.line(np.asarray(pts, dtype=np.float64), id_color(tid), max(1, width - 1))
        for tid, box in zip(ids, boxes, strict=True):
            c = id_color(int(tid))
            self.rectangle(box, c, width)
            if show_ids:
                self.label(float(box[0]), float(box[1]), str(int(tid)), c, box)

    def errors(self, errors: FrameErrors, width: int, show_ignored: bool) -> None:
        e = errors
        if show_ignored:
            for box in e.gt_boxes[e.gt_ignored]:
                self.rectangle(box, colors.IGNORED, 1, dashed=True)
            for box in e.track_boxes[e.track_ignored]:
                self.rectangle(box, colors.IGNORED, 1, dashed=True)
        for k in np.flatnonzero(e.false_negative):
            box = e.gt_boxes[k]
            self.rectangle(box, colors.FALSE_NEGATIVE, width, dashed=True)
            self.label(float(box[0]), float(box[3]) + FONT_SIZE + 3,
                       f"FN {int(e.gt_ids[k])}", colors.FALSE_NEGATIVE, box)
        for k in np.flatnonzero(e.false_positive):
            box = e.track_boxes[k]
            self.rectangle(box, colors.FALSE_POSITIVE, width)
            self.label(float(box[0]), float(box[1]), f"FP {int(e.track_ids[k])}",
                       colors.FALSE_POSITIVE, box)
        for (_, t), switch, prev in zip(e.matches, e.id_switch, e.previous_track_id,
                                        strict=True):
            box, tid = e.track_boxes[t], int(e.track_ids[t])
            if switch:
                halo = box + np.array([-HALO_WIDTH, -HALO_WIDTH, HALO_WIDTH, HALO_WIDTH])
                self.rectangle(halo, colors.ID_SWITCH, HALO_WIDTH)
                self.rectangle(box, id_color(tid), width)
                self.label(float(box[0]), float(box[1]), f"IDSW {int(prev)}->{tid}",
                           colors.ID_SWITCH, box)
            else:
                self.rectangle(box, id_color(tid), width)
                self.label(float(box[0]), float(box[1]), str(tid), id_color(tid), box)

    def legend(self, entries: Sequence[tuple[str, RGB, str]]) -> None:
        """Draw a legend when the picture is finished, in the corner covering fewest boxes."""
        self._legend = list(entries)

    def _draw_legend(self, entries: Sequence[tuple[str, RGB, str]]) -> None:
        sizes = [self.draw.textbbox((0, 0), text, font=self.font) for text, _, _ in entries]
        row = max(b[3] - b[1] for b in sizes) + 4
        swatch = 18
        w = swatch + 8 + max(b[2] - b[0] for b in sizes) + 8
        h = row * len(entries) + 6
        W, H = self.image.width, self.image.height
        corners = [(4.0, 4.0), (W - 5.0 - w, 4.0), (4.0, H - 5.0 - h), (W - 5.0 - w, H - 5.0 - h)]
        costs = [self._cover((max(cx, 0.0), max(cy, 0.0), cx + w, cy + h))
                 for cx, cy in corners]
        ox, oy = corners[int(np.argmin(costs))]  # top left unless it covers more boxes
        ox, oy = max(ox, 0.0), max(oy, 0.0)
        self._placed.append((ox, oy, ox + w, oy + h))
        self.draw.rectangle([ox, oy, ox + w, oy + h], fill=(0, 0, 0))
        for k, (text, color, style) in enumerate(entries):
            y = oy + 3 + k * row + row / 2
            self.line(np.array([[ox + 6.0, y], [ox + 6.0 + swatch, y]]), color, 2,
                      dashed=style == "dashed")
            top = sizes[k][1]
            self.draw.text((ox + 6 + swatch + 6, oy + 3 + k * row + 2 - top), text,
                           fill=(255, 255, 255), font=self.font)

    def caption(self, text: str) -> None:
        """Write `text` in the bottom-right corner when the picture is finished."""
        self._caption = text


def _colors(color: RGB | Sequence[RGB], n: int) -> list[RGB]:
    arr = np.asarray(color, dtype=np.int64)
    if arr.shape == (3,):
        return [tuple(int(c) for c in arr)] * n  # type: ignore[list-item]
    if arr.shape != (n, 3):
        raise UtrackError(f"color must be one (r, g, b) or {n} of them, got shape {arr.shape}")
    return [tuple(int(c) for c in row) for row in arr]  # type: ignore[misc]


def _check_width(width: int) -> int:
    w = int(width)
    if w < 1:
        raise UtrackError(f"width must be >= 1 pixel, got {width!r}")
    return w


def draw_boxes(
    image: ImageArray,
    boxes: npt.ArrayLike,
    *,
    color: RGB | Sequence[RGB] = colors.DETECTION,
    width: int = 1,
    dashed: bool = False,
    labels: Sequence[str] | None = None,
) -> ImageArray:
    """Draw box outlines (e.g. detections).

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.
    boxes : array_like, shape (N, 4)
        xyxy boxes in pixels.
    color : (r, g, b) or sequence of N of them, keyword-only
        Outline colour(s).
    width : int, keyword-only
        Line width in pixels.
    dashed : bool, keyword-only
        Dashed outlines.
    labels : sequence of str, optional, keyword-only
        N texts drawn above the top-left corners (empty strings draw nothing).

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        A new image.

    Raises
    ------
    UtrackError
        On an invalid image, boxes, colours, width or label count.

    Examples
    --------
    >>> out = draw_boxes(blank_image(20, 10), [[2, 2, 8, 6]])
    >>> out.shape, out[2, 5].tolist(), out[4, 5].tolist()
    ((10, 20, 3), [255, 255, 255], [32, 32, 32])
    """
    b = as_boxes(boxes)
    w = _check_width(width)
    if labels is not None and len(labels) != len(b):
        raise UtrackError(f"labels must have {len(b)} entries, got {len(labels)}")
    canvas = _Canvas(image)
    canvas.boxes(b, color, w, dashed=dashed, labels=labels)
    return canvas.array()


def draw_corner_ellipses(
    image: ImageArray,
    boxes: npt.ArrayLike,
    covariances: npt.ArrayLike,
    *,
    prob: float = 0.95,
    color: RGB = colors.ELLIPSE,
    width: int = 1,
) -> ImageArray:
    """Draw the confidence ellipses of both corners of each box (SPEC section 1).

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.
    boxes : array_like, shape (N, 4)
        Mean boxes, xyxy pixels.
    covariances : array_like, shape (N, 4, 4)
        Box covariances over ``(x1, y1, x2, y2)``, pixels squared.
    prob : float, keyword-only
        Probability mass inside each ellipse (0.95: the paper's ellipses).
    color : (r, g, b), keyword-only
        Outline colour.
    width : int, keyword-only
        Line width in pixels.

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        A new image with the ellipses from
        :func:`~utrack_core.ellipse.corner_ellipses`, centred on ``(x1, y1)`` and
        ``(x2, y2)``, major axis at its angle from +x toward +y (clockwise on screen).

    Raises
    ------
    UtrackError
        On an invalid image, boxes or covariances.

    Examples
    --------
    Variance 25 along x only: the top-left ellipse spans ``5 * sqrt(5.99) = 12.2`` px
    either side of (20, 20) horizontally and is flat vertically:

    >>> cov = np.diag([25.0, 0.0, 0.0, 0.0])[None]
    >>> out = draw_corner_ellipses(blank_image(40, 40), [[20, 20, 30, 30]], cov)
    >>> out[20, 9].tolist(), out[20, 31].tolist(), out[14, 20].tolist()
    ([86, 180, 233], [86, 180, 233], [32, 32, 32])
    """
    b = as_boxes(boxes)
    w = _check_width(width)
    canvas = _Canvas(image)
    canvas.corner_ellipses(b, covariances, prob, color, w)
    return canvas.array()


def draw_relaxed_boxes(
    image: ImageArray,
    boxes: npt.ArrayLike,
    covariances: npt.ArrayLike,
    *,
    prob: float = 0.95,
    color: RGB = colors.RELAXED,
    width: int = 1,
    dashed: bool = True,
) -> ImageArray:
    """Draw the relaxed boxes: each box enlarged to its corner ellipses (SPEC section 3).

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.
    boxes : array_like, shape (N, 4)
        Mean boxes, xyxy pixels.
    covariances : array_like, shape (N, 4, 4)
        Box covariances over ``(x1, y1, x2, y2)``, pixels squared.
    prob : float, keyword-only
        Probability mass of the ellipses.
    color : (r, g, b), keyword-only
        Outline colour.
    width : int, keyword-only
        Line width in pixels.
    dashed : bool, keyword-only
        Dashed outlines (default), to tell them from detections.

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        A new image with the boxes of :func:`~utrack_core.ellipse.relax_boxes`.

    Raises
    ------
    UtrackError
        On an invalid image, boxes or covariances.

    Examples
    --------
    >>> r2 = -2 * np.log(0.05)
    >>> cov = np.diag([4 / r2, 4 / r2, 4 / r2, 4 / r2])[None]  # half-extents 2 px
    >>> out = draw_relaxed_boxes(blank_image(30, 30), [[10, 10, 20, 20]], cov, dashed=False)
    >>> out[8, 15].tolist(), out[10, 15].tolist()
    ([0, 158, 115], [32, 32, 32])
    """
    relaxed = relax_boxes(boxes, covariances, prob=prob)
    w = _check_width(width)
    canvas = _Canvas(image)
    canvas.boxes(relaxed, color, w, dashed=dashed)
    return canvas.array()


def draw_tracks(
    image: ImageArray,
    ids: npt.ArrayLike,
    boxes: npt.ArrayLike,
    *,
    trails: Mapping[int, npt.ArrayLike] | None = None,
    width: int = 2,
    show_ids: bool = True,
) -> ImageArray:
    """Draw track boxes in their id colours, with their ids and trails.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.
    ids : array_like of int, shape (K,)
        Track ids; each id has a fixed colour (:func:`~utrack_core.viz.colors.id_color`).
    boxes : array_like, shape (K, 4)
        Track boxes, xyxy pixels.
    trails : mapping of int to array_like of shape (L, 2), optional, keyword-only
        Past box centres ``(x, y)`` per id, oldest first (:func:`track_trails`), drawn as
        polylines in the id colour.
    width : int, keyword-only
        Box line width in pixels.
    show_ids : bool, keyword-only
        Write each id above its box.

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        A new image.

    Raises
    ------
    UtrackError
        On an invalid image, boxes, ids of the wrong length, or trails not of shape (L, 2).

    Examples
    --------
    >>> out = draw_tracks(blank_image(40, 40), [3], [[5, 5, 30, 30]], show_ids=False)
    >>> out[5, 20].tolist() == list(id_color(3))
    True
    """
    b = as_boxes(boxes)
    track_ids = np.asarray(ids).reshape(-1)
    if len(track_ids) != len(b):
        raise UtrackError(f"ids must have {len(b)} entries (one per box), got {len(track_ids)}")
    w = _check_width(width)
    clean: dict[int, FloatArray] = {}
    for tid, pts in (trails or {}).items():
        arr = np.asarray(pts, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 2 or not np.isfinite(arr).all():
            raise UtrackError(
                f"trail of id {tid} must be finite (L, 2) points, got shape {arr.shape}"
            )
        clean[int(tid)] = arr
    canvas = _Canvas(image)
    canvas.tracks([int(i) for i in track_ids], b, w, clean, show_ids)
    return canvas.array()


def draw_errors(
    image: ImageArray, errors: FrameErrors, *, width: int = 2, show_ignored: bool = True
) -> ImageArray:
    """Draw one frame's CLEAR decisions: matches, false negatives, false positives, id switches.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.
    errors : FrameErrors
        One frame of :func:`~utrack_core.viz.clear_frame_errors`.
    width : int, keyword-only
        Line width in pixels.
    show_ignored : bool, keyword-only
        Draw ignored gt and track boxes (thin, dashed, grey).

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        A new image: matched tracks in their id colour with the id; false negatives as
        dashed orange gt boxes tagged ``FN <gt id>`` below; false positives red, tagged
        ``FP <track id>``; id switches with a yellow halo, tagged
        ``IDSW <previous id>-><id>``.

    Raises
    ------
    UtrackError
        On an invalid image or width.

    Examples
    --------
    >>> from utrack_core.viz import clear_frame_errors
    >>> gt = {1: Annotations(ids=[1], boxes=[[5., 5., 20., 20.]])}
    >>> res = {1: Annotations(ids=[4], boxes=[[22., 22., 35., 35.]])}
    >>> out = draw_errors(blank_image(80, 80), clear_frame_errors(gt, res)[0])
    >>> out[30, 22].tolist(), out[5, 7].tolist()  # an FP side and an FN dash
    ([255, 0, 0], [230, 159, 0])
    """
    if not isinstance(errors, FrameErrors):
        raise UtrackError(f"errors must be a FrameErrors, got {type(errors).__name__}")
    w = _check_width(width)
    canvas = _Canvas(image)
    canvas.errors(errors, w, show_ignored)
    return canvas.array()


def draw_legend(
    image: ImageArray, entries: Sequence[tuple[str, RGB, str]] = colors.LEGEND
) -> ImageArray:
    """Draw a legend box in the top-left corner.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.
    entries : sequence of (str, (r, g, b), str)
        ``(text, colour, style)`` with style ``"solid"`` or ``"dashed"``; default
        :data:`~utrack_core.viz.colors.LEGEND`.

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        A new image.

    Examples
    --------
    >>> out = draw_legend(blank_image(200, 200), [("detection", (255, 255, 255), "solid")])
    >>> out[5, 5].tolist()
    [0, 0, 0]
    """
    for _, _, style in entries:
        if style not in ("solid", "dashed"):
            raise UtrackError(f"legend style must be 'solid' or 'dashed', got {style!r}")
    canvas = _Canvas(image)
    canvas.legend(list(entries))
    return canvas.array()


def draw_caption(image: ImageArray, text: str) -> ImageArray:
    """Write `text` (e.g. the frame number) in the bottom-right corner.

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W, 3)
        RGB image.
    text : str
        One line.

    Returns
    -------
    ndarray of uint8, shape (H, W, 3)
        A new image.

    Examples
    --------
    >>> out = draw_caption(blank_image(120, 40), "frame 7")
    >>> bool((out != blank_image(120, 40)).any())
    True
    """
    canvas = _Canvas(image)
    canvas.caption(str(text))
    return canvas.array()


def track_trails(
    results: Mapping[int, Annotations], frame: int, length: int
) -> dict[int, FloatArray]:
    """Recent box centres of the tracks present at `frame`.

    Parameters
    ----------
    results : mapping of int to Annotations
        Tracker output per frame (:func:`~utrack_core.io.read_mot_results`).
    frame : int
        The current frame.
    length : int
        Number of frames looked back, `frame` included (>= 0; 0 gives no trails).

    Returns
    -------
    dict of int to ndarray of float64, shape (L, 2)
        For each id at `frame`, its box centres ``(x, y)`` in pixels in frames
        ``frame - length + 1 ... frame`` where it appears, oldest first; L >= 1.

    Examples
    --------
    >>> res = {1: Annotations(ids=[2], boxes=[[0., 0., 2., 2.]]),
    ...        2: Annotations(ids=[2], boxes=[[2., 0., 4., 2.]])}
    >>> track_trails(res, 2, 5)[2].tolist()
    [[1.0, 1.0], [3.0, 1.0]]
    """
    n = int(length)
    if n < 0:
        raise UtrackError(f"length must be >= 0, got {length!r}")
    current = results.get(int(frame))
    if current is None or n == 0:
        return {}
    wanted = set(current.ids.tolist())
    points: dict[int, list[FloatArray]] = {i: [] for i in wanted}
    for f in range(int(frame) - n + 1, int(frame) + 1):
        ann = results.get(f)
        if ann is None:
            continue
        centres = 0.5 * (ann.boxes[:, :2] + ann.boxes[:, 2:])
        for tid, c in zip(ann.ids.tolist(), centres, strict=True):
            if tid in wanted:
                points[tid].append(c)
    return {tid: np.array(p, dtype=np.float64).reshape(-1, 2) for tid, p in points.items()}
