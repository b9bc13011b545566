"""Colours of the pictures: one stable colour per track id, and the fixed legend colours.

Colours are RGB tuples of ints in [0, 255]. The fixed colours come from the Okabe-Ito
palette (distinguishable with the common colour-vision deficiencies) where it has a
fitting hue; every error mark also carries a text tag (``FN``, ``FP``, ``IDSW``), so
nothing is told by colour alone.
"""

from __future__ import annotations

import colorsys

__all__ = [
    "BACKGROUND",
    "DETECTION",
    "ELLIPSE",
    "FALSE_NEGATIVE",
    "FALSE_POSITIVE",
    "GROUND_TRUTH",
    "ID_SWITCH",
    "IGNORED",
    "LEGEND",
    "RELAXED",
    "RGB",
    "id_color",
]

#: An RGB colour: three ints in [0, 255].
RGB = tuple[int, int, int]

#: Blank-canvas colour (dark grey, so white detection boxes show).
BACKGROUND: RGB = (32, 32, 32)
#: Detection boxes (the detector's mean boxes).
DETECTION: RGB = (255, 255, 255)
#: 95 % confidence ellipses of the box corners (Okabe-Ito sky blue).
ELLIPSE: RGB = (86, 180, 233)
#: Relaxed boxes, enlarged to the ellipse extremities (Okabe-Ito bluish green).
RELAXED: RGB = (0, 158, 115)
#: Ground-truth boxes when no results are compared (light grey).
GROUND_TRUTH: RGB = (200, 200, 200)
#: Ground-truth boxes no track covers (Okabe-Ito orange).
FALSE_NEGATIVE: RGB = (230, 159, 0)
#: Track boxes that cover no ground truth (pure red).
FALSE_POSITIVE: RGB = (255, 0, 0)
#: Tracks whose ground truth was matched to another id before (Okabe-Ito yellow).
ID_SWITCH: RGB = (240, 228, 66)
#: Ignored boxes: zero-marked or non-target gt, tracks on distractors (dark grey).
IGNORED: RGB = (110, 110, 110)

#: Legend entries ``(label, colour, style)`` with style ``"solid"`` or ``"dashed"``.
LEGEND: tuple[tuple[str, RGB, str], ...] = (
    ("detection", DETECTION, "solid"),
    ("95 % corner ellipse", ELLIPSE, "solid"),
    ("relaxed box", RELAXED, "dashed"),
    ("track (id colour)", (150, 150, 255), "solid"),
    ("FN: missed gt", FALSE_NEGATIVE, "dashed"),
    ("FP: track on no gt", FALSE_POSITIVE, "solid"),
    ("IDSW: id switch", ID_SWITCH, "solid"),
    ("ignored", IGNORED, "dashed"),
)

#: Golden-ratio hue step: consecutive ids get well-separated hues.
_HUE_STEP = 0.6180339887498949
_SATURATION = 0.65
_VALUE = 1.0


def id_color(track_id: int) -> RGB:
    """Return the colour of a track id: the same in every frame, run and process.

    Parameters
    ----------
    track_id : int
        Any integer id.

    Returns
    -------
    tuple of int
        ``(r, g, b)`` in [0, 255], a saturated colour whose hue is
        ``(track_id * golden ratio) mod 1`` (no salted ``hash``, so it is stable).

    Examples
    --------
    >>> id_color(1) == id_color(1), id_color(1) != id_color(2)
    (True, True)
    >>> all(0 <= c <= 255 for c in id_color(-7))
    True
    """
    hue = (int(track_id) * _HUE_STEP) % 1.0
    r, g, b = colorsys.hsv_to_rgb(hue, _SATURATION, _VALUE)
    return (round(r * 255), round(g * 255), round(b * 255))
