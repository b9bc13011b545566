"""Issue #29 part 2: the unlabelled scale fit (``calibrate fit --unlabelled``) and NEES."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from utrack_core.calibration import (
    ConstantCovarianceModel,
    HeteroscedasticModel,
    SizeProportionalModel,
    load_model,
)
from utrack_core.calibration.unlabelled import fit_unlabelled_scale, scale_model
from utrack_core.cli import main
from utrack_core.consistency import CHI2_4DOF_MEDIAN, SelfCalibrationConfig, nees
from utrack_core.detections import Detections
from utrack_core.errors import UtrackError
from utrack_core.io import read_detections, write_detections
from utrack_core.presets import baseline, uncertaintytrack

CALIBRATED = uncertaintytrack("bytetrack", variant="calibrated")


def stream(
    factor: float, *, sd: float = 8.0, people: int = 6, frames: int = 120, seed: int = 0
) -> list[tuple[int, Detections]]:
    """People walking at constant velocity, boxes with N(0, sd²) corner noise, R = factor sd²."""
    rng = np.random.default_rng(seed)
    start = np.column_stack([rng.uniform(300, 900, people), np.arange(people) * 150 + 80.0])
    vel = rng.uniform(-1.5, 1.5, size=(people, 2))  # stays inside 1280 x 1024
    out = []
    for f in range(1, frames + 1):
        c = start + vel * f
        boxes = np.column_stack([c[:, 0] - 25, c[:, 1] - 50, c[:, 0] + 25, c[:, 1] + 50])
        boxes += rng.normal(0, sd, size=boxes.shape)
        cov = np.tile(np.eye(4) * sd**2 * factor, (people, 1, 1))
        out.append((f, Detections(boxes=boxes, scores=np.full(people, 0.9), covariances=cov)))
    return out


@pytest.mark.parametrize("statistic", ["measurement", "innovation"])
def test_a_covariance_four_times_too_large_gets_a_quarter(statistic: str) -> None:
    cfg = SelfCalibrationConfig(statistic=statistic)  # type: ignore[arg-type]
    right = fit_unlabelled_scale(CALIBRATED, [stream(1.0)], selfcal=cfg)
    wrong = fit_unlabelled_scale(CALIBRATED, [stream(4.0)], selfcal=cfg)
    # R x 4 needs c / 4 to reach the same filter: the convention is R -> c R
    assert wrong.scale / right.scale == pytest.approx(0.25, rel=0.25)
    assert wrong.matches > 500 and wrong.statistic == statistic
    assert wrong.scales[-1] == wrong.scale and len(wrong.scales) <= 4
    # the fit brought the median to the target (within the last pass's tolerance)
    assert wrong.median_nis_before < CHI2_4DOF_MEDIAN / 2  # R too large: NIS too small
    assert wrong.median_nis_after == pytest.approx(CHI2_4DOF_MEDIAN, rel=0.25)


def test_the_measurement_statistic_is_exactly_equivariant() -> None:
    cfg = SelfCalibrationConfig(statistic="measurement")
    right = fit_unlabelled_scale(CALIBRATED, [stream(1.0, sd=2.0)], selfcal=cfg)
    wrong = fit_unlabelled_scale(CALIBRATED, [stream(4.0, sd=2.0)], selfcal=cfg)
    assert wrong.scale / right.scale == pytest.approx(0.25, rel=0.02)  # the fit's tolerance


def test_innovation_statistic_at_its_bound_is_an_error() -> None:
    # 2 px noise on 100 px boxes: ByteTrack's process noise (h/20) explains the innovations
    with pytest.raises(UtrackError, match=r"process noise alone explains.*--statistic measurement"):
        fit_unlabelled_scale(CALIBRATED, [stream(1.0, sd=2.0)])


def test_too_few_matches_and_missing_covariances_are_errors() -> None:
    with pytest.raises(UtrackError, match=r"only \d+ confident matches .* need at least 50"):
        fit_unlabelled_scale(CALIBRATED, [stream(1.0, frames=5, people=2)])
    bare = [(f, d.with_covariances(None)) for f, d in stream(1.0, frames=3)]
    with pytest.raises(UtrackError, match="sequence 0, frame 1: detections without cov"):
        fit_unlabelled_scale(CALIBRATED, [bare])
    with pytest.raises(UtrackError, match="measurement_noise 'jacobian' or 'released'"):
        fit_unlabelled_scale(baseline("bytetrack"), [stream(1.0)])
    with pytest.raises(UtrackError, match=r"runs ByteTrack .* got a OCSORTConfig"):
        fit_unlabelled_scale(uncertaintytrack("ocsort"), [stream(1.0)])


def test_scale_model_multiplies_every_covariance() -> None:
    rng = np.random.default_rng(1)
    boxes = np.array([[10.0, 20.0, 60.0, 140.0], [300.0, 50.0, 340.0, 130.0]])
    feats = rng.normal(size=(2, 7))
    f = feats.shape[1]
    het = HeteroscedasticModel(
        feature_names=tuple(f"f{i}" for i in range(f)), feature_mean=np.zeros(f),
        feature_std=np.ones(f), alpha=rng.normal(0, 0.02, (f + 1, 4)),
        beta=np.full((f + 1, 4), -3.0) + rng.normal(0, 0.1, (f + 1, 4)),
        correlation=np.eye(4) * 0.8 + 0.2,
    )
    models = [ConstantCovarianceModel(np.diag([4.0, 9.0, 4.0, 9.0])),
              SizeProportionalModel(np.eye(4) * 0.01), het]  # fmt: skip
    floor = np.eye(4) * 1e-4  # the variance floor every covariance gets, unscaled
    for model in models:
        base = model.covariance_from_features(feats, boxes) - floor
        scaled = scale_model(model, 0.3).covariance_from_features(feats, boxes) - floor
        np.testing.assert_allclose(scaled, 0.3 * base, rtol=1e-9, atol=1e-12)
    with pytest.raises(UtrackError, match="scale must be a finite positive number"):
        scale_model(models[0], 0.0)


def test_scale_model_moves_the_clip_ranges_with_the_predictions() -> None:
    # A fitted model clips its predictions to what it gave on its fit data; the scaled
    # model must clip to the scaled ranges, or the clip would undo part of the scale
    # (before the fix: at scale 4 a median factor of 2.8 on the fit data, some boxes 1.0).
    from utrack_core.calibration import detection_features, fit_model

    rng = np.random.default_rng(3)
    n, size = 2000, (640.0, 480.0)
    xy = np.column_stack([rng.uniform(150, 450, n), rng.uniform(100, 300, n)])
    wh = np.column_stack([rng.uniform(20, 60, n), rng.uniform(60, 120, n)])
    boxes = np.column_stack([xy, xy + wh])
    scores = rng.uniform(0.3, 1.0, n)
    feats = np.concatenate([detection_features(boxes[i : i + 20], scores[i : i + 20], size)
                            for i in range(0, n, 20)])
    std = 0.02 + 0.08 * (1 - scores)
    model = fit_model(feats, rng.normal(size=(n, 4)) * std[:, None] * np.hstack([wh, wh]), boxes)
    assert model.bias_range is not None and model.log_std_range is not None
    # the fit data, and a box across the left border that the clip binds on
    border = np.array([[-30.0, 150.0, 20.0, 250.0]])
    f_all = np.vstack([feats, detection_features(border, np.array([0.9]), size)])
    b_all = np.vstack([boxes, border])
    assert model.clipped(f_all)[-1] and not model.clipped(feats).any()
    floor = np.eye(4) * 1e-4
    base = model.covariance_from_features(f_all, b_all) - floor
    for s in (0.25, 4.0):
        scaled = scale_model(model, s)
        got = scaled.covariance_from_features(f_all, b_all) - floor
        np.testing.assert_allclose(got, s * base, rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(scaled.clipped(f_all), model.clipped(f_all))


def write_stream(path: Path, factor: float) -> Path:
    write_detections(path, stream(factor), covariances=True)
    return path


def test_fit_unlabelled_writes_a_model_calibrate_apply_reads(tmp_path: Path) -> None:
    dets = write_stream(tmp_path / "seq.txt", 1.0)
    # a model that states 4x the variance of the 8 px noise
    model = ConstantCovarianceModel(np.eye(4) * 256.0)
    model.save(tmp_path / "m.json", metadata={"min_score": 0.1})
    out = tmp_path / "rescaled.json"
    rc = main(["calibrate", "fit", "--unlabelled", "--model", str(tmp_path / "m.json"),
               "--detections", str(dets), "--image-size", "1280", "1024", "--output", str(out),
               "--quiet"])  # fmt: skip
    assert rc == 0
    doc = json.loads(out.read_text())
    fit = doc["metadata"]["unlabelled_fit"]
    assert doc["metadata"]["min_score"] == 0.1  # the source's, so apply's default is unchanged
    assert fit["matches"] > 500 and fit["statistic"] == "measurement"
    c = fit["scale"]
    assert np.asarray(doc["covariance"]) == pytest.approx(256.0 * c * np.eye(4))
    applied = tmp_path / "applied.txt"
    rc = main(["calibrate", "apply", "--model", str(out), "--detections", str(dets),
               "--image-size", "1280", "1024", "--output", str(applied), "--quiet"])
    assert rc == 0
    _, first = next(iter(read_detections(applied)))
    assert first.covariances is not None
    assert first.covariances[0] == pytest.approx(256.0 * c * np.eye(4) + 1e-4 * np.eye(4))
    # and the model's own fit: 4x too large gives a quarter of the right one's scale
    right = fit_unlabelled_scale(CALIBRATED, [stream(1.0)],
                                 selfcal=SelfCalibrationConfig(statistic="measurement"))
    assert c / right.scale == pytest.approx(0.25, rel=0.25)
    assert isinstance(load_model(out), ConstantCovarianceModel)


def test_fit_unlabelled_without_a_model_rescales_the_detections(tmp_path: Path) -> None:
    dets = write_stream(tmp_path / "seq.txt", 4.0)
    out = tmp_path / "out.txt"
    rc = main(["calibrate", "fit", "--unlabelled", "--detections", str(dets), "--output",
               str(out), "--quiet", "--json"])  # fmt: skip
    assert rc == 0
    frames = dict(read_detections(out))
    original = dict(read_detections(dets))
    assert sorted(frames) == sorted(original)
    ratio = frames[7].covariances[0, 0, 0] / original[7].covariances[0, 0, 0]  # type: ignore[index]
    assert 0.2 < ratio < 0.45  # about 1.25 / 4: the innovations hold the prediction's error


def test_nees_against_a_hand_computed_value() -> None:
    x = np.array([[1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 0.0, 0.0]])
    truth = np.array([[2.0, 2.0, 3.0, 6.0], [3.0, 0.0, 0.0, 0.0]])
    P = np.array([np.diag([1.0, 1.0, 1.0, 4.0]), np.diag([9.0, 1.0, 1.0, 1.0])])
    # (1^2 / 1 + 2^2 / 4) = 2 ; 3^2 / 9 = 1
    assert nees(x, P, truth).tolist() == pytest.approx([2.0, 1.0])
    # a correlated pair: e = (1, 1), P = [[2, 1], [1, 2]] -> e^T P^-1 e = 2/3
    assert nees(np.ones((1, 2)), np.array([[[2.0, 1.0], [1.0, 2.0]]]),
                np.zeros((1, 2)))[0] == pytest.approx(2.0 / 3.0)  # fmt: skip
    assert nees(np.zeros((0, 4)), np.zeros((0, 4, 4)), np.zeros((0, 4))).shape == (0,)
    with pytest.raises(UtrackError, match=r"truth must have the shape of estimate \(1, 2\)"):
        nees(np.ones((1, 2)), np.eye(2)[None], np.ones((2, 2)))
    assert math.isfinite(float(nees(x, P, truth).sum()))
