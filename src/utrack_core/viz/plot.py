"""Plots of the localisation uncertainty: ellipse size against the actual corner error.

For detections with covariances matched to ground truth (IoU >= 0.5), the plot shows
how large the 95 % corner ellipses are against how far the corners really are from the
gt corners, both relative to the box height. A useful uncertainty puts the points near a
rising band: big ellipses where the errors are big. Drawn with Pillow alone (the
``draw`` extra), so it needs no matplotlib.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Mapping
from typing import NamedTuple

import numpy as np

from .._typing import BoolArray, FloatArray, IntArray
from ..detections import Detections
from ..ellipse import chi2_2dof_quantile, corner_ellipses
from ..errors import UtrackError
from ..eval.probabilistic import match_boxes_by_iou
from ..io.annotations import Annotations
from . import colors
from .draw import ImageArray, _Canvas, blank_image

__all__ = ["UncertaintyPoints", "plot_uncertainty", "uncertainty_points"]

#: IoU for matching a detection to a gt box.
MATCH_IOU = 0.5
#: Axis limit (both axes, one scale): this quantile of each coordinate, so that a few
#: outliers do not squash the rest; points beyond it are drawn on the border.
AXIS_QUANTILE = 0.99
#: Margins of the plot area, pixels (left, top, right, bottom).
_MARGINS = (58, 46, 16, 44)
_POINT_RADIUS = 2
_INSIDE: colors.RGB = colors.RELAXED
_OUTSIDE: colors.RGB = colors.FALSE_POSITIVE
_PLOT_BACKGROUND: colors.RGB = (255, 255, 255)
_INK: colors.RGB = (0, 0, 0)
_GRID: colors.RGB = (225, 225, 225)


class UncertaintyPoints(NamedTuple):
    """One point per matched detection (K of them).

    Attributes
    ----------
    ellipse_size : ndarray of float64, shape (K,)
        Mean semi-major axis of the two 95 % corner ellipses divided by the detected box
        height (dimensionless).
    corner_error : ndarray of float64, shape (K,)
        Mean Euclidean distance of the two detected corners to the gt corners, divided by
        the detected box height.
    inside : ndarray of bool, shape (K,)
        Both gt corners lie inside their ellipses (Mahalanobis distance squared at most
        the chi-square(2) quantile); False where a corner block is singular.
    frames : ndarray of int64, shape (K,)
        Frame of each point.
    """

    ellipse_size: FloatArray
    corner_error: FloatArray
    inside: BoolArray
    frames: IntArray


def uncertainty_points(
    detections: Iterable[tuple[int, Detections]] | Mapping[int, Detections],
    gt: Iterable[tuple[int, Annotations]] | Mapping[int, Annotations],
    *,
    frames: Collection[int] | None = None,
    iou_threshold: float = MATCH_IOU,
    prob: float = 0.95,
) -> UncertaintyPoints:
    """Pair each detection's ellipse size with its actual corner error.

    Parameters
    ----------
    detections : iterable of (int, Detections) or mapping of int to Detections
        Per frame; frames whose detections have no covariances are skipped.
    gt : iterable of (int, Annotations) or mapping of int to Annotations
        Ground truth per frame; rows with ``ignore`` set are not used.
    frames : collection of int, optional, keyword-only
        Only use these frames.
    iou_threshold : float, keyword-only
        Greedy one-to-one matching by IoU (:func:`~utrack_core.eval.match_boxes_by_iou`).
    prob : float, keyword-only
        Probability mass of the ellipses.

    Returns
    -------
    UncertaintyPoints
        Empty arrays when nothing matches.

    Raises
    ------
    UtrackError
        On invalid inputs or `prob` outside (0, 1).

    Examples
    --------
    >>> cov = np.eye(4)[None] * 4.0  # sd 2 px per coordinate
    >>> dets = {1: Detections(boxes=[[0., 0., 10., 20.]], scores=[0.9], covariances=cov)}
    >>> gt = {1: Annotations(ids=[1], boxes=[[0., 0., 10., 22.]])}  # bottom corner 2 px off
    >>> p = uncertainty_points(dets, gt)
    >>> round(float(p.ellipse_size[0]), 3), float(p.corner_error[0]), p.inside.tolist()
    (0.245, 0.05, [True])
    """
    r2 = chi2_2dof_quantile(prob)
    det_items = detections.items() if isinstance(detections, Mapping) else detections
    gt_map = dict(gt.items() if isinstance(gt, Mapping) else gt)
    sizes: list[FloatArray] = []
    errors: list[FloatArray] = []
    inside: list[BoolArray] = []
    where: list[IntArray] = []
    for frame, dets in det_items:
        if frames is not None and frame not in frames:
            continue
        g = gt_map.get(frame)
        if g is None or dets.covariances is None or len(dets) == 0:
            continue
        gt_boxes = g.boxes[~g.ignore]
        pairs = match_boxes_by_iou(dets.boxes, gt_boxes, iou_threshold=iou_threshold)
        if len(pairs) == 0:
            continue
        boxes = dets.boxes[pairs[:, 0]]
        covs = dets.covariances[pairs[:, 0]]
        target = gt_boxes[pairs[:, 1]]
        height = np.maximum(boxes[:, 3] - boxes[:, 1], 1.0)
        ell = corner_ellipses(boxes, covs, prob=prob)
        a = 0.5 * (ell.top_left.semi_axes[:, 0] + ell.bottom_right.semi_axes[:, 0])
        diff = (target - boxes).reshape(-1, 2, 2)  # (K, corner, xy)
        dist = np.hypot(diff[..., 0], diff[..., 1]).mean(axis=1)
        d2 = np.stack([_mahalanobis_sq(covs[:, s, s], diff[:, k])
                       for k, s in enumerate((slice(0, 2), slice(2, 4)))], axis=1)
        sizes.append(a / height)
        errors.append(dist / height)
        inside.append(np.asarray((d2 <= r2).all(axis=1), dtype=bool))
        where.append(np.full(len(pairs), int(frame), dtype=np.int64))
    if not sizes:
        return UncertaintyPoints(np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool),
                                 np.zeros(0, dtype=np.int64))
    return UncertaintyPoints(np.concatenate(sizes), np.concatenate(errors),
                             np.concatenate(inside), np.concatenate(where))


def _mahalanobis_sq(cov: FloatArray, diff: FloatArray) -> FloatArray:
    """``d^T C^-1 d`` for (K, 2, 2) blocks and (K, 2) offsets; +inf where C is singular."""
    a, b, d = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
    det = a * d - b * b
    x, y = diff[:, 0], diff[:, 1]
    num = d * x * x - 2.0 * b * x * y + a * y * y
    ok = det > 0
    out = np.full(len(cov), np.inf)
    out[ok] = num[ok] / det[ok]
    return out


def _spearman(x: FloatArray, y: FloatArray) -> float:
    """Rank correlation (ties ranked by order); NaN for fewer than 3 points or no spread."""
    if len(x) < 3:
        return math.nan
    rx = np.argsort(np.argsort(x, kind="stable"), kind="stable").astype(np.float64)
    ry = np.argsort(np.argsort(y, kind="stable"), kind="stable").astype(np.float64)
    rx -= rx.mean()
    ry -= ry.mean()
    den = math.sqrt(float(rx @ rx) * float(ry @ ry))
    return float(rx @ ry) / den if den > 0 else math.nan


def _nice_step(span: float, target: int = 5) -> float:
    raw = span / target
    power = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if raw <= m * power:
            return m * power
    return 10.0 * power


def plot_uncertainty(
    points: UncertaintyPoints,
    *,
    width: int = 640,
    height: int = 480,
    title: str = "95 % corner ellipse size vs corner error",
) -> ImageArray:
    """Scatter plot of :func:`uncertainty_points` as an RGB image.

    Parameters
    ----------
    points : UncertaintyPoints
        The data; may be empty (the plot then says so).
    width, height : int, keyword-only
        Image size in pixels (at least 200 x 150).
    title : str, keyword-only
        Text at the top.

    Returns
    -------
    ndarray of uint8, shape (height, width, 3)
        x: ellipse size / box height; y: corner error / box height, on the same scale,
        with the line ``y = x`` (the error equals the semi-major axis). Green points have
        both gt corners inside their ellipses, red ones do not; the footer gives the
        count, the share inside and the Spearman rank correlation.

    Raises
    ------
    UtrackError
        If the size is too small.

    Examples
    --------
    >>> p = UncertaintyPoints(np.array([0.1, 0.2]), np.array([0.05, 0.3]),
    ...                       np.array([True, False]), np.array([1, 2]))
    >>> plot_uncertainty(p, width=320, height=240).shape
    (240, 320, 3)
    """
    w, h = int(width), int(height)
    if w < 200 or h < 150:
        raise UtrackError(f"the plot needs at least 200 x 150 pixels, got {width} x {height}")
    canvas = _Canvas(blank_image(w, h, color=_PLOT_BACKGROUND))
    draw = canvas.draw
    left, top, right, bottom = _MARGINS
    x0, y0, x1, y1 = left, top, w - right, h - bottom  # plot area, y1 at the bottom
    x, y = points.ellipse_size, points.corner_error
    limit = 1.0
    if len(x):
        limit = 1.05 * max(float(np.quantile(x, AXIS_QUANTILE)),
                           float(np.quantile(y, AXIS_QUANTILE)))
    if not limit > 0:
        limit = 1.0
    step = _nice_step(limit)

    def sx(v: FloatArray) -> FloatArray:
        return x0 + np.clip(v / limit, 0.0, 1.0) * (x1 - x0)

    def sy(v: FloatArray) -> FloatArray:
        return y1 - np.clip(v / limit, 0.0, 1.0) * (y1 - y0)

    ticks = np.arange(0.0, limit + 1e-12, step)
    for t in ticks:
        px, py = float(sx(np.array(t))), float(sy(np.array(t)))
        draw.line([(px, y0), (px, y1)], fill=_GRID)
        draw.line([(x0, py), (x1, py)], fill=_GRID)
        label = f"{t:g}"
        lb = draw.textbbox((0, 0), label, font=canvas.font)
        draw.text((px - (lb[2] - lb[0]) / 2, y1 + 4), label, fill=_INK, font=canvas.font)
        draw.text((x0 - (lb[2] - lb[0]) - 6, py - (lb[3] - lb[1]) / 2 - lb[1]), label,
                  fill=_INK, font=canvas.font)
    draw.rectangle([x0, y0, x1, y1], outline=_INK)
    draw.line([(x0, y1), (x1, y0)], fill=(120, 120, 120), width=1)  # y = x
    order = np.argsort(points.inside, kind="stable")  # outside first, inside on top
    for k in order:
        px, py = float(sx(x[k])), float(sy(y[k]))
        c = _INSIDE if points.inside[k] else _OUTSIDE
        r = _POINT_RADIUS
        draw.ellipse([px - r, py - r, px + r, py + r], fill=c)
    draw.text((x0, 8), title, fill=_INK, font=canvas.font)
    draw.text(((x0 + x1) / 2 - 150, h - 18),
              "mean corner semi-major axis / box height (y = x: grey line)",
              fill=_INK, font=canvas.font)
    yl = "corner error / box height"
    lb = draw.textbbox((0, 0), yl, font=canvas.font)
    # rotated text: draw it on a strip and paste it turned
    strip = _Canvas(blank_image(lb[2] - lb[0] + 4, lb[3] - lb[1] + 4, color=_PLOT_BACKGROUND))
    strip.draw.text((2 - lb[0], 2 - lb[1]), yl, fill=_INK, font=strip.font)
    rotated = strip.image.rotate(90, expand=True)
    canvas.image.paste(rotated, (4, int((y0 + y1) / 2 - rotated.height / 2)))
    n = len(x)
    if n:
        rho = _spearman(x, y)
        footer = (f"n = {n}   both corners inside: {100 * points.inside.mean():.0f} %   "
                  f"Spearman rho = {rho:.2f}")
    else:
        footer = "no detection with a covariance matched the ground truth"
    fb = draw.textbbox((0, 0), footer, font=canvas.font)
    draw.text((x1 - (fb[2] - fb[0]), 26), footer, fill=_INK, font=canvas.font)
    return canvas.array()
