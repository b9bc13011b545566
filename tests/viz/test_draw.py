"""Drawing functions: shapes kept, pixels where the geometry says, inputs untouched."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from utrack_core.ellipse import CHI2_2DOF_95
from utrack_core.errors import UtrackError
from utrack_core.io import Annotations
from utrack_core.viz import (
    blank_image,
    clear_frame_errors,
    colors,
    draw_boxes,
    draw_caption,
    draw_corner_ellipses,
    draw_errors,
    draw_legend,
    draw_relaxed_boxes,
    draw_tracks,
    id_color,
    track_trails,
)

pytest.importorskip("PIL", reason="drawing needs Pillow (pip install 'utrack-core[draw]')")

BG = list(colors.BACKGROUND)


def changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a != b).any(axis=2)


def test_draw_boxes_keeps_size_and_marks_edges() -> None:
    img = blank_image(64, 48)
    before = img.copy()
    out = draw_boxes(img, [[10, 5, 30, 25]], color=(255, 0, 0))
    assert out.shape == (48, 64, 3) and out.dtype == np.uint8
    np.testing.assert_array_equal(img, before)  # input untouched
    assert out[5, 20].tolist() == [255, 0, 0]  # top edge
    assert out[25, 20].tolist() == [255, 0, 0]  # bottom edge
    assert out[15, 10].tolist() == [255, 0, 0]  # left edge
    assert out[15, 20].tolist() == BG  # inside
    assert out[40, 50].tolist() == BG  # far away
    mask = changed(out, img)
    ys, xs = np.nonzero(mask)
    assert (xs.min(), xs.max(), ys.min(), ys.max()) == (10, 30, 5, 25)


def test_draw_boxes_empty_and_per_box_colours() -> None:
    img = blank_image(20, 20)
    np.testing.assert_array_equal(draw_boxes(img, np.zeros((0, 4))), img)
    out = draw_boxes(img, [[1, 1, 5, 5], [10, 10, 15, 15]], color=[(255, 0, 0), (0, 255, 0)])
    assert out[1, 3].tolist() == [255, 0, 0] and out[10, 12].tolist() == [0, 255, 0]


def test_dashed_box_has_gaps() -> None:
    out = draw_boxes(blank_image(60, 20), [[2, 2, 52, 15]], dashed=True)
    top = changed(out, blank_image(60, 20))[2, 2:53]
    assert 0.4 < top.mean() < 0.8  # dashes 6 on, 4 off


def test_labels_are_written_above_the_box() -> None:
    img = blank_image(80, 60)
    out = draw_boxes(img, [[20, 30, 60, 50]], labels=["7"])
    assert changed(out, img)[15:29, 20:40].any()


@pytest.mark.parametrize(
    ("image", "match"),
    [
        (np.zeros((10, 10), np.uint8), r"shape \(H, W, 3\)"),
        (np.zeros((10, 10, 3), np.float64), "dtype uint8"),
        (np.zeros((0, 10, 3), np.uint8), "must not be empty"),
    ],
)
def test_bad_image_is_rejected(image: np.ndarray, match: str) -> None:
    with pytest.raises(UtrackError, match=match):
        draw_boxes(image, [[0, 0, 1, 1]])


def test_bad_arguments_are_rejected() -> None:
    img = blank_image(10, 10)
    with pytest.raises(UtrackError, match="width must be >= 1"):
        draw_boxes(img, [[0, 0, 1, 1]], width=0)
    with pytest.raises(UtrackError, match="labels must have 1 entries"):
        draw_boxes(img, [[0, 0, 1, 1]], labels=["a", "b"])
    with pytest.raises(UtrackError, match="color must be one"):
        draw_boxes(img, [[0, 0, 1, 1]], color=[(1, 2, 3), (4, 5, 6)])
    with pytest.raises(UtrackError, match="xyxy"):
        draw_boxes(img, [[5, 5, 1, 1]])
    with pytest.raises(UtrackError, match="width and height"):
        blank_image(0, 5)


def test_corner_ellipse_is_where_the_covariance_puts_it() -> None:
    # top-left corner at (50, 50): major axis 30 degrees from +x toward +y (clockwise on
    # screen), 95 % semi-axes 20 and 5 px
    theta = np.deg2rad(30.0)
    u = np.array([np.cos(theta), np.sin(theta)])
    v = np.array([-np.sin(theta), np.cos(theta)])
    a, b = 20.0, 5.0
    block = (a**2 * np.outer(u, u) + b**2 * np.outer(v, v)) / CHI2_2DOF_95
    cov = np.zeros((1, 4, 4))
    cov[0, :2, :2] = block
    img = blank_image(120, 120)
    out = draw_corner_ellipses(img, [[50, 50, 90, 100]], cov, color=(255, 255, 0))
    mask = changed(out, img)

    def near(p: np.ndarray) -> bool:
        x, y = np.round(p).astype(int)
        return bool(mask[y - 1 : y + 2, x - 1 : x + 2].any())

    c = np.array([50.0, 50.0])
    assert near(c + a * u) and near(c - a * u)  # major-axis tips (lower right, upper left)
    assert near(c + b * v) and near(c - b * v)  # minor-axis tips
    assert not near(c + a * v)  # the major length along the minor direction: empty
    assert not near(c)  # the centre is inside, not on the outline
    ys, xs = np.nonzero(mask[:, :80])  # everything drawn near the corner ...
    assert np.hypot(xs - 50, ys - 50).max() <= a + 1.5  # ... lies within the major axis
    assert mask[100, 90]  # zero covariance at the bottom-right corner: a dot


def test_relaxed_box_matches_relax_boxes() -> None:
    r2 = CHI2_2DOF_95
    cov = np.diag([9 / r2, 4 / r2, 16 / r2, 1 / r2])[None]  # extents 3, 2, 4, 1 px
    img = blank_image(60, 60)
    out = draw_relaxed_boxes(img, [[20, 20, 40, 40]], cov, dashed=False, color=(0, 255, 0))
    ys, xs = np.nonzero(changed(out, img))
    assert (xs.min(), ys.min(), xs.max(), ys.max()) == (17, 18, 44, 41)


def test_tracks_colours_ids_and_trails() -> None:
    img = blank_image(100, 100)
    trails = {4: np.array([[10.0, 90.0], [30.0, 90.0], [50.0, 70.0]])}
    out = draw_tracks(img, [4], [[40, 40, 60, 80]], trails=trails, show_ids=False)
    assert out[40, 50].tolist() == list(id_color(4))
    assert out[90, 20].tolist() == list(id_color(4))  # on the trail
    with pytest.raises(UtrackError, match="one per box"):
        draw_tracks(img, [1, 2], [[0, 0, 1, 1]])
    with pytest.raises(UtrackError, match=r"\(L, 2\)"):
        draw_tracks(img, [1], [[0, 0, 1, 1]], trails={1: np.zeros((3, 3))})


def test_id_colours_are_stable_and_distinct() -> None:
    cols = [id_color(i) for i in range(1, 21)]
    assert len(set(cols)) == 20
    assert id_color(5) == (id_color(5))
    out = subprocess.run(
        [sys.executable, "-c", "from utrack_core.viz import id_color; print(id_color(17))"],
        check=True, capture_output=True, text=True,
    )
    assert out.stdout.strip() == str(id_color(17))  # same in another process


def test_track_trails() -> None:
    res = {f: Annotations(ids=[1, 2], boxes=[[f, 0, f + 2, 2], [50, 50, 52, 52]])
           for f in range(1, 8)}
    res[8] = Annotations(ids=[1], boxes=[[8, 0, 10, 2]])
    trails = track_trails(res, 8, 3)
    assert list(trails) == [1]
    np.testing.assert_array_equal(trails[1], [[7, 1], [8, 1], [9, 1]])
    assert track_trails(res, 8, 0) == {}
    assert track_trails(res, 99, 5) == {}
    with pytest.raises(UtrackError, match=">= 0"):
        track_trails(res, 8, -1)


def test_draw_errors_colours_each_kind() -> None:
    box = [10.0, 10.0, 30.0, 50.0]
    gt = {1: Annotations(ids=[1, 2], boxes=[box, [60, 10, 80, 50]]),
          2: Annotations(ids=[1, 2], boxes=[box, [60, 10, 80, 50]])}
    res = {1: Annotations(ids=[5], boxes=[box]),
           2: Annotations(ids=[6, 9], boxes=[box, [40, 60, 55, 75]])}
    frame2 = clear_frame_errors(gt, res)[1]
    assert frame2.counts.idsw == 1 and frame2.counts.fn == 1 and frame2.counts.fp == 1
    img = blank_image(100, 100)
    out = draw_errors(img, frame2, width=1)
    assert out[75, 47].tolist() == list(colors.FALSE_POSITIVE)  # FP bottom edge
    assert out[50, 77].tolist() == list(colors.FALSE_NEGATIVE)  # FN bottom edge (a dash)
    assert out[30, 10].tolist() == list(id_color(6))  # the switched track, id colour ...
    assert out[30, 9].tolist() == list(colors.ID_SWITCH)  # ... inside a yellow halo
    with pytest.raises(UtrackError, match="FrameErrors"):
        draw_errors(img, "frame")  # type: ignore[arg-type]


def test_legend_and_caption_draw_something() -> None:
    img = blank_image(300, 200)
    out = draw_legend(img)
    assert changed(out, img)[:150, :200].any() and not changed(out, img)[:, 250:].any()
    out = draw_caption(img, "frame 3")
    assert changed(out, img)[180:, 200:].any() and not changed(out, img)[:100].any()
    with pytest.raises(UtrackError, match="style"):
        draw_legend(img, [("x", (1, 1, 1), "dotted")])
