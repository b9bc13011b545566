"""Public primitives against references written here from the definitions (issue #28, step 5).

Per-pair Python loops for IoU, GIoU and Mahalanobis distances, a textbook Kalman filter
with explicit inverses (and filterpy where installed), brute force over all permutations
for the assignment, ``np.linalg.eigh`` and the ellipse equation for the semi-axes, and
central differences for the box-conversion Jacobians. The tracker-level counterparts (output
covariances, the trackers' NumPy kernels) are in ``tests/trackers/test_independent_references.py``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from utrack_core.boxes import (
    box_giou,
    box_iou,
    conversion_jacobian,
    convert_box_covariances,
    convert_boxes,
)
from utrack_core.costs import giou_cost, iou_cost
from utrack_core.ellipse import chi2_2dof_quantile, confidence_ellipse, ellipse_filter
from utrack_core.kalman import Gaussian, mahalanobis_sq, predict, update
from utrack_core.matching import hungarian


def _boxes(rng: np.random.Generator, n: int, span: float = 60.0) -> np.ndarray:
    xy = rng.uniform(0, span, (n, 2))
    return np.concatenate([xy, xy + rng.uniform(1, span / 2, (n, 2))], axis=1)


def _spd(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
    a = rng.normal(size=(n, d, d))
    c = a @ a.swapaxes(1, 2) + 0.3 * np.eye(d)
    return 0.5 * (c + c.swapaxes(1, 2))


# ------------------------------------------------------------------ IoU, GIoU: per pair
def _iou_giou_pair(p: list[float], q: list[float]) -> tuple[float, float]:
    """IoU and GIoU of two xyxy boxes from the definitions (Rezatofighi et al. 2019)."""
    iw = max(0.0, min(p[2], q[2]) - max(p[0], q[0]))
    ih = max(0.0, min(p[3], q[3]) - max(p[1], q[1]))
    inter = iw * ih
    union = (p[2] - p[0]) * (p[3] - p[1]) + (q[2] - q[0]) * (q[3] - q[1]) - inter
    hull = (max(p[2], q[2]) - min(p[0], q[0])) * (max(p[3], q[3]) - min(p[1], q[1]))
    iou = inter / union if union > 0 else 0.0
    return iou, iou - ((hull - union) / hull if hull > 0 else 0.0)


def test_iou_giou_and_their_costs_against_per_pair_definitions() -> None:
    rng = np.random.default_rng(11)
    a, b = _boxes(rng, 7), _boxes(rng, 9)
    b[0] = a[3]  # identical
    b[1] = [a[0, 0] + 1, a[0, 1] + 1, a[0, 2] - 1, a[0, 3] - 1]  # nested (if wide enough)
    b[2] = [200.0, 200.0, 210.0, 205.0]  # disjoint from all
    want = np.array([[_iou_giou_pair(list(p), list(q)) for q in b] for p in a])
    np.testing.assert_allclose(box_iou(a, b), want[..., 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(box_giou(a, b), want[..., 1], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(iou_cost(a, b), 1 - want[..., 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(giou_cost(a, b), 1 - want[..., 1], rtol=1e-12, atol=1e-15)
    assert box_iou(a, b)[3, 0] == 1.0 and box_giou(a, b)[3, 0] == 1.0
    assert (box_giou(a, b)[:, 2] < 0).all()


# ------------------------------------------------------------------ Mahalanobis: per pair
@pytest.mark.parametrize("with_r", [False, True])
def test_mahalanobis_sq_against_per_pair_inverse(with_r: bool) -> None:
    rng = np.random.default_rng(12)
    mu, cov = rng.normal(0, 5, (4, 4)), _spd(rng, 4, 4)
    z = rng.normal(0, 5, (6, 4))
    R = _spd(rng, 6, 4) if with_r else None
    got = mahalanobis_sq(Gaussian(mu, cov), z, R)
    want = np.empty((4, 6))
    for t, d in itertools.product(range(4), range(6)):
        S = cov[t] + (R[d] if R is not None else 0.0)
        diff = z[d] - mu[t]
        want[t, d] = diff @ np.linalg.inv(S) @ diff
    np.testing.assert_allclose(got, want, rtol=1e-10)


# ------------------------------------------------------------------ Kalman: textbook, filterpy
def _textbook_predict(x: np.ndarray, P: np.ndarray, F: np.ndarray, Q: np.ndarray):  # type: ignore[no-untyped-def]
    return F @ x, F @ P @ F.T + Q


def _textbook_update(x, P, z, R, H):  # type: ignore[no-untyped-def]
    """Kalman (1960): K = P H^T (H P H^T + R)^-1, x + K (z - H x), (I - K H) P."""
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    return x + K @ (z - H @ x), (np.eye(len(x)) - K @ H) @ P


@pytest.mark.parametrize(("d", "m"), [(8, 4), (7, 4), (3, 2)])
def test_kalman_predict_update_against_the_textbook_and_filterpy(d: int, m: int) -> None:
    rng = np.random.default_rng(13 + d)
    F = np.eye(d) + 0.3 * rng.normal(size=(d, d))
    H = rng.normal(size=(m, d))
    Q = _spd(rng, 1, d)[0] * 0.1
    x, P = rng.normal(size=d), _spd(rng, 1, d)[0]
    g = Gaussian(x[None], P[None])
    kalman = pytest.importorskip("filterpy.kalman")
    kf = kalman.KalmanFilter(dim_x=d, dim_z=m)
    kf.x, kf.P, kf.F, kf.H, kf.Q = x[:, None].copy(), P.copy(), F, H, Q
    for step in range(12):
        R = _spd(rng, 1, m)[0]
        z = H @ x + rng.normal(size=m)
        x, P = _textbook_predict(x, P, F, Q)
        g = predict(g, F, Q)
        kf.predict()
        x, P = _textbook_update(x, P, z, R, H)
        g = update(g, z[None], R[None], H)
        kf.update(z[:, None], R=R)
        scale = np.abs(P).max()
        np.testing.assert_allclose(g.mean[0], x, rtol=1e-8, atol=1e-9 * np.abs(x).max())
        np.testing.assert_allclose(g.cov[0], P, rtol=1e-7, atol=1e-9 * scale, err_msg=step)
        np.testing.assert_allclose(g.mean[0], kf.x[:, 0], rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(g.cov[0], kf.P, rtol=1e-9, atol=1e-10 * scale)


# ------------------------------------------------------------------ assignment: brute force
def _brute_force_min(cost: np.ndarray) -> float:
    """Least total cost of a matching of size min(T, D) (every injective row -> column map)."""
    t, d = cost.shape
    if t <= d:
        maps = itertools.permutations(range(d), t)
        return min(sum(cost[i, c] for i, c in enumerate(p)) for p in maps)
    return _brute_force_min(cost.T)


def _brute_force_augment(cost: np.ndarray, max_cost: float) -> float:
    """Least total of matched costs + max_cost / 2 per unmatched row and column (any size)."""
    t, d = cost.shape
    best = (t + d) * max_cost / 2
    for k in range(1, min(t, d) + 1):
        for rows in itertools.combinations(range(t), k):
            for cols in itertools.permutations(range(d), k):
                pairs = cost[list(rows), list(cols)]
                if (pairs < max_cost).all():
                    best = min(best, pairs.sum() + (t + d - 2 * k) * max_cost / 2)
    return best


@pytest.mark.parametrize("solver", ["numpy", "scipy"])
def test_hungarian_against_all_permutations(solver: str) -> None:
    if solver == "scipy":
        pytest.importorskip("scipy")
    rng = np.random.default_rng(14)
    for _ in range(40):
        t, d = rng.integers(1, 6, 2)
        cost = np.round(rng.uniform(0, 1, (t, d)), 2)  # rounding makes ties common
        full = hungarian(cost, solver=solver)  # type: ignore[arg-type]
        assert len(full.pairs) == min(t, d)
        total = cost[full.pairs[:, 0], full.pairs[:, 1]].sum()
        assert total == pytest.approx(_brute_force_min(cost), abs=1e-12)
        # "filter": the same optimum, then the pairs above max_cost dropped
        cut = hungarian(cost, max_cost=0.5, solver=solver)  # type: ignore[arg-type]
        kept = full.pairs[cost[full.pairs[:, 0], full.pairs[:, 1]] <= 0.5]
        np.testing.assert_array_equal(cut.pairs, kept)
        # "augment": the optimum of the problem with unmatched costs max_cost / 2
        aug = hungarian(cost, max_cost=0.6, gating="augment", solver=solver)  # type: ignore[arg-type]
        matched = cost[aug.pairs[:, 0], aug.pairs[:, 1]]
        assert (matched < 0.6).all()
        got = matched.sum() + (t + d - 2 * len(aug.pairs)) * 0.3
        assert got == pytest.approx(_brute_force_augment(cost, 0.6), abs=1e-12)


# ------------------------------------------------------------------ ellipses: eigh, boundary
def test_confidence_ellipse_against_eigh_and_the_ellipse_equation() -> None:
    rng = np.random.default_rng(15)
    cov = _spd(rng, 25, 2) * rng.uniform(0.1, 50, (25, 1, 1))
    mean = rng.uniform(0, 100, (25, 2))
    e = confidence_ellipse(mean, cov, prob=0.9)
    r2 = -2.0 * math.log(1 - 0.9)  # chi-square(2) quantile, closed form
    assert chi2_2dof_quantile(0.9) == pytest.approx(r2, rel=1e-14)
    evals = np.linalg.eigh(cov)[0][:, ::-1]
    np.testing.assert_allclose(e.semi_axes, np.sqrt(r2 * evals), rtol=1e-12)
    # The major-axis end point lies on the boundary d^T C^-1 d = r2; the minor one too.
    for k in range(25):
        u = np.array([math.cos(e.angle[k]), math.sin(e.angle[k])])
        v = np.array([-u[1], u[0]])
        inv = np.linalg.inv(cov[k])
        for axis, length in ((u, e.semi_axes[k, 0]), (v, e.semi_axes[k, 1])):
            d = length * axis
            assert d @ inv @ d == pytest.approx(r2, rel=1e-9)
        assert -math.pi / 2 <= e.angle[k] < math.pi / 2


def test_ellipse_filter_paper_rule_against_eigh() -> None:
    """keep iff max semi-major <= tau w and max semi-minor <= tau h (SPEC 2), by eigh."""
    rng = np.random.default_rng(16)
    boxes = _boxes(rng, 40, span=80.0)
    covs = _spd(rng, 40, 4) * rng.uniform(0.5, 40, (40, 1, 1))
    r2 = chi2_2dof_quantile(0.95)
    w, h = boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]
    lam = np.stack([np.linalg.eigh(covs[:, s, s])[0] for s in (slice(0, 2), slice(2, 4))])
    major = np.sqrt(r2 * lam[:, :, 1]).max(axis=0)
    minor = np.sqrt(r2 * lam[:, :, 0]).max(axis=0)
    for tau in (0.3, 0.7):
        want = (major <= tau * w) & (minor <= tau * h)
        got = ellipse_filter(boxes, covs, tau)
        np.testing.assert_array_equal(got, want)
    assert 0 < ellipse_filter(boxes, covs, 0.7).sum() < 40  # both outcomes occur


# ------------------------------------------------------------------ box Jacobians: central diffs
FORMATS = ["xyxy", "xywh", "cxcywh", "cxcyah", "cxcysr"]


@pytest.mark.parametrize(("src", "dst"), [(s, d) for s in FORMATS for d in FORMATS if s != d])
def test_box_conversion_jacobians_and_covariances_by_central_differences(
    src: str, dst: str
) -> None:
    rng = np.random.default_rng(17)
    xyxy = _boxes(rng, 5, span=300.0)
    boxes = convert_boxes(xyxy, "xyxy", src)  # type: ignore[arg-type]
    J = conversion_jacobian(boxes, src, dst)  # type: ignore[arg-type]
    for n in range(5):
        fd = np.empty((4, 4))
        for j in range(4):
            e = np.zeros(4)
            e[j] = 1e-6 * max(1.0, abs(boxes[n, j]))
            hi = convert_boxes(boxes[n] + e, src, dst)  # type: ignore[arg-type]
            lo = convert_boxes(boxes[n] - e, src, dst)  # type: ignore[arg-type]
            fd[:, j] = (hi - lo) / (2 * e[j])
        np.testing.assert_allclose(J[n], fd, rtol=1e-6, atol=1e-7 * np.abs(fd).max())
        C = _spd(rng, 1, 4)[0]
        got = convert_box_covariances(C[None], boxes[n : n + 1], src, dst)  # type: ignore[arg-type]
        np.testing.assert_allclose(got[0], fd @ C @ fd.T, rtol=1e-5, atol=1e-7 * np.abs(got).max())
