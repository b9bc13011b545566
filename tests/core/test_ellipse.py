"""Corner confidence ellipses, the ellipse filter, relaxed boxes and entropy (SPEC 1-4)."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core import UtrackError
from utrack_core._validation import SYMMETRY_RTOL
from utrack_core.ellipse import (
    CHI2_2DOF_95,
    ENTROPY_JITTER,
    _semi_axes_2x2,
    chi2_2dof_quantile,
    confidence_ellipse,
    corner_ellipses,
    corner_extents,
    ellipse_filter,
    gaussian_entropy,
    relax_boxes,
)

R2 = CHI2_2DOF_95
RULES = ("paper", "released", "axis_aligned")


def _spd2(rng: np.random.Generator, n: int) -> np.ndarray:
    a = rng.normal(size=(n, 2, 2)) * rng.uniform(0.5, 5.0, size=(n, 1, 1))
    c = a @ a.swapaxes(1, 2) + 0.05 * np.eye(2)
    return 0.5 * (c + c.swapaxes(1, 2))


def _spd4(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    a = rng.normal(size=(n, 4, 4))
    c = scale * (a @ a.swapaxes(1, 2) + 0.1 * np.eye(4))
    return 0.5 * (c + c.swapaxes(1, 2))


# ----------------------------------------------------------------------------- chi-square
def test_chi2_constant_against_scipy() -> None:
    stats = pytest.importorskip("scipy.stats")
    # closed form for 2 dof: F(x) = 1 - exp(-x / 2), so x = -2 ln(1 - p) = -2 ln 0.05 = 5.9915
    assert CHI2_2DOF_95 == pytest.approx(-2.0 * np.log(0.05), rel=1e-15)
    assert CHI2_2DOF_95 == pytest.approx(stats.chi2.ppf(0.95, 2), rel=1e-12)
    for p in (0.01, 0.5, 0.9, 0.99, 0.999999):
        assert chi2_2dof_quantile(p) == pytest.approx(stats.chi2.ppf(p, 2), rel=1e-12)


@pytest.mark.parametrize("p", [0.0, 1.0, -0.1, 1.5, float("nan")])
def test_chi2_quantile_domain(p: float) -> None:
    with pytest.raises(UtrackError, match=r"prob must lie in \(0, 1\), got"):
        chi2_2dof_quantile(p)


# ----------------------------------------------------------------------------- one ellipse
def test_confidence_ellipse_golden() -> None:
    # diag(4, 1): semi-axes sqrt(5.9915 * 4) = 4.8955 along x and sqrt(5.9915) = 2.4477
    e = confidence_ellipse([10.0, 20.0], [[4.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(e.semi_axes, [np.sqrt(4 * R2), np.sqrt(R2)], rtol=1e-14)
    assert e.center.tolist() == [10.0, 20.0]
    assert float(e.angle) == 0.0
    # [[3, 1], [1, 3]]: eigenvalues 4 along (1, 1) and 2 along (1, -1). With y down the
    # major axis points right-and-down: +pi/4, clockwise on screen.
    e = confidence_ellipse([0.0, 0.0], [[3.0, 1.0], [1.0, 3.0]])
    np.testing.assert_allclose(e.semi_axes, [np.sqrt(4 * R2), np.sqrt(2 * R2)], rtol=1e-14)
    assert float(e.angle) == pytest.approx(np.pi / 4, abs=1e-14)
    e = confidence_ellipse([0.0, 0.0], [[3.0, -1.0], [-1.0, 3.0]])
    assert float(e.angle) == pytest.approx(-np.pi / 4, abs=1e-14)
    # vertical major axis: the angle is -pi/2 (the interval is [-pi/2, pi/2))
    e = confidence_ellipse([0.0, 0.0], [[1.0, 0.0], [0.0, 9.0]])
    assert float(e.angle) == -np.pi / 2
    # prob changes only r2: the 39.35 % ellipse (r2 = 1) has semi-axes = standard deviations
    e = confidence_ellipse([0.0, 0.0], [[4.0, 0.0], [0.0, 1.0]], prob=1 - np.exp(-0.5))
    np.testing.assert_allclose(e.semi_axes, [2.0, 1.0], rtol=1e-14)


def _boundary(mean: np.ndarray, cov: np.ndarray, n: int = 20_001) -> np.ndarray:
    """Dense points on ``(x - m)^T C^-1 (x - m) = r2``: ``m + sqrt(r2) L u(theta)``."""
    theta = np.linspace(0.0, 2 * np.pi, n)
    u = np.stack([np.cos(theta), np.sin(theta)])
    return mean[:, None] + np.sqrt(R2) * np.linalg.cholesky(cov) @ u


def test_semi_axes_extents_and_angle_against_dense_boundary() -> None:
    rng = np.random.default_rng(0)
    covs = _spd2(rng, 25)
    means = rng.uniform(-50, 50, size=(25, 2))
    e = confidence_ellipse(means, covs)
    for i in range(25):
        pts = _boundary(means[i], covs[i])
        d = pts - means[i][:, None]
        # every sampled point lies on the ellipse
        q = np.einsum("in,ij,jn->n", d, np.linalg.inv(covs[i]), d)
        np.testing.assert_allclose(q, R2, rtol=1e-10)
        radius = np.hypot(d[0], d[1])
        # the grid step is 3e-4 rad, so the sampled extremes are within ~1e-7 relative
        np.testing.assert_allclose(radius.max(), e.semi_axes[i, 0], rtol=1e-6)
        np.testing.assert_allclose(radius.min(), e.semi_axes[i, 1], rtol=1e-6)
        far = d[:, int(np.argmax(radius))]
        angle = np.arctan2(far[1], far[0])
        diff = (angle - e.angle[i] + np.pi / 2) % np.pi - np.pi / 2  # modulo pi
        assert abs(diff) < 1e-3
        ext = corner_extents(np.pad(covs[i], ((0, 2), (0, 2)))[None])[0]
        np.testing.assert_allclose(np.abs(d).max(axis=1), ext[:2], rtol=1e-6)
        # the closed-form fast path used by the filter agrees with eigh
        np.testing.assert_allclose(_semi_axes_2x2(covs[i], R2), e.semi_axes[i], rtol=1e-12)


@pytest.mark.parametrize(
    "cov",
    [
        np.diag([1e6, 1e-6]),
        np.diag([1e-6, 1e6]),
        np.array([[1e4, 1e4 - 1e-3], [1e4 - 1e-3, 1e4]]),
        np.diag([0.0, 5.0]),
        np.zeros((2, 2)),
        np.array([[2.0, 2.0], [2.0, 2.0]]),  # rank 1
    ],
)
def test_closed_form_semi_axes_ill_conditioned(cov: np.ndarray) -> None:
    """Regression: ``mid - rad`` lost the small eigenvalue of diag(1e6, 1e-6) (8e-6 rel.)."""
    ref = np.sqrt(R2 * np.clip(np.linalg.eigvalsh(cov)[::-1], 0.0, None))
    np.testing.assert_allclose(_semi_axes_2x2(cov, R2), ref, rtol=1e-9, atol=1e-12)


def test_confidence_ellipse_batched_and_empty() -> None:
    rng = np.random.default_rng(1)
    covs = _spd2(rng, 6).reshape(2, 3, 2, 2)
    e = confidence_ellipse(np.zeros((2, 3, 2)), covs)
    assert e.semi_axes.shape == (2, 3, 2) and e.angle.shape == (2, 3)
    assert np.all(e.semi_axes[..., 0] >= e.semi_axes[..., 1])
    assert np.all((e.angle >= -np.pi / 2) & (e.angle < np.pi / 2))
    empty = confidence_ellipse(np.zeros((0, 2)), np.zeros((0, 2, 2)))
    assert empty.center.shape == (0, 2)
    assert empty.semi_axes.shape == (0, 2)
    assert empty.angle.shape == (0,)


def test_confidence_ellipse_errors() -> None:
    with pytest.raises(UtrackError, match=r"cov must have shape \(\.\.\., 2, 2\), got \(3, 3\)"):
        confidence_ellipse([0.0, 0.0], np.eye(3))
    with pytest.raises(UtrackError, match=r"mean shape \(3,\) does not match cov shape \(2, 2\)"):
        confidence_ellipse([0.0, 0.0, 0.0], np.eye(2))
    with pytest.raises(UtrackError, match="cov contain NaN or inf"):
        confidence_ellipse([0.0, 0.0], [[np.nan, 0.0], [0.0, 1.0]])
    with pytest.raises(UtrackError, match="mean contains NaN or inf"):
        confidence_ellipse([np.inf, 0.0], np.eye(2))
    with pytest.raises(UtrackError, match=r"cov must be symmetric \(at \[\]: relative asymmetry"):
        confidence_ellipse([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]])
    with pytest.raises(
        UtrackError, match=r"cov must have non-negative variances \(negative at \[\]\)"
    ):
        confidence_ellipse([0.0, 0.0], [[-1.0, 0.0], [0.0, 1.0]])
    with pytest.raises(UtrackError, match=r"prob must lie in \(0, 1\)"):
        confidence_ellipse([0.0, 0.0], np.eye(2), prob=1.0)
    # asymmetry within SYMMETRY_RTOL is accepted (and symmetrised)
    tiny = 0.5 * SYMMETRY_RTOL
    confidence_ellipse([0.0, 0.0], [[1.0, tiny], [0.0, 1.0]])


# ----------------------------------------------------------------------------- corners
def test_corner_ellipses_and_extents() -> None:
    rng = np.random.default_rng(2)
    boxes = np.array([[0.0, 0.0, 10.0, 20.0], [5.0, 5.0, 50.0, 60.0]])
    covs = _spd4(rng, 2)
    ce = corner_ellipses(boxes, covs)
    np.testing.assert_array_equal(ce.top_left.center, boxes[:, :2])
    np.testing.assert_array_equal(ce.bottom_right.center, boxes[:, 2:])
    ref_tl = confidence_ellipse(boxes[:, :2], covs[:, :2, :2])
    np.testing.assert_allclose(ce.top_left.semi_axes, ref_tl.semi_axes)
    ref_br = confidence_ellipse(boxes[:, 2:], covs[:, 2:, 2:])
    np.testing.assert_allclose(ce.bottom_right.semi_axes, ref_br.semi_axes)
    # extents: sqrt(r2 * variance), e.g. diag(4, 1, 0, 9) -> sqrt(r2) * [2, 1, 0, 3]
    ext = corner_extents(np.diag([4.0, 1.0, 0.0, 9.0])[None])
    np.testing.assert_allclose(ext, np.sqrt(R2) * np.array([[2.0, 1.0, 0.0, 3.0]]), rtol=1e-15)
    # the extents bound the semi-minor axis below and the semi-major above
    ext = corner_extents(covs)
    assert np.all(ext[:, :2].max(axis=1) <= ce.top_left.semi_axes[:, 0] * (1 + 1e-12))
    assert np.all(ext[:, :2].max(axis=1) >= ce.top_left.semi_axes[:, 1] * (1 - 1e-12))


def test_relax_boxes() -> None:
    # variances 1/r2, 4/r2, 0, 1/r2 -> half-extents 1, 2, 0, 1 px
    c = np.diag([1 / R2, 4 / R2, 0.0, 1 / R2])[None]
    np.testing.assert_allclose(relax_boxes([[10.0, 10.0, 20.0, 20.0]], c), [[9.0, 8.0, 20.0, 21.0]])
    b = np.array([[10.0, 10.0, 20.0, 20.0]])
    out = relax_boxes(b, None)
    np.testing.assert_array_equal(out, b)
    out[0, 0] = 0.0
    assert b[0, 0] == 10.0  # a new array even without covariances
    assert relax_boxes(np.zeros((0, 4)), np.zeros((0, 4, 4))).shape == (0, 4)
    assert relax_boxes(np.zeros((0, 4)), None).shape == (0, 4)
    with pytest.raises(UtrackError, match="covariances must have 1 rows, got 2"):
        relax_boxes(b, np.zeros((2, 4, 4)))
    with pytest.raises(UtrackError, match=r"boxes must have shape \(N, 4\)"):
        relax_boxes(np.zeros((1, 3)), None)
    with pytest.raises(UtrackError, match="boxes must be xyxy"):
        relax_boxes([[2.0, 0.0, 1.0, 1.0]], np.zeros((1, 4, 4)))


def test_corner_functions_empty() -> None:
    ce = corner_ellipses(np.zeros((0, 4)), np.zeros((0, 4, 4)))
    assert ce.top_left.semi_axes.shape == (0, 2) and ce.bottom_right.angle.shape == (0,)
    assert corner_extents(np.zeros((0, 4, 4))).shape == (0, 4)
    for rule in RULES:
        keep = ellipse_filter(np.zeros((0, 4)), np.zeros((0, 4, 4)), 0.5, rule=rule)  # type: ignore[arg-type]
        assert keep.shape == (0,) and keep.dtype == np.bool_
    assert ellipse_filter(np.zeros((0, 4)), None, 0.5).shape == (0,)
    assert gaussian_entropy(np.zeros((0, 4, 4))).shape == (0,)
    assert gaussian_entropy(None, n=0).shape == (0,)


def test_corner_errors() -> None:
    with pytest.raises(
        UtrackError, match=r"covariances must have shape \(N, 4, 4\), got \(1, 2, 2\)"
    ):
        corner_extents(np.zeros((1, 2, 2)))
    with pytest.raises(UtrackError, match=r"boxes must have shape \(2, 4\), got \(1, 4\)"):
        corner_ellipses(np.zeros((1, 4)), np.zeros((2, 4, 4)))
    bad = np.eye(4)[None].copy()
    bad[0, 0, 3] = 0.5
    with pytest.raises(UtrackError, match=r"covariances must be symmetric \(at \[0\]"):
        corner_extents(bad)
    neg = np.eye(4)[None].copy()
    neg[0, 2, 2] = -1.0
    with pytest.raises(
        UtrackError, match=r"covariances must have non-negative variances \(negative at \[0\]\)"
    ):
        relax_boxes([[0.0, 0.0, 1.0, 1.0]], neg)
    with pytest.raises(UtrackError, match="covariances contain NaN or inf"):
        corner_extents(np.full((1, 4, 4), np.nan))


# ----------------------------------------------------------------------------- filter
def test_ellipse_filter_paper_golden() -> None:
    boxes = np.array([[0.0, 0.0, 10.0, 20.0]] * 2)
    # identity: a = b = sqrt(5.99) = 2.45 <= 0.6 * 10 = 6 and <= 0.6 * 20 = 12 -> kept
    # 100 I: a = b = 24.5 > 6 -> dropped
    covs = np.stack([np.eye(4), 100 * np.eye(4)])
    assert ellipse_filter(boxes, covs, 0.6).tolist() == [True, False]
    assert ellipse_filter(boxes, None, 0.6).tolist() == [True, True]


def test_ellipse_filter_boundary_paper_vs_released() -> None:
    # a = b = tau * w exactly: "paper" keeps (<=), "released" (strict <) drops.
    w = 10.0
    tau = 0.5
    r2 = chi2_2dof_quantile(0.95)
    var = (tau * w) ** 2 / r2  # semi-axis sqrt(r2 * var) = 5 = tau * w ...
    while np.sqrt(r2 * var) < 5.0:  # ... exactly, so that 2a = 10 is an integer
        var = np.nextafter(var, np.inf)
    assert np.sqrt(r2 * var) == 5.0
    box = np.array([[0.0, 0.0, w, 40.0]])
    cov = (var * np.eye(4))[None]
    assert ellipse_filter(box, cov, tau).tolist() == [True]
    assert ellipse_filter(box, cov, tau, rule="released").tolist() == [False]
    assert ellipse_filter(box, cov, tau, rule="axis_aligned").tolist() == [True]


def test_ellipse_filter_released_truncation() -> None:
    # semi-axes 2.9 (full axis 5.8 -> truncated to 5 -> 2.5) against tau * w = 2.6:
    # "paper" drops (2.9 > 2.6), "released" keeps (2.5 < 2.6).
    box = np.array([[0.0, 0.0, 2.6, 100.0]])
    cov = ((2.9**2 / R2) * np.eye(4))[None]
    assert ellipse_filter(box, cov, 1.0).tolist() == [False]
    assert ellipse_filter(box, cov, 1.0, rule="released").tolist() == [True]


def test_ellipse_filter_released_clips_to_image() -> None:
    # box half outside a 10 x 100 image: width 20 becomes 10 after clipping
    box = np.array([[-10.0, 0.0, 10.0, 40.0]])
    cov = ((3.0**2 / R2) * np.eye(4))[None]  # semi-axes 3
    assert ellipse_filter(box, cov, 0.2, rule="released").tolist() == [True]  # 3 < 4
    assert ellipse_filter(box, cov, 0.2, rule="released", image_size=(10, 100)).tolist() == [False]


def test_ellipse_filter_axis_aligned_differs_from_paper() -> None:
    # a wide, short box whose corners are uncertain vertically: the paper pairs the
    # (vertical) major axis with the width, the axis-aligned variant with the height.
    box = np.array([[0.0, 0.0, 100.0, 10.0]])
    cov = np.diag([1.0, 16.0, 1.0, 16.0])[None] / R2  # ex = 1, ey = 4; a = 4, b = 1
    tau = 0.3  # tau * w = 30, tau * h = 3
    assert ellipse_filter(box, cov, tau, rule="paper").tolist() == [True]  # 4 <= 30, 1 <= 3
    assert ellipse_filter(box, cov, tau, rule="axis_aligned").tolist() == [False]  # 4 > 3


def test_ellipse_filter_errors() -> None:
    box, cov = np.zeros((1, 4)), np.zeros((1, 4, 4))
    with pytest.raises(UtrackError, match="tau must be a positive number, got 0"):
        ellipse_filter(box, cov, 0)
    with pytest.raises(UtrackError, match="tau must be a positive number, got nan"):
        ellipse_filter(box, cov, float("nan"))
    with pytest.raises(
        UtrackError, match="rule must be 'paper', 'released' or 'axis_aligned', got 'x'"
    ):
        ellipse_filter(box, cov, 0.5, rule="x")  # type: ignore[arg-type]
    with pytest.raises(UtrackError, match="covariances must have 1 rows, got 2"):
        ellipse_filter(box, np.zeros((2, 4, 4)), 0.5)
    with pytest.raises(
        UtrackError, match=r"image_size must be \(width, height\) with positive sizes"
    ):
        ellipse_filter(box, cov, 0.5, rule="released", image_size=(0, 10))
    with pytest.raises(UtrackError, match=r"prob must lie in \(0, 1\)"):
        ellipse_filter(box, cov, 0.5, prob=0.0)


# ----------------------------------------------------------------------------- entropy
def test_entropy_golden() -> None:
    # identity: 0.5 * log det I + 2 (1 + log 2 pi) = 2 (1 + 1.8378771) = 5.6757541
    h = gaussian_entropy(np.eye(4)[None])
    np.testing.assert_allclose(h, [2.0 * (1.0 + np.log(2.0 * np.pi))], rtol=1e-15)
    assert h[0] == pytest.approx(5.675754132818691, rel=1e-14)
    # diag(1, 4, 9, 16): log det = log 576; H = 0.5 log 576 + 5.6757541
    h = gaussian_entropy(np.diag([1.0, 4.0, 9.0, 16.0])[None])
    np.testing.assert_allclose(h, [0.5 * np.log(576.0) + 5.675754132818691], rtol=1e-14)


def test_entropy_against_scipy() -> None:
    stats = pytest.importorskip("scipy.stats")
    covs = _spd4(np.random.default_rng(3), 5, scale=7.0)
    ref = [stats.multivariate_normal(np.zeros(4), c).entropy() for c in covs]
    np.testing.assert_allclose(gaussian_entropy(covs), ref, rtol=1e-12)


def test_entropy_scaling_and_singular() -> None:
    covs = _spd4(np.random.default_rng(4), 3)
    # scaling the box by k scales S by k^2 and adds 4 log k nats
    np.testing.assert_allclose(
        gaussian_entropy(9.0 * covs), gaussian_entropy(covs) + 4 * np.log(3.0), rtol=1e-12
    )
    singular = np.diag([1.0, 1.0, 1.0, 0.0])[None]
    h = gaussian_entropy(singular)
    assert np.isfinite(h).all()
    np.testing.assert_allclose(h, gaussian_entropy(singular + ENTROPY_JITTER * np.eye(4)))
    assert gaussian_entropy(None, n=3).tolist() == [0.0, 0.0, 0.0]


def test_entropy_errors() -> None:
    with pytest.raises(
        UtrackError, match="n must be a non-negative int when covariances is None, got None"
    ):
        gaussian_entropy(None)
    with pytest.raises(UtrackError, match="got -1"):
        gaussian_entropy(None, n=-1)
    with pytest.raises(UtrackError, match=r"covariances must have shape \(N, 4, 4\)"):
        gaussian_entropy(np.eye(4))
