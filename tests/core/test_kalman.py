"""The pure, batched Kalman filter, the motion models and the detector measurement noise."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from utrack_core import UtrackError
from utrack_core.boxes import convert_boxes
from utrack_core.kalman import (
    MEASUREMENT_NOISE_RTOL,
    RELEASED_ASPECT_VARIANCE,
    Gaussian,
    SORTMotionModel,
    XYAHMotionModel,
    detection_measurement_noise,
    mahalanobis_sq,
    predict,
    project,
    update,
)

XYAH = XYAHMotionModel()
SORT = SORTMotionModel()


def _spd(rng: np.random.Generator, n: int, d: int, scale: float = 1.0) -> np.ndarray:
    a = rng.normal(size=(n, d, d))
    c = scale * (a @ a.swapaxes(1, 2) / d + 0.1 * np.eye(d))
    return 0.5 * (c + c.swapaxes(1, 2))


def _assert_sym_psd(cov: np.ndarray) -> None:
    np.testing.assert_array_equal(cov, cov.swapaxes(-1, -2))
    evals = np.linalg.eigvalsh(cov)
    assert np.all(evals[..., 0] >= -1e-9 * np.abs(evals[..., -1])), evals[..., 0]


# ----------------------------------------------------------------------------- filterpy
@pytest.mark.parametrize("model", ["xyah", "sort"])
def test_against_filterpy(model: str) -> None:
    """Joseph-form update and predict agree with filterpy 2.0.0 to 1e-9 (relative)."""
    kalman = pytest.importorskip("filterpy.kalman")
    rng = np.random.default_rng(0)
    z0 = np.array([[320.0, 240.0, 0.45, 110.0]])
    if model == "xyah":
        g = XYAH.initiate(z0)
        F, H = XYAH.transition(), XYAH.H
    else:
        z0 = convert_boxes(convert_boxes(z0, "cxcyah", "xyxy"), "xyxy", "cxcysr")
        g = SORT.initiate(z0)
        F, H = SORT.F, SORT.H
    dim_x = g.mean.shape[1]
    kf = kalman.KalmanFilter(dim_x=dim_x, dim_z=4)
    kf.x, kf.P, kf.F, kf.H = g.mean[0].copy(), g.cov[0].copy(), F, H
    for step in range(40):
        Q = XYAH.process_noise(g.mean)[0] if model == "xyah" else SORT.Q
        g = predict(g, F, Q)
        kf.predict(Q=Q)
        np.testing.assert_allclose(g.mean[0], kf.x, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(g.cov[0], kf.P, rtol=1e-9, atol=1e-9 * np.abs(kf.P).max())
        if step % 5 == 4:
            continue  # a missed frame: predict only
        R = _spd(rng, 1, 4, scale=rng.uniform(0.1, 20.0))[0]
        z = g.mean[:, :4] + rng.multivariate_normal(np.zeros(4), R)[None]
        g = update(g, z, R[None], H)
        kf.update(z[0], R=R)
        np.testing.assert_allclose(g.mean[0], kf.x, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(g.cov[0], kf.P, rtol=1e-9, atol=1e-9 * np.abs(kf.P).max())


def test_batched_equals_one_by_one() -> None:
    rng = np.random.default_rng(1)
    z = np.column_stack(
        [rng.uniform(0, 500, (6, 2)), rng.uniform(0.3, 1.0, 6), rng.uniform(20, 200, 6)]
    )
    g = XYAH.initiate(z)
    R = _spd(rng, 6, 4)
    zz = z + rng.normal(size=(6, 4))
    batched = XYAH.update(XYAH.predict(g), zz, R)
    for i in range(6):
        one = XYAH.update(XYAH.predict(g[i : i + 1]), zz[i : i + 1], R[i : i + 1])
        np.testing.assert_allclose(batched.mean[i], one.mean[0], rtol=1e-13)
        np.testing.assert_allclose(batched.cov[i], one.cov[0], rtol=1e-12, atol=1e-12)
    # R shared by all tracks broadcasts
    shared = update(g, zz, R[0], XYAH.H)
    np.testing.assert_allclose(shared.cov[1], update(g[1:2], zz[1:2], R[:1], XYAH.H).cov[0])


def test_joseph_equals_standard_form_for_optimal_gain() -> None:
    rng = np.random.default_rng(2)
    P = _spd(rng, 1, 8, 5.0)
    R = _spd(rng, 1, 4)
    H = XYAH.H
    g = update(Gaussian(np.zeros((1, 8)), P), np.ones((1, 4)), R, H)
    S = H @ P[0] @ H.T + R[0]
    K = P[0] @ H.T @ np.linalg.inv(S)
    np.testing.assert_allclose(g.cov[0], (np.eye(8) - K @ H) @ P[0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(g.mean[0], K @ np.ones(4), rtol=1e-12)


# ----------------------------------------------------------------------------- invariants
@settings(derandomize=True, max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    steps=st.lists(st.booleans(), min_size=1, max_size=25),
    log_r=st.floats(-4.0, 6.0),
)
def test_covariances_stay_symmetric_psd(seed: int, steps: list[bool], log_r: float) -> None:
    rng = np.random.default_rng(seed)
    z = np.column_stack(
        [rng.uniform(0, 1e3, (3, 2)), rng.uniform(0.2, 2, 3), rng.uniform(5, 300, 3)]
    )
    g = XYAH.initiate(z)
    for do_update in steps:
        g = XYAH.predict(g)
        _assert_sym_psd(g.cov)
        if do_update:
            R = _spd(rng, 3, 4, scale=10.0**log_r)
            zz = g.mean[:, :4] + rng.normal(size=(3, 4))
            g = XYAH.update(g, zz, R)
            _assert_sym_psd(g.cov)


def test_infinite_noise_leaves_state() -> None:
    """R = 1e12 I: the gain is ~P / 1e12, so the state moves by ~1e-8 of the innovation."""
    rng = np.random.default_rng(3)
    g = XYAH.predict(XYAH.initiate(np.array([[100.0, 50.0, 0.5, 80.0]] * 2)))
    z = g.mean[:, :4] + 100.0 * rng.normal(size=(2, 4))
    out = XYAH.update(g, z, np.broadcast_to(1e12 * np.eye(4), (2, 4, 4)))
    np.testing.assert_allclose(out.mean, g.mean, rtol=0, atol=1e-6)
    np.testing.assert_allclose(out.cov, g.cov, rtol=1e-6, atol=1e-9)


def test_zero_noise_snaps_to_measurement() -> None:
    """R = 1e-12 I: the projected posterior mean equals z and its covariance vanishes."""
    rng = np.random.default_rng(4)
    for model, z0 in ((XYAH, [[100.0, 50.0, 0.5, 80.0]]), (SORT, [[100.0, 50.0, 3200.0, 0.5]])):
        g = model.predict(model.initiate(np.asarray(z0 * 2)))
        z = g.mean[:, :4] + rng.normal(size=(2, 4)) * np.array([5.0, 5.0, 0.05, 5.0])
        out = model.update(g, z, np.broadcast_to(1e-12 * np.eye(4), (2, 4, 4)))
        proj = project(out, model.H)
        np.testing.assert_allclose(proj.mean, z, rtol=1e-9, atol=1e-9)
        assert np.abs(proj.cov).max() < 1e-9


# ----------------------------------------------------------------------------- golden
def test_predict_project_update_golden() -> None:
    F = np.array([[1.0, 1.0], [0.0, 1.0]])
    g = predict(Gaussian(np.array([[0.0, 2.0]]), np.eye(2)[None]), F, 0.5 * np.eye(2))
    # x = F x = [2, 2]; P = F I F^T + 0.5 I = [[2, 1], [1, 1]] + 0.5 I
    assert g.mean.tolist() == [[2.0, 2.0]]
    assert g.cov[0].tolist() == [[2.5, 1.0], [1.0, 1.5]]
    H = np.array([[1.0, 0.0]])
    p = project(g, H, np.array([[0.5]]))
    assert p.mean.tolist() == [[2.0]] and p.cov.tolist() == [[[3.0]]]
    assert project(g, H).cov.tolist() == [[[2.5]]]
    # scalar update: K = 2.5 / 3, mean 2 + K (5 - 2) = 4.5, var 2.5 - K * 2.5 = 2.5 / 6
    u = update(g, np.array([[5.0]]), np.array([[[0.5]]]), H)
    np.testing.assert_allclose(u.mean[0, 0], 4.5, rtol=1e-15)
    np.testing.assert_allclose(u.cov[0, 0, 0], 2.5 * 0.5 / 3.0, rtol=1e-14)


def test_xyah_model_golden() -> None:
    z = np.array([[100.0, 50.0, 0.5, 80.0]])
    g = XYAH.initiate(z)
    # ByteTrack: std = [2 wp h, 2 wp h, 1e-2, 2 wp h, 10 wv h, 10 wv h, 1e-5, 10 wv h]
    # with h = 80, wp = 1/20, wv = 1/160: [8, 8, 0.01, 8, 5, 5, 1e-5, 5]
    np.testing.assert_allclose(np.diag(g.cov[0]), np.array([8, 8, 0.01, 8, 5, 5, 1e-5, 5.0]) ** 2)
    assert g.mean[0].tolist() == [100.0, 50.0, 0.5, 80.0, 0, 0, 0, 0]
    # Q: std [4, 4, 1e-2, 4, 0.5, 0.5, 1e-5, 0.5]; R: std [4, 4, 0.1, 4]
    np.testing.assert_allclose(
        np.diag(XYAH.process_noise(g.mean)[0]), np.array([4, 4, 0.01, 4, 0.5, 0.5, 1e-5, 0.5]) ** 2
    )
    np.testing.assert_allclose(
        np.diag(XYAH.fixed_measurement_noise(g.mean)[0]), np.array([4, 4, 0.1, 4]) ** 2
    )
    F = XYAH.transition()
    assert F[0, 4] == F[3, 7] == 1.0 and F[0, 0] == 1.0 and F[4, 0] == 0.0
    np.testing.assert_array_equal(XYAH.H, np.eye(4, 8))
    R = np.eye(4)[None] * 3.0
    np.testing.assert_array_equal(XYAH.initiate(z, R).cov[0, :4, :4], R[0])


def test_xyah_multi_frame_predict() -> None:
    g = XYAH.initiate(np.array([[100.0, 50.0, 0.5, 80.0]]))
    g = Gaussian(g.mean + np.array([0, 0, 0, 0, 1.0, -2.0, 0, 0.5]), g.cov)
    two = XYAH.predict(g, dt=2.0)
    ref = XYAH.predict(XYAH.predict(g))
    np.testing.assert_array_equal(two.mean, ref.mean)
    np.testing.assert_array_equal(two.cov, ref.cov)
    assert two.mean[0, :2].tolist() == [102.0, 46.0]
    for bad in (0, 0.5, 2.5, -1, float("inf")):
        with pytest.raises(UtrackError, match="dt must be a whole number of frames >= 1"):
            XYAH.predict(g, dt=bad)


def test_sort_model_golden() -> None:
    np.testing.assert_array_equal(np.diag(SORT.R), [1.0, 1.0, 10.0, 10.0])
    np.testing.assert_array_equal(np.diag(SORT.Q), [1, 1, 1, 1, 0.01, 0.01, 1e-4])
    F = SORT.F
    assert F[0, 4] == F[1, 5] == F[2, 6] == 1.0 and F[3, 3] == 1.0 and F[3].sum() == 1.0
    g = SORT.initiate(np.array([[10.0, 20.0, 300.0, 0.5]]))
    np.testing.assert_array_equal(np.diag(g.cov[0]), [10, 10, 10, 10, 1e4, 1e4, 1e4])
    p = SORT.predict(Gaussian(g.mean + np.array([0, 0, 0, 0, 1.0, 1.0, 5.0]), g.cov))
    assert p.mean[0].tolist() == [11.0, 21.0, 305.0, 0.5, 1.0, 1.0, 5.0]


# ----------------------------------------------------------------------------- empty
def test_zero_tracks() -> None:
    for model, d in ((XYAH, 8), (SORT, 7)):
        g = model.initiate(np.zeros((0, 4)))
        assert g.mean.shape == (0, d) and g.cov.shape == (0, d, d) and len(g) == 0
        p = model.predict(g)
        assert p.mean.shape == (0, d) and p.cov.shape == (0, d, d)
        u = model.update(p, np.zeros((0, 4)), np.zeros((0, 4, 4)))
        assert u.mean.shape == (0, d) and u.cov.shape == (0, d, d)
        pr = project(u, model.H)
        assert pr.mean.shape == (0, 4) and pr.cov.shape == (0, 4, 4)
    assert XYAH.process_noise(np.zeros((0, 8))).shape == (0, 8, 8)
    assert XYAH.fixed_measurement_noise(np.zeros((0, 8))).shape == (0, 4, 4)


@pytest.mark.parametrize(("t", "d"), [(0, 0), (0, 3), (2, 0)])
def test_mahalanobis_empty(t: int, d: int) -> None:
    proj = Gaussian(np.zeros((t, 4)), np.broadcast_to(np.eye(4), (t, 4, 4)))
    assert mahalanobis_sq(proj, np.zeros((d, 4))).shape == (t, d)
    assert mahalanobis_sq(proj, np.zeros((d, 4)), np.zeros((d, 4, 4))).shape == (t, d)


def test_detection_noise_empty() -> None:
    for fmt in ("cxcyah", "cxcysr"):
        for mode in ("jacobian", "released"):
            out = detection_measurement_noise(
                np.zeros((0, 4)), np.zeros((0, 4, 4)), fmt=fmt, mode=mode
            )
            assert out.shape == (0, 4, 4)


# ----------------------------------------------------------------------------- mahalanobis
def test_mahalanobis_golden_and_loop_reference() -> None:
    g = Gaussian(np.zeros((1, 2)), np.diag([4.0, 1.0])[None])
    # (2^2) / 4 = 1 and (3^2) / 1 = 9
    np.testing.assert_allclose(mahalanobis_sq(g, [[2.0, 0.0], [0.0, 3.0]]), [[1.0, 9.0]])
    rng = np.random.default_rng(5)
    proj = Gaussian(rng.normal(size=(4, 4)) * 10, _spd(rng, 4, 4, 3.0))
    z = rng.normal(size=(5, 4)) * 10
    R = _spd(rng, 5, 4)
    ref = np.array(
        [
            [(zz - m) @ np.linalg.inv(c) @ (zz - m) for zz in z]
            for m, c in zip(proj.mean, proj.cov, strict=True)
        ]
    )
    np.testing.assert_allclose(mahalanobis_sq(proj, z), ref, rtol=1e-10)
    ref_r = np.array(
        [
            [(zz - m) @ np.linalg.inv(c + r) @ (zz - m) for zz, r in zip(z, R, strict=True)]
            for m, c in zip(proj.mean, proj.cov, strict=True)
        ]
    )
    np.testing.assert_allclose(mahalanobis_sq(proj, z, R), ref_r, rtol=1e-10)


def test_mahalanobis_is_chi_square() -> None:
    """Under the model, d^2 ~ chi2(4): its mean is 4 and 95 % fall below CHI2_4DOF_95."""
    from utrack_core.costs import CHI2_4DOF_95

    rng = np.random.default_rng(6)
    cov = _spd(rng, 1, 4, 5.0)
    z = rng.multivariate_normal(np.zeros(4), cov[0], size=20_000)
    d2 = mahalanobis_sq(Gaussian(np.zeros((1, 4)), cov), z)[0]
    assert d2.mean() == pytest.approx(4.0, rel=0.03)
    assert (d2 <= CHI2_4DOF_95).mean() == pytest.approx(0.95, abs=0.006)


def test_mahalanobis_errors() -> None:
    proj = Gaussian(np.zeros((2, 4)), np.broadcast_to(np.eye(4), (2, 4, 4)))
    with pytest.raises(UtrackError, match=r"z must have shape \(D, 4\), got \(3, 2\)"):
        mahalanobis_sq(proj, np.zeros((3, 2)))
    with pytest.raises(UtrackError, match=r"z must have shape \(D, 4\), got \(3, 2\)"):
        mahalanobis_sq(proj[:0], np.zeros((3, 2)))  # checked even with no tracks
    with pytest.raises(UtrackError, match=r"R must have shape \(3, 4, 4\), got \(4, 4\)"):
        mahalanobis_sq(proj, np.zeros((3, 4)), np.eye(4))
    with pytest.raises(UtrackError, match="z contains NaN or inf"):
        mahalanobis_sq(proj, np.full((1, 4), np.nan))
    with pytest.raises(UtrackError, match="R contains NaN or inf"):
        mahalanobis_sq(proj, np.zeros((1, 4)), np.full((1, 4, 4), np.inf))
    singular = Gaussian(np.zeros((1, 4)), np.zeros((1, 4, 4)))
    with pytest.raises(UtrackError, match="needs positive definite innovation covariances"):
        mahalanobis_sq(singular, np.ones((1, 4)))
    with pytest.raises(UtrackError, match=r"projected must be batched over tracks: mean \(T, m\)"):
        mahalanobis_sq(Gaussian(np.zeros(4), np.eye(4)), np.zeros((1, 4)))


# ----------------------------------------------------------------------------- shape errors
def test_gaussian_and_filter_errors() -> None:
    with pytest.raises(
        UtrackError,
        match=r"Gaussian needs mean \(\.\.\., d\) and cov \(\.\.\., d, d\), "
        r"got \(2, 8\) and \(2, 4, 4\)",
    ):
        Gaussian(np.zeros((2, 8)), np.zeros((2, 4, 4)))
    with pytest.raises(UtrackError, match="Gaussian needs"):
        Gaussian(np.zeros(()), np.zeros((1, 1)))
    g = XYAH.initiate(np.array([[1.0, 1.0, 0.5, 10.0]]))
    with pytest.raises(UtrackError, match=r"F must have shape \(\.\.\., 8, 8\), got \(7, 7\)"):
        predict(g, np.eye(7), np.eye(8))
    with pytest.raises(UtrackError, match=r"Q must have shape \(\.\.\., 8, 8\), got \(8,\)"):
        predict(g, np.eye(8), np.ones(8))
    with pytest.raises(UtrackError, match=r"H must have shape \(m, 8\), got \(4, 7\)"):
        update(g, np.zeros((1, 4)), np.eye(4)[None], np.eye(4, 7))
    with pytest.raises(UtrackError, match=r"z must have shape \(1, 4\), got \(4,\)"):
        update(g, np.zeros(4), np.eye(4)[None], XYAH.H)
    with pytest.raises(UtrackError, match=r"R must have shape \(\.\.\., 4, 4\), got \(1, 3, 3\)"):
        update(g, np.zeros((1, 4)), np.eye(3)[None], XYAH.H)
    with pytest.raises(UtrackError, match=r"z and R must be finite"):
        update(g, np.full((1, 4), np.nan), np.eye(4)[None], XYAH.H)
    with pytest.raises(UtrackError, match=r"H must have shape \(m, 8\)"):
        project(g, np.eye(4))
    with pytest.raises(UtrackError, match=r"R must have shape \(\.\.\., 4, 4\), got \(2, 2\)"):
        project(g, XYAH.H, np.eye(2))


def test_update_with_singular_innovation_raises_value_error() -> None:
    """A singular S = H P H^T + R is NumPy's LinAlgError, which is a ValueError."""
    g = Gaussian(np.zeros((1, 8)), np.zeros((1, 8, 8)))
    with pytest.raises(ValueError, match="Singular matrix"):
        update(g, np.zeros((1, 4)), np.zeros((1, 4, 4)), XYAH.H)


# ----------------------------------------------------------------------------- detector R
@pytest.mark.parametrize("fmt", ["cxcyah", "cxcysr"])
def test_detection_noise_against_monte_carlo(fmt: str) -> None:
    """``R = J S J^T`` against sampled boxes mapped to the measurement space.

    Box 60 x 120 px, corner stds ~0.7 px: second-order terms are ~1e-4 of the first-order
    ones; 200 000 samples give ~0.3 % sampling error. Tolerance: 2 % of ``sigma_i sigma_j``.
    """
    rng = np.random.default_rng(7)
    box = np.array([[100.0, 200.0, 160.0, 320.0]])
    S = _spd(rng, 1, 4, 0.5)
    R = detection_measurement_noise(box, S, fmt=fmt)  # type: ignore[arg-type]
    samples = rng.multivariate_normal(box[0], S[0], size=200_000, method="cholesky")
    z = convert_boxes(samples, "xyxy", fmt)  # type: ignore[arg-type]
    emp = np.cov(z, rowvar=False)
    sd = np.sqrt(np.diag(R[0]))
    np.testing.assert_allclose(emp / np.outer(sd, sd), R[0] / np.outer(sd, sd), atol=0.02)
    _assert_sym_psd(R)


def test_detection_noise_golden() -> None:
    # identity over (x1, y1, x2, y2) of a 10 x 20 box: var(cx) = var(cy) = 0.5, var(h) = 2,
    # cov(cy, h) = (var(y2) - var(y1)) / 2 = 0; a = w / h: da = (dx2 - dx1) / h - w dh / h^2,
    # var(a) = 2 / 400 + (10 / 400)^2 * 2 = 0.005 + 0.00125 = 0.00625
    # (plus the floor (1e-6 * [h, h, a, h])^2 = [4e-10, 4e-10, 2.5e-13, 4e-10] on the diagonal)
    R = detection_measurement_noise(np.array([[0.0, 0.0, 10.0, 20.0]]), np.eye(4)[None])[0]
    floor = (MEASUREMENT_NOISE_RTOL * np.array([20.0, 20.0, 0.5, 20.0])) ** 2
    np.testing.assert_allclose(np.diag(R), np.array([0.5, 0.5, 0.00625, 2.0]) + floor, rtol=1e-14)
    assert R[1, 3] == 0.0
    # cov(a, h) = -w / h^2 * var(h) = -10 / 400 * 2 = -0.05
    np.testing.assert_allclose(R[2, 3], -0.05, rtol=1e-14)


def test_detection_noise_released() -> None:
    rng = np.random.default_rng(8)
    box = np.array([[0.0, 0.0, 10.0, 20.0]])
    S = _spd(rng, 1, 4)
    full = detection_measurement_noise(box, S)[0]
    rel = detection_measurement_noise(box, S, mode="released")[0]
    # the aspect row is dropped and replaced by the literal variance 0.1 (plus the floor)
    assert rel[2, 2] == pytest.approx(RELEASED_ASPECT_VARIANCE, rel=1e-10)
    assert np.all(rel[2, [0, 1, 3]] == 0.0) and np.all(rel[[0, 1, 3], 2] == 0.0)
    # the cross-covariances of h are zeroed, its variance and the cx/cy block kept
    assert np.all(rel[3, :3] == 0.0) and rel[3, 3] == pytest.approx(full[3, 3])
    np.testing.assert_allclose(rel[:2, :2], full[:2, :2])
    rel_sr = detection_measurement_noise(box, S, fmt="cxcysr", mode="released")[0]
    assert rel_sr[3, 3] == pytest.approx(RELEASED_ASPECT_VARIANCE, rel=1e-10)
    assert np.all(rel_sr[3, :3] == 0.0)


@pytest.mark.parametrize("fmt", ["cxcyah", "cxcysr"])
def test_detection_noise_floor(fmt: str) -> None:
    """A zero detector covariance still gives a positive definite R, with a floor that is
    relative to the box (std 1e-6 h for cx, cy) and so invariant to translation."""
    box = np.array([[10.0, 20.0, 50.0, 100.0]])  # w 40, h 80
    R = detection_measurement_noise(box, np.zeros((1, 4, 4)), fmt=fmt)  # type: ignore[arg-type]
    z = convert_boxes(box, "xyxy", fmt)[0]  # type: ignore[arg-type]
    scale = np.array([80.0, 80.0, abs(z[2]), abs(z[3])])
    np.testing.assert_allclose(np.diag(R[0]), (MEASUREMENT_NOISE_RTOL * scale) ** 2, rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(R[0]) > 0)
    far = detection_measurement_noise(box + 1e7, np.zeros((1, 4, 4)), fmt=fmt)  # type: ignore[arg-type]
    np.testing.assert_allclose(far, R, rtol=1e-6)


def test_detection_noise_errors() -> None:
    box, S = np.array([[0.0, 0.0, 10.0, 20.0]]), np.eye(4)[None]
    with pytest.raises(UtrackError, match=r"mode must be 'jacobian' or 'released', got 'fixed'"):
        detection_measurement_noise(box, S, mode="fixed")  # type: ignore[arg-type]
    with pytest.raises(UtrackError, match=r"fmt must be 'cxcyah' or 'cxcysr', got 'xywh'"):
        detection_measurement_noise(box, S, fmt="xywh")  # type: ignore[arg-type]
    with pytest.raises(UtrackError, match=r"need boxes \(N, 4\) and covariances \(N, 4, 4\)"):
        detection_measurement_noise(box, np.eye(4))
    with pytest.raises(UtrackError, match="must have positive height"):
        detection_measurement_noise(np.array([[0.0, 5.0, 10.0, 5.0]]), S)
