"""utrack_core.consistency: NIS, the per-pair noise scale and the online estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from utrack_core.consistency import (
    CHI2_4DOF_MEDIAN,
    OnlineNoiseScale,
    SelfCalibrationConfig,
    nis,
    solve_noise_scale,
)
from utrack_core.errors import UtrackError


def _spd(rng: np.random.Generator, k: int, scale: float = 1.0) -> np.ndarray:
    a = rng.normal(size=(k, 4, 4))
    return scale * (a @ a.swapaxes(1, 2) + 0.5 * np.eye(4))


def test_chi2_median_constant_solves_its_equation() -> None:
    x = CHI2_4DOF_MEDIAN  # P(chi2_4 <= x) = 1 - exp(-x/2)(1 + x/2)
    assert math.isclose(1 - math.exp(-x / 2) * (1 + x / 2), 0.5, abs_tol=1e-12)


def test_nis_equals_explicit_inverse() -> None:
    rng = np.random.default_rng(0)
    S, z = _spd(rng, 6), rng.normal(size=(6, 4))
    want = [zk @ np.linalg.inv(Sk) @ zk for zk, Sk in zip(z, S, strict=True)]
    np.testing.assert_allclose(nis(z, S), want, rtol=1e-10)


def test_solve_noise_scale_hits_target_with_the_prior() -> None:
    rng = np.random.default_rng(1)
    prior, R = _spd(rng, 50, 0.1), _spd(rng, 50)
    z = rng.normal(size=(50, 4)) * 3.0
    c = solve_noise_scale(z, prior, R, target=2.0)
    inside = (c > 1e-3 * 1.01) & (c < 1e3 / 1.01)
    assert inside.sum() > 40
    np.testing.assert_allclose(nis(z, prior + c[:, None, None] * R)[inside], 2.0, rtol=1e-8)


def test_solve_noise_scale_clips_when_the_prior_explains_everything() -> None:
    # the prior alone gives NIS 0.01 < target: no c > 0 reaches it, so the lower bound
    z = np.array([[0.1, 0.0, 0.0, 0.0], [30.0, 0.0, 0.0, 0.0]])
    c = solve_noise_scale(z, np.tile(np.eye(4), (2, 1, 1)), np.tile(np.eye(4), (2, 1, 1)),
                          target=1.0, bounds=(0.01, 100.0))
    np.testing.assert_allclose(c, [0.01, 100.0], rtol=1e-9)
    assert solve_noise_scale(np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4, 4))).shape \
        == (0,)


@pytest.mark.parametrize("statistic", ["innovation", "measurement"])
def test_online_scale_recovers_a_misscaled_r(statistic: str) -> None:
    """Innovations drawn from prior + 5 R: the R-only statistic over-counts, the other not."""
    rng = np.random.default_rng(2)
    est = OnlineNoiseScale(SelfCalibrationConfig(statistic=statistic))  # type: ignore[arg-type]
    for _ in range(30):
        prior, R = _spd(rng, 200, 0.5), _spd(rng, 200)
        L = np.linalg.cholesky(prior + 5.0 * R)
        z = np.einsum("kij,kj->ki", L, rng.normal(size=(200, 4)))
        est.observe(z, prior, R)
    assert est.matches == 6000
    if statistic == "innovation":
        assert 4.5 < est.scale < 5.5
    else:  # the prior's share is read as R: larger than 5
        assert est.scale > 5.5


def test_measurement_statistic_is_scale_equivariant() -> None:
    rng = np.random.default_rng(3)
    z, prior, R = rng.normal(size=(40, 4)), _spd(rng, 40), _spd(rng, 40)
    a = OnlineNoiseScale(SelfCalibrationConfig(statistic="measurement"))
    b = OnlineNoiseScale(SelfCalibrationConfig(statistic="measurement"))
    for _ in range(5):
        a.observe(z, prior, R)
        b.observe(z, prior, 10.0 * R)
        # the start value 1 gets no weight (warm start): c differs by the factor from the
        # first matches on, not only once an average has forgotten its start
        assert math.isclose(math.log(a.scale) - math.log(b.scale), math.log(10.0),
                            rel_tol=1e-9)


def test_the_warm_start_is_a_running_mean_then_the_moving_average() -> None:
    """Frame medians 2, 8, then 8 again: the log-scale is their match-weighted mean while
    fewer than `memory` matches were seen, then moves by ``1 - exp(-n / memory)``."""
    est = OnlineNoiseScale(SelfCalibrationConfig(statistic="measurement", memory=100.0))
    eye = np.tile(np.eye(4), (60, 1, 1))

    def frame(c: float) -> float:  # innovations whose z^T R^-1 z is c times the target
        z = np.zeros((60, 4))
        z[:, 0] = math.sqrt(c * CHI2_4DOF_MEDIAN)
        return est.observe(z, 0 * eye, eye)

    assert math.isclose(frame(2.0), 2.0, rel_tol=1e-12)  # 60 of 60 matches: weight 1
    assert math.isclose(frame(8.0), 4.0, rel_tol=1e-12)  # weight 1/2: geometric mean
    # 180 matches > memory: weight max(1 - exp(-0.6), 60 / 180) = 0.4512
    w = 1 - math.exp(-0.6)
    assert math.isclose(frame(8.0), math.exp(math.log(4.0) + w * math.log(2.0)), rel_tol=1e-12)


@pytest.mark.parametrize("stated", [0.1, 3.0])
def test_the_guard_only_ever_shrinks_r(stated: float) -> None:
    """Innovations `1 / stated` times R's std: the estimate follows them either way; with
    the guard (1/4) the applied factor is 1 for an R too small and estimate / (1/4) for one
    too large, never above 1."""
    rng = np.random.default_rng(4)
    free = OnlineNoiseScale(SelfCalibrationConfig(statistic="measurement"))
    guarded = OnlineNoiseScale(SelfCalibrationConfig(statistic="measurement", guard=0.25))
    eye = np.tile(np.eye(4), (300, 1, 1))
    for _ in range(40):
        z = rng.normal(size=(300, 4)) / stated
        assert guarded.observe(z, 0 * eye, eye) == guarded.scale <= 1.0
        free.observe(z, 0 * eye, eye)
    assert guarded.estimate == free.estimate == free.scale  # the estimate is unguarded
    if stated > 1.0:  # R 9 times too large: estimate ~1/9, applied 4/9
        assert 0.09 < free.estimate < 0.13
        assert guarded.scale == pytest.approx(free.estimate / 0.25, rel=1e-12)
    else:  # R 100 times too small: estimate ~100, applied 1 (R as given)
        assert free.estimate > 50.0 and guarded.scale == 1.0


def test_an_empty_frame_changes_nothing() -> None:
    est = OnlineNoiseScale()
    assert est.observe(np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4, 4))) == 1.0
    assert est.matches == 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"bounds": (2.0, 3.0)}, "bounds must satisfy 0 < low <= 1 <= high, got (2.0, 3.0)"),
        ({"memory": 0.0}, "memory must be a finite positive number, got 0.0"),
        ({"target": math.inf}, "target must be a finite positive number, got inf"),
        ({"min_iou": 1.5}, "min_iou must lie in [0, 1], got 1.5"),
        ({"statistic": "nees"}, "statistic must be 'innovation' or 'measurement', got 'nees'"),
        ({"guard": 0.0}, "guard must lie in (0, 1] or be None, got 0.0"),
        ({"guard": 2.0}, "guard must lie in (0, 1] or be None, got 2.0"),
    ],
)
def test_config_errors(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(UtrackError) as err:
        SelfCalibrationConfig(**kwargs)  # type: ignore[arg-type]
    assert str(err.value) == message
