"""NLL, Energy Score, corner coverage and IoU matching."""

from __future__ import annotations

import itertools
import math
import sys

import numpy as np
import pytest

from utrack_core.errors import UtrackError
from utrack_core.eval import (
    corner_coverage,
    energy_score,
    gaussian_nll,
    match_boxes_by_iou,
    probabilistic_quality,
)

LN_2PI = math.log(2.0 * math.pi)


def _random_spd(rng: np.random.Generator, n: int, scale: float = 4.0) -> np.ndarray:
    a = rng.normal(size=(n, 4, 4)) * scale
    return a @ a.swapaxes(1, 2) + np.eye(4) * scale


def _boxes(rng: np.random.Generator, n: int) -> np.ndarray:
    xy = rng.uniform(0, 500, size=(n, 2))
    wh = rng.uniform(20, 200, size=(n, 2))
    return np.column_stack([xy, xy + wh])


# --- gaussian_nll ---------------------------------------------------------------------


def test_nll_golden() -> None:
    mu = np.array([[0.0, 0.0, 10.0, 10.0]])
    cov = np.diag([1.0, 4.0, 9.0, 16.0])[None]
    z = mu + np.array([[1.0, 2.0, 3.0, 4.0]])  # each coordinate one sigma away: Mahalanobis^2 = 4
    # 0.5 * (4 ln(2 pi) + ln(1 * 4 * 9 * 16) + 4)
    assert gaussian_nll(mu, cov, z)[0] == pytest.approx(0.5 * (4 * LN_2PI + math.log(576.0) + 4.0))
    # variances (N, 4) are diagonal covariances
    assert gaussian_nll(mu, [[1.0, 4.0, 9.0, 16.0]], z)[0] == pytest.approx(
        gaussian_nll(mu, cov, z)[0]
    )


def test_nll_against_scipy() -> None:
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(3)
    mu, cov = _boxes(rng, 20), _random_spd(rng, 20)
    z = mu + rng.normal(scale=5.0, size=mu.shape)
    want = [-stats.multivariate_normal(mu[i], cov[i]).logpdf(z[i]) for i in range(20)]
    np.testing.assert_allclose(gaussian_nll(mu, cov, z), want, rtol=1e-10)


def test_nll_empty() -> None:
    out = gaussian_nll(np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4)))
    assert out.shape == (0,)
    assert out.dtype == np.float64


def test_nll_rejects_singular_covariance() -> None:
    mu = np.array([[0.0, 0.0, 10.0, 10.0]])
    with pytest.raises(UtrackError, match="positive definite for the NLL"):
        gaussian_nll(mu, np.zeros((1, 4, 4)), mu)


@pytest.mark.parametrize(
    ("mu", "cov", "z", "match"),
    [
        (np.zeros((2, 4)), np.zeros((2, 4, 4)), np.zeros((3, 4)), "targets must have the shape"),
        (
            np.zeros((2, 3)),
            np.zeros((2, 4, 4)),
            np.zeros((2, 3)),
            r"means must have shape \(N, 4\)",
        ),
        (np.zeros((1, 4)), np.zeros((2, 4, 4)), np.zeros((1, 4)), "covariances must have shape"),
        (np.array([[np.nan, 0, 1, 1]]), np.eye(4)[None], np.zeros((1, 4)), "means contains NaN"),
    ],
)
def test_input_errors(mu: np.ndarray, cov: np.ndarray, z: np.ndarray, match: str) -> None:
    with pytest.raises(UtrackError, match=match):
        gaussian_nll(mu, cov, z)


# --- energy_score ---------------------------------------------------------------------


def test_energy_point_mass_is_distance() -> None:
    mu = np.array([[0.0, 0.0, 10.0, 10.0], [5.0, 5.0, 6.0, 9.0]])
    z = mu + np.array([[3.0, 0.0, 4.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
    es = energy_score(mu, np.zeros((2, 4, 4)), z, rng=np.random.default_rng(0), num_samples=7)
    np.testing.assert_allclose(es, [5.0, 2.0])


def test_energy_isotropic_closed_form() -> None:
    # X ~ N(mu, s^2 I_4), z = mu: E||X - z|| = s * c4 and E||X - X'|| = sqrt(2) s * c4 with
    # c4 = E||N(0, I_4)|| = sqrt(2) Gamma(5/2) / Gamma(2) = 1.87997..., so ES = s c4 (1 - 1/sqrt 2)
    s = 3.0
    c4 = math.sqrt(2.0) * math.gamma(2.5) / math.gamma(2.0)
    mu = np.tile([[10.0, 10.0, 50.0, 90.0]], (200, 1))
    cov = np.broadcast_to(np.eye(4) * s**2, (200, 4, 4))
    es = energy_score(mu, cov, mu, rng=np.random.default_rng(5), num_samples=2000)
    assert es.mean() == pytest.approx(s * c4 * (1 - 1 / math.sqrt(2.0)), rel=0.01)


def test_energy_prefers_the_true_distribution() -> None:
    rng = np.random.default_rng(11)
    n = 400
    mu, cov = _boxes(rng, n), _random_spd(rng, n, scale=2.0)
    z = mu + np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 4)))
    true = energy_score(mu, cov, z, rng=rng, num_samples=200).mean()
    for factor in (0.1, 10.0):
        assert energy_score(mu, cov * factor, z, rng=rng, num_samples=200).mean() > true


def test_energy_is_reproducible_and_chunked() -> None:
    rng = np.random.default_rng(2)
    mu, cov = _boxes(rng, 300), _random_spd(rng, 300)  # 300 * 1000 draws > one chunk
    a = energy_score(mu, cov, mu, rng=np.random.default_rng(9))
    b = energy_score(mu, cov, mu, rng=np.random.default_rng(9))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (300,)
    assert np.all(a > 0)


def test_energy_empty_and_errors() -> None:
    rng = np.random.default_rng(0)
    assert energy_score(np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4)), rng=rng).shape == (
        0,
    )
    mu = np.array([[0.0, 0.0, 1.0, 1.0]])
    with pytest.raises(UtrackError, match="num_samples must be >= 1"):
        energy_score(mu, np.eye(4)[None], mu, rng=rng, num_samples=0)
    with pytest.raises(UtrackError, match=r"rng must be a numpy\.random\.Generator"):
        energy_score(mu, np.eye(4)[None], mu, rng=0)  # type: ignore[arg-type]


# --- corner_coverage ------------------------------------------------------------------


def test_threshold_is_the_chi2_quantile() -> None:
    stats = pytest.importorskip("scipy.stats")
    mu = np.array([[0.0, 0.0, 1.0, 1.0]])
    for prob in (0.5, 0.9, 0.95, 0.99):
        c = corner_coverage(mu, np.eye(4)[None], mu, prob=prob)
        assert c.threshold_sq == pytest.approx(stats.chi2.ppf(prob, 2), rel=1e-12)


def test_coverage_golden() -> None:
    mu = np.array([[0.0, 0.0, 10.0, 10.0], [0.0, 0.0, 10.0, 10.0]])
    cov = np.array([np.diag([4.0, 4.0, 1.0, 1.0])] * 2)
    # row 0: tl off by (2, 2) -> d^2 = 1 + 1 = 2; br off by (2, 2) -> 8 (outside 5.99)
    # row 1: tl off by (4, 4) -> 8; br off by (1, 0) -> 1
    z = mu + np.array([[2.0, 2.0, 2.0, 2.0], [4.0, 4.0, 1.0, 0.0]])
    c = corner_coverage(mu, cov, z)
    np.testing.assert_allclose(c.mahalanobis_sq, [[2.0, 8.0], [8.0, 1.0]])
    assert (c.top_left_rate, c.bottom_right_rate, c.corner_rate, c.both_rate) == (
        0.5,
        0.5,
        0.5,
        0.0,
    )
    assert c.to_dict()["n"] == 2


def test_coverage_of_gt_drawn_from_the_prediction_is_95_percent() -> None:
    rng = np.random.default_rng(2024)
    n = 4000
    mu, cov = _boxes(rng, n), _random_spd(rng, n)
    z = mu + np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 4)))
    q = probabilistic_quality(mu, cov, z, rng=rng, num_samples=100)
    sigma = math.sqrt(0.95 * 0.05 / n)  # binomial standard error of one rate
    assert abs(q.coverage.top_left_rate - 0.95) < 4 * sigma
    assert abs(q.coverage.bottom_right_rate - 0.95) < 4 * sigma
    assert abs(q.coverage.corner_rate - 0.95) < 4 * sigma
    # E[NLL] = 0.5 (4 ln 2 pi + E ln det S + 4): the Mahalanobis term has mean 4
    logdet = np.linalg.slogdet(cov)[1]
    expected = 0.5 * (4 * LN_2PI + logdet.mean() + 4.0)
    assert q.nll == pytest.approx(expected, abs=4 * math.sqrt(2.0 / n))  # chi2(4)/2 has sd sqrt 2
    # an over-confident detector (covariance / 4) covers far less
    tight = corner_coverage(mu, cov / 4.0, z)
    assert tight.corner_rate < 0.6
    assert q.num_matched == n
    assert q.to_dict()["coverage"]["n"] == n


def test_coverage_empty_and_errors() -> None:
    c = corner_coverage(np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4)))
    assert c.mahalanobis_sq.shape == (0, 2)
    assert math.isnan(c.corner_rate)
    q = probabilistic_quality(
        np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4)), rng=np.random.default_rng(0)
    )
    assert q.num_matched == 0
    assert math.isnan(q.nll)
    assert math.isnan(q.energy_score)
    mu = np.array([[0.0, 0.0, 1.0, 1.0]])
    for prob in (0.0, 1.0, 1.5):
        with pytest.raises(UtrackError, match=r"prob must lie in \(0, 1\)"):
            corner_coverage(mu, np.eye(4)[None], mu, prob=prob)
    with pytest.raises(UtrackError, match="positive definite for the corner ellipses"):
        corner_coverage(mu, np.diag([1.0, 1.0, 0.0, 1.0])[None], mu)


# --- match_boxes_by_iou ---------------------------------------------------------------


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = w * h
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def test_match_golden() -> None:
    pred = np.array([[0.0, 0, 10, 10], [20, 0, 30, 10], [50, 50, 60, 60]])
    gt = np.array([[21.0, 0, 31, 10], [1, 0, 11, 10], [55, 55, 65, 65]])
    # IoU(pred0, gt1) = 9*10 / (200 - 90) = 0.818; pred2 vs gt2: 25 / 175 = 0.14 < 0.5
    np.testing.assert_array_equal(match_boxes_by_iou(pred, gt), [[0, 1], [1, 0]])
    np.testing.assert_array_equal(
        match_boxes_by_iou(pred, gt, iou_threshold=0.1), [[0, 1], [1, 0], [2, 2]]
    )


def test_match_respects_labels() -> None:
    pred = np.array([[0.0, 0, 10, 10]])
    gt = np.array([[0.0, 0, 10, 10], [1.0, 0, 11, 10]])
    np.testing.assert_array_equal(
        match_boxes_by_iou(pred, gt, pred_labels=[2], gt_labels=[1, 2]), [[0, 1]]
    )
    with pytest.raises(UtrackError, match="both pred_labels and gt_labels"):
        match_boxes_by_iou(pred, gt, pred_labels=[2])


def test_greedy_vs_optimal() -> None:
    # greedy takes the best pair (p0, g0) = 0.8 and leaves p1 unmatched; the optimum pairs
    # p0-g1 (0.6) and p1-g0 (0.6), a larger total
    pred = np.array([[0.0, 0, 10, 10], [-2.5, 0, 7.5, 10]])
    gt = np.array([[-1.1111111, 0, 8.8888889, 10], [2.5, 0, 12.5, 10]])
    ious = np.array([[_iou(p, g) for g in gt] for p in pred])
    assert ious[0, 0] > ious[0, 1] >= 0.5
    assert ious[1, 0] >= 0.5
    assert ious[1, 1] < 0.5
    np.testing.assert_array_equal(match_boxes_by_iou(pred, gt), [[0, 0]])
    pytest.importorskip("scipy")
    np.testing.assert_array_equal(
        match_boxes_by_iou(pred, gt, method="hungarian"), [[0, 1], [1, 0]]
    )


def test_hungarian_is_optimal_brute_force() -> None:
    pytest.importorskip("scipy")
    rng = np.random.default_rng(7)
    for _ in range(50):
        n, m = rng.integers(0, 5, size=2)
        base = _boxes(rng, max(n, m))
        pred = base[:n] + rng.normal(scale=8.0, size=(n, 4)) * [1, 1, 1, 1]
        pred[:, 2:] = np.maximum(pred[:, 2:], pred[:, :2] + 1)
        gt = base[:m]
        pairs = match_boxes_by_iou(pred, gt, method="hungarian", iou_threshold=0.3)
        ious = np.array([[_iou(p, g) for g in gt] for p in pred]).reshape(n, m)
        best = 0.0
        for k in range(min(n, m) + 1):
            for rows in itertools.combinations(range(n), k):
                for cols in itertools.permutations(range(m), k):
                    vals = [ious[r, c] for r, c in zip(rows, cols, strict=True)]
                    if all(v >= 0.3 for v in vals):
                        best = max(best, sum(vals))
        assert sum(ious[r, c] for r, c in pairs) == pytest.approx(best)
        assert all(ious[r, c] >= 0.3 for r, c in pairs)
        greedy = match_boxes_by_iou(pred, gt, iou_threshold=0.3)
        assert len(set(greedy[:, 0])) == len(greedy)
        assert len(set(greedy[:, 1])) == len(greedy)


@pytest.mark.parametrize(("n", "m"), [(0, 0), (0, 3), (2, 0)])
def test_match_empty(n: int, m: int) -> None:
    out = match_boxes_by_iou(np.zeros((n, 4)), np.zeros((m, 4)))
    assert out.shape == (0, 2)
    assert out.dtype == np.int64


def test_match_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    box = np.array([[0.0, 0, 1, 1]])
    with pytest.raises(UtrackError, match=r"iou_threshold must lie in \(0, 1\]"):
        match_boxes_by_iou(box, box, iou_threshold=0.0)
    with pytest.raises(UtrackError, match="method must be"):
        match_boxes_by_iou(box, box, method="auction")  # type: ignore[arg-type]
    monkeypatch.setitem(sys.modules, "scipy", None)
    monkeypatch.setitem(sys.modules, "scipy.optimize", None)
    with pytest.raises(ImportError, match="needs SciPy"):
        match_boxes_by_iou(box, box, method="hungarian")
