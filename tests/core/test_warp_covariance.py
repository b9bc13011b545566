"""Issue #27: the warp's own uncertainty, from the fit to how it moves a point.

``warp_position_covariance`` is checked against Monte Carlo (seeded) and a finite-difference
Jacobian; the estimator's least-squares covariance against its closed-form scale
(``rms / sqrt(n)`` at the centre) on a synthetic noise-texture clip with a known pan.
"""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core.camera_motion import (
    as_warp_covariance,
    similarity_parameter_jacobian,
    warp_points,
    warp_position_covariance,
)
from utrack_core.errors import UtrackError


def _similarity(theta: np.ndarray) -> np.ndarray:
    a, b, tx, ty = theta
    return np.array([[a, -b, tx], [b, a, ty]])


def test_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(3)
    pts = rng.uniform(-200.0, 600.0, (5, 2))
    theta = np.array([1.01, 0.02, 3.0, -2.0])
    G = similarity_parameter_jacobian(pts)
    h = 1e-6
    for j in range(4):
        d = np.zeros(4)
        d[j] = h
        fd = (warp_points(pts, _similarity(theta + d)) - warp_points(pts, _similarity(theta - d)))
        np.testing.assert_allclose(G[:, :, j], fd / (2 * h), atol=1e-6)


def test_position_covariance_monte_carlo() -> None:
    rng = np.random.default_rng(7)
    a = rng.normal(size=(4, 4)) * np.array([1e-3, 1e-3, 0.5, 0.5])[:, None]
    C = a @ a.T
    pts = np.array([[0.0, 0.0], [320.0, 240.0], [640.0, 10.0]])
    theta = rng.multivariate_normal([1.0, 0.0, 0.0, 0.0], C, size=200_000)
    x, y = pts[:, 0], pts[:, 1]
    sx = theta[:, None, 0] * x - theta[:, None, 1] * y + theta[:, None, 2]
    sy = theta[:, None, 1] * x + theta[:, None, 0] * y + theta[:, None, 3]
    got = warp_position_covariance(pts, C)
    for k in range(3):
        emp = np.cov(np.stack([sx[:, k], sy[:, k]]))
        np.testing.assert_allclose(got[k], emp, rtol=0.03, atol=1e-3 * np.abs(emp).max())


def test_golden_and_empty() -> None:
    # translation variance only: every point gets it unchanged
    C = np.diag([0.0, 0.0, 0.25, 1.0])
    np.testing.assert_array_equal(warp_position_covariance(np.array([[5.0, 9.0]]), C)[0],
                                  np.diag([0.25, 1.0]))
    # zoom variance 1e-4 at (100, 0): x varies by 100^2 * 1e-4 = 1 px^2, y not at all
    Z = np.diag([1e-4, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(warp_position_covariance(np.array([[100.0, 0.0]]), Z)[0],
                               np.diag([1.0, 0.0]))
    assert warp_position_covariance(np.zeros((0, 2)), C).shape == (0, 2, 2)


@pytest.mark.parametrize("bad", [np.eye(3), np.full((4, 4), np.inf), np.triu(np.ones((4, 4)))])
def test_bad_covariance(bad: np.ndarray) -> None:
    with pytest.raises(UtrackError, match=r"must be a finite symmetric \(4, 4\) covariance"):
        as_warp_covariance(bad)


def test_estimator_covariance_is_the_inliers_least_squares_covariance() -> None:
    cv2 = pytest.importorskip("cv2", reason="estimating camera motion needs OpenCV")
    from utrack_core.viz.camera_motion import SparseFlowEstimator, estimate_camera_motion

    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur((rng.random((400, 560)) * 255).astype(np.uint8), (5, 5), 1.5)
    clip = [texture[10 + 2 * t:330 + 2 * t, 20 + 3 * t:500 + 3 * t].copy() for t in range(4)]
    est = estimate_camera_motion(clip)
    assert est.covariances.shape == (4, 4, 4)
    np.testing.assert_array_equal(est.covariances[0], np.zeros((4, 4)))  # frame 0: no fit
    for k in range(1, 4):
        C = est.covariances[k]
        assert np.allclose(C, C.T) and np.linalg.eigvalsh(C).min() > 0
        # independent check: at the frame centre the translation's std is of order
        # rms / sqrt(n) (the LS covariance of a mean of n residual vectors)
        centre = np.array([[240.0, 160.0]])
        sd = np.sqrt(np.trace(warp_position_covariance(centre, C)[0]))
        assert 0.3 < sd / (est.rms[k] / np.sqrt(est.inliers[k])) < 3.0
    # step_with_covariance returns what estimate_camera_motion collects, and step agrees
    s = SparseFlowEstimator()
    s.step(clip[0])
    _, rms, n, C1 = s.step_with_covariance(clip[1])
    np.testing.assert_array_equal(C1, est.covariances[1])
    assert (rms, n) == (est.rms[1], est.inliers[1])
