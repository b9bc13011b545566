"""Cost builders: ``(T, D)``, rows = tracks, lower is better (rule 14)."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core import UtrackError
from utrack_core.boxes import box_giou, box_iou
from utrack_core.costs import CHI2_4DOF_95, fuse_score, giou_cost, iou_cost, relaxed_giou_cost
from utrack_core.ellipse import CHI2_2DOF_95, relax_boxes

TRACKS = np.array([[0.0, 0.0, 2.0, 2.0], [10.0, 10.0, 20.0, 30.0]])
DETS = np.array([[1.0, 0.0, 3.0, 2.0], [10.0, 10.0, 20.0, 30.0], [50.0, 50.0, 51.0, 51.0]])
EMPTY_SHAPES = [(0, 0), (0, 3), (2, 0)]


def test_chi2_4dof_against_scipy() -> None:
    stats = pytest.importorskip("scipy.stats")
    # chi2(4) has survival (1 + x/2) exp(-x/2); at x = 9.4877: (5.7439) * 0.0087046 = 0.05
    x = CHI2_4DOF_95
    assert (1 + x / 2) * np.exp(-x / 2) == pytest.approx(0.05, rel=1e-13)
    assert x == pytest.approx(stats.chi2.ppf(0.95, 4), rel=1e-12)


def test_iou_cost_golden() -> None:
    c = iou_cost(TRACKS, DETS)
    assert c.shape == (2, 3)
    # [0,0,2,2] vs [1,0,3,2]: IoU 2 / 6 -> cost 2/3; identical boxes -> 0; disjoint -> 1
    np.testing.assert_allclose(c[0, 0], 2 / 3, rtol=1e-15)
    assert c[1, 1] == 0.0 and c[0, 2] == 1.0
    np.testing.assert_array_equal(c, 1.0 - box_iou(TRACKS, DETS))
    np.testing.assert_array_equal(
        iou_cost(TRACKS, DETS, pixel_offset=1.0), 1.0 - box_iou(TRACKS, DETS, pixel_offset=1.0)
    )
    assert np.all((c >= 0) & (c <= 1))


def test_giou_cost_golden() -> None:
    c = giou_cost([[0.0, 0.0, 1.0, 1.0]], [[2.0, 0.0, 3.0, 1.0]])
    # GIoU -1/3 -> cost 4/3
    np.testing.assert_allclose(c, [[4 / 3]], rtol=1e-15)
    full = giou_cost(TRACKS, DETS)
    np.testing.assert_array_equal(full, 1.0 - box_giou(TRACKS, DETS))
    assert np.all((full >= 0) & (full <= 2))


def test_fuse_score() -> None:
    # 1 - IoU * score: IoU 0.5, score 0.5 -> 0.75
    np.testing.assert_allclose(fuse_score([[0.5]], [0.5]), [[0.75]])
    c = iou_cost(TRACKS, DETS)
    s = np.array([0.9, 0.5, 1.0])
    np.testing.assert_allclose(fuse_score(c, s), 1.0 - box_iou(TRACKS, DETS) * s, rtol=1e-15)
    np.testing.assert_array_equal(fuse_score(c, np.ones(3)), c)
    assert fuse_score(np.zeros((0, 3)), np.ones(3)).shape == (0, 3)
    assert fuse_score(np.zeros((2, 0)), np.ones(0)).shape == (2, 0)
    with pytest.raises(
        UtrackError, match=r"scores must have shape \(3,\) for cost \(2, 3\), got \(2,\)"
    ):
        fuse_score(c, [0.5, 0.5])
    with pytest.raises(
        UtrackError, match=r"cost must be 2-D \(tracks, detections\), got shape \(3,\)"
    ):
        fuse_score([0.1, 0.2, 0.3], [0.5])
    with pytest.raises(UtrackError, match=r"scores must lie in \[0, 1\]"):
        fuse_score(c, [0.5, 0.5, 1.5])
    with pytest.raises(UtrackError, match="cost contains NaN"):
        fuse_score([[np.nan]], [0.5])


def test_relaxed_giou_cost() -> None:
    # unit squares 1 px apart, each enlarged by 0.5 px left and right (variance 0.25 / r2):
    # they touch, enclosing area = union = 4 -> GIoU 0 -> cost 1 (was 4/3 before relaxing)
    c = np.diag([0.25 / CHI2_2DOF_95, 0.0, 0.25 / CHI2_2DOF_95, 0.0])[None]
    out = relaxed_giou_cost([[0.0, 0.0, 1.0, 1.0]], c, [[2.0, 0.0, 3.0, 1.0]], c)
    np.testing.assert_allclose(out, [[1.0]], atol=1e-15)
    # no covariances: plain 1 - GIoU
    np.testing.assert_array_equal(
        relaxed_giou_cost(TRACKS, None, DETS, None), giou_cost(TRACKS, DETS)
    )
    rng = np.random.default_rng(0)
    a = rng.normal(size=(2, 4, 4))
    tc = a @ a.swapaxes(1, 2)
    tc = 0.5 * (tc + tc.swapaxes(1, 2))
    ref = 1.0 - box_giou(relax_boxes(TRACKS, tc), DETS)
    np.testing.assert_allclose(relaxed_giou_cost(TRACKS, tc, DETS, None), ref, rtol=1e-15)
    # relaxing never lowers the IoU-overlap evidence: the GIoU of enlarged boxes that were
    # overlapping stays positive
    assert relaxed_giou_cost(TRACKS, tc, DETS, None)[1, 1] < 1.0


@pytest.mark.parametrize(("t", "d"), EMPTY_SHAPES)
def test_costs_empty(t: int, d: int) -> None:
    tb, db = np.zeros((t, 4)), np.zeros((d, 4))
    assert iou_cost(tb, db).shape == (t, d)
    assert giou_cost(tb, db).shape == (t, d)
    assert relaxed_giou_cost(tb, None, db, None).shape == (t, d)
    assert relaxed_giou_cost(tb, np.zeros((t, 4, 4)), db, np.zeros((d, 4, 4))).shape == (t, d)


def test_cost_errors_name_the_argument() -> None:
    good = np.zeros((1, 4))
    with pytest.raises(UtrackError, match=r"track_boxes must have shape \(N, 4\)"):
        iou_cost(np.zeros((1, 5)), good)
    with pytest.raises(UtrackError, match=r"det_boxes must be xyxy with x1 <= x2"):
        giou_cost(good, [[1.0, 0.0, 0.0, 0.0]])
    with pytest.raises(UtrackError, match=r"det_boxes contains NaN or inf"):
        relaxed_giou_cost(good, None, [[np.nan, 0.0, 0.0, 0.0]], None)
    with pytest.raises(UtrackError, match="pixel_offset must be a finite number >= 0"):
        iou_cost(good, good, pixel_offset=float("nan"))
    with pytest.raises(UtrackError, match="covariances must have 1 rows, got 2"):
        relaxed_giou_cost(good, np.zeros((2, 4, 4)), good, None)
