"""Camera-warp primitives: exact linear maps, Jacobians by finite differences, errors."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core.boxes import convert_boxes
from utrack_core.camera_motion import (
    as_camera_warp,
    estimate_shift_from_innovations,
    is_identity_warp,
    suppress_small_warps,
    warp_box_covariances,
    warp_boxes,
    warp_directions,
    warp_displacement,
    warp_points,
    warp_sort_state,
    warp_xyah_state,
)
from utrack_core.errors import UtrackError

# a small rotation + anisotropic zoom + shift, of the size of MOT17's GMC warps (x10)
A = np.array([[1.02, -0.03, 12.5], [0.025, 0.97, -7.25]])


def _xyah_of_box(b: np.ndarray) -> np.ndarray:
    w, h = b[2] - b[0], b[3] - b[1]
    return np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2, w / h, h])


def _box_of_xyah(x: np.ndarray) -> np.ndarray:
    w = x[2] * x[3]
    return np.array([x[0] - w / 2, x[1] - x[3] / 2, x[0] + w / 2, x[1] + x[3] / 2])


def _box_model(b: np.ndarray, A: np.ndarray) -> np.ndarray:
    """The documented box model, written independently: centre by A, w by a11, h by a22."""
    c = A[:, :2] @ ((b[:2] + b[2:]) / 2) + A[:, 2]
    wh = np.array([A[0, 0], A[1, 1]]) * (b[2:] - b[:2])
    return np.concatenate([c - wh / 2, c + wh / 2])


def _num_jacobian(f, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(len(x)):
        d = np.zeros_like(x)
        d[i] = eps
        cols.append((f(x + d) - f(x - d)) / (2 * eps))
    return np.stack(cols, axis=1)


def test_points_golden() -> None:
    # (10, 20) -> (1.02*10 - 0.03*20 + 12.5, 0.025*10 + 0.97*20 - 7.25) = (22.1, 12.4)
    np.testing.assert_allclose(warp_points(np.array([[10.0, 20.0]]), A), [[22.1, 12.4]])


def test_boxes_follow_the_box_model() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 500, (20, 2))
    boxes = np.concatenate([xy, xy + rng.uniform(5, 80, (20, 2))], axis=1)
    got = warp_boxes(boxes, A)
    np.testing.assert_allclose(got, [_box_model(b, A) for b in boxes], rtol=1e-12)
    # the centre is exactly the warped centre
    np.testing.assert_allclose(
        convert_boxes(got, "xyxy", "cxcywh")[:, :2],
        warp_points(convert_boxes(boxes, "xyxy", "cxcywh")[:, :2], A), rtol=1e-12,
    )


def test_xyah_state_is_the_box_model_and_exact_jacobian() -> None:
    rng = np.random.default_rng(1)
    mean = np.concatenate([[200.0, 150.0, 0.45, 90.0], rng.normal(0, 2, 4)])
    cov = rng.normal(size=(8, 8))
    cov = cov @ cov.T + np.eye(8)
    new_mean, new_cov = warp_xyah_state(mean[None], cov[None], A)
    # position part = the box model; velocity part = the same linear map, no translation
    np.testing.assert_allclose(
        new_mean[0, :4], _xyah_of_box(_box_model(_box_of_xyah(mean[:4]), A)), rtol=1e-12
    )

    def f(x: np.ndarray) -> np.ndarray:
        return warp_xyah_state(x[None], None, A)[0][0]

    J = _num_jacobian(f, mean)
    np.testing.assert_allclose(new_cov[0], J @ cov @ J.T, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(
        new_mean[0, 4:], f(mean + np.r_[mean[4:], np.zeros(4)])[:4] - new_mean[0, :4],
        rtol=1e-9, atol=1e-9,
    )


def test_sort_state_area_and_ratio() -> None:
    w, h = 40.0, 80.0
    mean = np.array([[100.0, 50.0, w * h, w / h, 1.0, -2.0, 5.0]])
    got, _ = warp_sort_state(mean, None, A)
    np.testing.assert_allclose(got[0, 2], (A[0, 0] * w) * (A[1, 1] * h))
    np.testing.assert_allclose(got[0, 3], (A[0, 0] * w) / (A[1, 1] * h))
    np.testing.assert_allclose(got[0, 4:6], A[:, :2] @ [1.0, -2.0])
    np.testing.assert_allclose(got[0, 6], A[0, 0] * A[1, 1] * 5.0)


def test_box_covariance_monte_carlo() -> None:
    rng = np.random.default_rng(2)
    box = np.array([100.0, 50.0, 140.0, 130.0])
    L = rng.normal(size=(4, 4))
    C = L @ L.T + np.eye(4)
    samples = rng.multivariate_normal(box, C, 200_000)
    warped = warp_boxes(samples, A)
    np.testing.assert_allclose(
        warp_box_covariances(C[None], A)[0], np.cov(warped.T), rtol=0.02, atol=0.02
    )


def test_directions_stay_unit_and_zero_stays_zero() -> None:
    d = np.array([[0.6, 0.8], [0.0, 0.0]])
    out = warp_directions(d, A)
    np.testing.assert_allclose(np.linalg.norm(out[0]), 1.0)
    xy = A[:, :2] @ [0.8, 0.6]
    np.testing.assert_allclose(out[0], xy[::-1] / np.linalg.norm(xy))
    assert out[1].tolist() == [0.0, 0.0]


def test_identity_changes_nothing() -> None:
    eye = np.eye(2, 3)
    rng = np.random.default_rng(3)
    mean = rng.normal(size=(5, 8))
    cov = rng.normal(size=(5, 8, 8))
    assert is_identity_warp(None)
    assert is_identity_warp(eye)
    assert not is_identity_warp(A)
    got_m, got_c = warp_xyah_state(mean, cov, eye)
    np.testing.assert_array_equal(got_m, mean)
    assert got_c is not None
    np.testing.assert_allclose(got_c, 0.5 * (cov + cov.swapaxes(1, 2)), rtol=0, atol=0)


@pytest.mark.parametrize("n", [0, 3])
def test_empty_and_shapes(n: int) -> None:
    assert warp_boxes(np.zeros((n, 4)), A).shape == (n, 4)
    assert warp_box_covariances(np.zeros((n, 4, 4)), A).shape == (n, 4, 4)
    assert warp_sort_state(np.zeros((n, 7)), np.zeros((n, 7, 7)), A)[0].shape == (n, 7)
    assert warp_directions(np.zeros((n, 2)), A).shape == (n, 2)
    assert estimate_shift_from_innovations(np.zeros((n, 4)), np.zeros((0, 4))).tolist() == (
        np.eye(2, 3).tolist()
    )


@pytest.mark.parametrize(
    ("value", "match"),
    [
        (np.eye(3), r"must be a \(2, 3\) affine"),
        ([[1.0, 0.0, np.nan], [0.0, 1.0, 0.0]], "NaN or inf"),
        ([[1.0, 2.0, 0.0], [0.5, 1.0, 0.0]], r"not an orientation-keeping invertible warp \(det 0"),
        ([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], "a11 -1"),
    ],
)
def test_bad_warps(value: object, match: str) -> None:
    with pytest.raises(UtrackError, match=match):
        as_camera_warp(value)  # type: ignore[arg-type]


def test_innovations_median_ignores_a_mover() -> None:
    rng = np.random.default_rng(4)
    xy = np.stack([np.arange(8) * 100.0, rng.uniform(0, 300, 8)], axis=1)
    pred = np.concatenate([xy, xy + np.array([40.0, 90.0])], axis=1)
    dets = pred + np.array([6.0, -4.0, 6.0, -4.0])
    dets[0] += [15.0, 0.0, 15.0, 0.0]  # one object moves on its own
    got = estimate_shift_from_innovations(pred, dets)
    np.testing.assert_allclose(got, [[1.0, 0.0, 6.0], [0.0, 1.0, -4.0]])


def test_innovations_needs_enough_pairs() -> None:
    pred = np.array([[0.0, 0.0, 10.0, 10.0], [100.0, 0.0, 110.0, 10.0]])
    assert np.array_equal(estimate_shift_from_innovations(pred, pred + 1.0), np.eye(2, 3))


def test_displacement_and_dead_band() -> None:
    zoom = np.array([[1.001, 0.0, 0.0], [0.0, 1.001, 0.0]])  # corner (640, 480): 0.8 px
    shift = np.array([[1.0, 0.0, 3.0], [0.0, 1.0, 4.0]])  # 5 px everywhere
    warps = np.stack([zoom, shift])
    np.testing.assert_allclose(warp_displacement(warps, 640, 480), [0.8, 5.0])
    out = suppress_small_warps(warps, 640, 480, 1.0)
    assert np.array_equal(out[0], np.eye(2, 3))
    assert np.array_equal(out[1], shift)
    assert np.array_equal(suppress_small_warps(warps, 640, 480, 0.0), warps)
