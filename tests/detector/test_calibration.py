"""Post-hoc covariance calibration: the fits, the checkpoint round trip, the detector."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox import Detector, PostprocessConfig  # noqa: E402
from probyolox.calibration import (  # noqa: E402
    CALIBRATION_KEY,
    CovarianceCalibration,
    fit_covariance_calibration,
)
from probyolox.checkpoint import save_checkpoint  # noqa: E402
from probyolox.config import ModelConfig  # noqa: E402
from probyolox.errors import CheckpointError, ConfigError  # noqa: E402
from probyolox.models.yolox import build_model  # noqa: E402
from utrack_core.eval import probabilistic_quality  # noqa: E402


def _correlated_covariances(rng: np.random.Generator, n: int) -> np.ndarray:
    a = rng.normal(size=(n, 4, 4))
    return a @ np.swapaxes(a, 1, 2) + 0.5 * np.eye(4)


def _draws(rng: np.random.Generator, cov: np.ndarray, true_scale: np.ndarray) -> np.ndarray:
    """Residuals distributed as N(0, D C D), D = diag(sqrt(true_scale))."""
    d = np.sqrt(true_scale)
    chol = np.linalg.cholesky(cov * (d[:, None] * d[None, :]))
    return np.einsum("nij,nj->ni", chol, rng.normal(size=(cov.shape[0], 4)))


def test_single_nll_scale_is_the_closed_form_and_recovers_the_truth() -> None:
    rng = np.random.default_rng(1)
    cov = _correlated_covariances(rng, 40_000)
    r = _draws(rng, cov, np.full(4, 2.5))
    cal = fit_covariance_calibration(np.zeros_like(r), cov, r)
    m2 = np.einsum("ni,nij,nj->n", r, np.linalg.inv(cov), r)
    assert cal.scale == pytest.approx((m2.mean() / 4,) * 4, rel=1e-12)
    assert cal.scale[0] == pytest.approx(2.5, rel=0.02)
    assert cal.num_pairs == 40_000 and cal.method == "nll" and not cal.per_coordinate


def test_per_coordinate_nll_recovers_four_scales_and_is_the_likelihood_optimum() -> None:
    rng = np.random.default_rng(2)
    cov = _correlated_covariances(rng, 40_000)
    truth = np.array([0.5, 2.0, 1.0, 4.0])
    r = _draws(rng, cov, truth)
    cal = fit_covariance_calibration(np.zeros_like(r), cov, r, per_coordinate=True)
    np.testing.assert_allclose(cal.scale, truth, rtol=0.04)

    def nll(scale: np.ndarray) -> float:
        c = CovarianceCalibration(tuple(scale), "nll", True, len(r)).apply(cov)
        sign, logdet = np.linalg.slogdet(c)
        assert (sign > 0).all()
        return float(np.mean(logdet + np.einsum("ni,nij,nj->n", r, np.linalg.inv(c), r)))

    best = nll(np.asarray(cal.scale))
    for i in range(4):
        for f in (0.98, 1.02):
            moved = np.asarray(cal.scale).copy()
            moved[i] *= f
            assert nll(moved) > best


def test_coverage_fit_puts_the_requested_share_inside_the_ellipses() -> None:
    rng = np.random.default_rng(3)
    cov = _correlated_covariances(rng, 5_000)
    # heavy-tailed errors (Student t, 3 dof): the NLL and coverage fits then disagree
    r = _draws(rng, cov, np.ones(4)) / np.sqrt(rng.chisquare(3, size=(5_000, 1)) / 3)
    mu = np.zeros_like(r)
    for prob in (0.9, 0.95):
        cal = fit_covariance_calibration(mu, cov, r, method="coverage", prob=prob)
        q = probabilistic_quality(
            mu, cal.apply(cov), r, rng=np.random.default_rng(0), num_samples=10, prob=prob
        )
        assert q.coverage.corner_rate == pytest.approx(prob, abs=2e-3)
    per = fit_covariance_calibration(mu, cov, r, method="coverage", per_coordinate=True)
    z2 = r**2 / np.diagonal(per.apply(cov), axis1=1, axis2=2)
    np.testing.assert_allclose((z2 <= 1.959964**2).mean(axis=0), 0.95, atol=2e-3)


def test_apply_scales_variances_and_keeps_correlations() -> None:
    cov = np.array([[[4.0, 1.0, 2.0, 0.0], [1.0, 9.0, 0.0, 3.0],
                     [2.0, 0.0, 4.0, 1.0], [0.0, 3.0, 1.0, 9.0]]])  # fmt: skip
    out = CovarianceCalibration((4.0, 1.0, 9.0, 1.0), "nll", True, 1).apply(cov)
    np.testing.assert_allclose(np.diagonal(out[0]), [16.0, 9.0, 36.0, 9.0])
    assert out[0, 0, 2] == pytest.approx(2.0 * math.sqrt(4.0 * 9.0))
    corr = lambda c: c / np.sqrt(np.outer(np.diag(c), np.diag(c)))  # noqa: E731
    np.testing.assert_allclose(corr(out[0]), corr(cov[0]))


def test_bad_inputs_are_named() -> None:
    cov = np.broadcast_to(np.eye(4), (3, 4, 4)).copy()
    z = np.zeros((3, 4))
    with pytest.raises(ValueError, match="shape"):
        fit_covariance_calibration(z[:, :3], cov, z)
    with pytest.raises(ValueError, match="no matched pairs"):
        fit_covariance_calibration(z[:0], cov[:0], z[:0])
    bad = z.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="targets row 1"):
        fit_covariance_calibration(z, cov, bad)
    cov[2] = -np.eye(4)
    with pytest.raises(ValueError, match="positive definite"):
        fit_covariance_calibration(z, cov, z + 1)
    with pytest.raises(ConfigError, match="method"):
        fit_covariance_calibration(z, cov, z, method="median")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="covariance_scale"):
        PostprocessConfig(covariance_scale=(1.0, 1.0, 0.0, 1.0))
    with pytest.raises(ConfigError, match="covariance_scale"):
        PostprocessConfig(covariance_scale=(1.0, 1.0))
    with pytest.raises(ConfigError, match="calibration"):
        PostprocessConfig(calibration="auto")  # type: ignore[arg-type]
    with pytest.raises(CheckpointError, match="covariance_calibration lacks"):
        CovarianceCalibration.from_mapping({"scale": [1, 1, 1, 1]}, "x.pt")
    with pytest.raises(CheckpointError, match=r"x\.pt: covariance_calibration"):
        CovarianceCalibration.from_mapping(
            {"scale": [1, -1, 1, 1], "method": "nll", "per_coordinate": True, "num_pairs": 3},
            "x.pt",
        )


def test_detector_applies_the_stored_calibration(tmp_path) -> None:
    torch.manual_seed(0)
    torch.set_num_threads(1)
    config = ModelConfig(depth=0.33, width=0.125, num_classes=1, test_size=(64, 64))
    model = build_model(config)
    scale = (1.5, 2.0, 2.5, 3.0)
    cal = CovarianceCalibration(scale, "nll", True, 10, fitted_on="test")
    plain = save_checkpoint(tmp_path / "plain.pt", model.state_dict(), model_config=config)
    calibrated = save_checkpoint(
        tmp_path / "cal.pt",
        model.state_dict(),
        model_config=config,
        metadata={CALIBRATION_KEY: cal.to_dict()},
    )
    image = np.random.default_rng(0).integers(0, 255, size=(64, 80, 3), dtype=np.uint8)
    low = PostprocessConfig(score_threshold=0.0)
    raw = Detector.from_checkpoint(plain, postprocess=low, device="cpu").detect(image)[0]
    assert len(raw) > 0
    det = Detector.from_checkpoint(calibrated, postprocess=low, device="cpu")
    assert det.postprocess_config.covariance_scale == scale
    out = det.detect(image)[0]
    np.testing.assert_array_equal(out.boxes, raw.boxes)
    np.testing.assert_array_equal(out.scores, raw.scores)
    np.testing.assert_allclose(out.covariances, cal.apply(raw.covariances), rtol=1e-12)
    off = PostprocessConfig(score_threshold=0.0, calibration="none")
    again = Detector.from_checkpoint(calibrated, postprocess=off, device="cpu").detect(image)[0]
    np.testing.assert_array_equal(again.covariances, raw.covariances)
    explicit = PostprocessConfig(score_threshold=0.0, covariance_scale=(1.0, 1.0, 1.0, 4.0))
    forced = Detector.from_checkpoint(calibrated, postprocess=explicit, device="cpu")
    assert forced.postprocess_config.covariance_scale == (1.0, 1.0, 1.0, 4.0)
    broken = save_checkpoint(
        tmp_path / "broken.pt",
        model.state_dict(),
        model_config=config,
        metadata={CALIBRATION_KEY: {"scale": "wide"}},
    )
    with pytest.raises(CheckpointError, match=r"broken\.pt"):
        Detector.from_checkpoint(broken, device="cpu")
