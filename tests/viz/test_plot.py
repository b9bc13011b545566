"""The uncertainty plot: points from matched detections, and the picture."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.ellipse import CHI2_2DOF_95
from utrack_core.errors import UtrackError
from utrack_core.io import Annotations
from utrack_core.viz import UncertaintyPoints, plot_uncertainty, uncertainty_points

pytest.importorskip("PIL", reason="drawing needs Pillow (pip install 'utrack-core[draw]')")


def test_points_have_the_expected_values() -> None:
    # semi-major axes of both corners: 4 px (x variance 16 / r2), box height 40
    cov = np.diag([16.0, 1.0, 16.0, 1.0])[None] / CHI2_2DOF_95
    dets = {
        1: Detections(boxes=[[0, 0, 20, 40]], scores=[0.9], covariances=cov),
        2: Detections(boxes=[[0, 0, 20, 40]], scores=[0.9]),  # no covariance: skipped
        3: Detections(boxes=[[0, 0, 20, 40]], scores=[0.9], covariances=cov),
    }
    gt = {
        1: Annotations(ids=[1], boxes=[[3, 0, 20, 44]]),  # corner errors 3 and 4 px
        2: Annotations(ids=[1], boxes=[[0, 0, 20, 40]]),
        3: Annotations(ids=[1, 2], boxes=[[0, 0, 20, 40], [200, 0, 220, 40]],
                       ignore=[True, False]),  # the only overlap is ignored
    }
    p = uncertainty_points(dets, gt)
    np.testing.assert_allclose(p.ellipse_size, [4 / 40])
    np.testing.assert_allclose(p.corner_error, [3.5 / 40])
    # bottom-right corner 4 px down, y sd = 1 / sqrt(r2): far outside
    assert p.inside.tolist() == [False]
    assert p.frames.tolist() == [1]
    assert len(uncertainty_points(dets, gt, frames={2, 3}).frames) == 0


def test_points_empty_and_inside() -> None:
    empty = uncertainty_points({}, {})
    assert empty.ellipse_size.shape == (0,) and empty.inside.dtype == bool
    cov = np.eye(4)[None] * 25.0
    dets = [(1, Detections(boxes=[[0, 0, 20, 40]], scores=[0.9], covariances=cov))]
    gt = [(1, Annotations(ids=[1], boxes=[[1, 1, 21, 41]]))]
    assert uncertainty_points(dets, gt).inside.tolist() == [True]


def test_plot_size_and_content() -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(0.05, 0.3, 200)
    p = UncertaintyPoints(x, x * rng.uniform(0.2, 1.5, 200), rng.random(200) < 0.9,
                          np.arange(200))
    img = plot_uncertainty(p, width=500, height=400)
    assert img.shape == (400, 500, 3) and img.dtype == np.uint8
    green = (img == np.array([0, 158, 115], np.uint8)).all(axis=2)
    red = (img == np.array([255, 0, 0], np.uint8)).all(axis=2)
    assert green.sum() > red.sum() > 0
    empty = plot_uncertainty(UncertaintyPoints(np.zeros(0), np.zeros(0), np.zeros(0, bool),
                                               np.zeros(0, np.int64)))
    assert empty.shape == (480, 640, 3)
    with pytest.raises(UtrackError, match="at least 200 x 150"):
        plot_uncertainty(p, width=100, height=100)
