"""Domain check of covariance models: fit ranges, per-feature reports, warnings, old files."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.calibration import (
    FEATURE_NAMES,
    DomainCheck,
    DomainShiftWarning,
    FitRange,
    SizeProportionalModel,
    apply_model,
    detection_features,
    domain_report,
    file_domain_report,
    fit_model,
    load_model,
)
from utrack_core.errors import UtrackError
from utrack_core.io import read_detections, write_detections

SIZE = (640.0, 480.0)


def _frames(rng, n_frames, *, score_range, height_range):
    """Frames of 5 non-overlapping people with scores and heights drawn from the ranges."""
    out = []
    for f in range(1, n_frames + 1):
        h = rng.uniform(*height_range, 5)
        x = 20.0 + 120.0 * np.arange(5)
        y = rng.uniform(40, 80, 5)
        boxes = np.column_stack([x, y, x + 0.4 * h, y + h])
        out.append((f, Detections(boxes=boxes, scores=rng.uniform(*score_range, 5))))
    return out


def _fitted(rng):
    frames = _frames(rng, 80, score_range=(0.3, 0.8), height_range=(80, 200))
    boxes = np.concatenate([d.boxes for _, d in frames])
    feats = np.concatenate([detection_features(d.boxes, d.scores, SIZE) for _, d in frames])
    errors = rng.normal(0, 2, boxes.shape)
    return fit_model(feats, errors, boxes), feats


def test_fit_range_brackets_the_fit_data():
    rng = np.random.default_rng(0)
    feats = rng.normal(size=(2000, len(FEATURE_NAMES)))
    fr = FitRange.from_features(feats)
    np.testing.assert_array_equal(fr.minimum, feats.min(axis=0))
    np.testing.assert_array_equal(fr.maximum, feats.max(axis=0))
    assert (fr.low > fr.minimum).all() and (fr.high < fr.maximum).all()
    # 0.5 % on each side of continuous data: 10 of 2000 below, 10 above (to a row)
    np.testing.assert_allclose(fr.outside_fraction, 20 / 2000, atol=1 / 2000)
    rep = domain_report(fr, feats)
    assert rep is not None and rep.flagged == ()
    np.testing.assert_array_equal(rep.outside, 0.0)  # nothing lies beyond its own min/max
    np.testing.assert_allclose(rep.outside_quantiles, fr.outside_fraction)


def test_report_counts_per_feature_and_adds_up_over_frames():
    fr = FitRange.from_features(np.linspace(0.0, 1.0, 101)[:, None].repeat(len(FEATURE_NAMES), 1))
    x = np.full((20, len(FEATURE_NAMES)), 0.5)
    x[:3, 0] = 1.5  # 15 % above the max of feature 0
    x[:2, 2] = -0.5  # 10 % below the min of feature 2
    x[:1, 3] = 2.0  # 5 %: not above the 5 % threshold
    whole = domain_report(fr, x)
    check = DomainCheck(fr)
    for part in np.array_split(x, 7):
        check.add(part)
    check.add(x[:0])  # an empty frame counts nothing
    split = check.report()
    assert whole is not None and split is not None
    np.testing.assert_array_equal(whole.below, split.below)
    np.testing.assert_array_equal(whole.above, split.above)
    assert whole.num_detections == split.num_detections == 20
    assert whole.above[0] == pytest.approx(0.15) and whole.below[2] == pytest.approx(0.10)
    assert whole.flagged == (FEATURE_NAMES[0], FEATURE_NAMES[2])
    msg = whole.message()
    assert f"{FEATURE_NAMES[0]} 15.0 % (> 1)" in msg and f"{FEATURE_NAMES[2]} 10.0 % (< 0)" in msg
    assert "utrack calibrate fit" in msg
    assert "--unlabelled" in msg and "covariance_scale=guarded" in msg  # the label-free fixes
    assert domain_report(fr, x, threshold=0.2).flagged == ()
    assert domain_report(fr, x, threshold=0.2).message() == ""
    table = whole.to_dict()
    assert table["flagged"] == [FEATURE_NAMES[0], FEATURE_NAMES[2]]
    assert table["features"][FEATURE_NAMES[0]]["above_max"] == pytest.approx(0.15)
    assert domain_report(None, x) is None
    assert DomainCheck(fr).report() is None  # nothing counted
    with pytest.raises(UtrackError, match="threshold must be in"):
        DomainCheck(fr, threshold=1.5)


def test_apply_model_warns_on_shifted_detections_only(tmp_path):
    rng = np.random.default_rng(1)
    model, _ = _fitted(rng)
    inside = tmp_path / "inside.txt"
    write_detections(inside, _frames(rng, 30, score_range=(0.35, 0.75), height_range=(90, 190)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert apply_model(model, inside, tmp_path / "a.txt", SIZE) == 150
    # another detector: scores near 1 and taller boxes
    shifted = tmp_path / "shifted.txt"
    write_detections(shifted, _frames(rng, 30, score_range=(0.9, 1.0), height_range=(250, 400)))
    with pytest.warns(DomainShiftWarning, match="score .*log_rel_height") as rec:
        apply_model(model, shifted, tmp_path / "b.txt", SIZE)
    rep = rec[0].message.report  # type: ignore[union-attr]
    assert {"score", "score_sq", "log_rel_height"} <= set(rep.flagged)
    assert rep.above[FEATURE_NAMES.index("score")] == 1.0
    # the warning changes nothing in the output: covariances as without a check
    got = [d.covariances for _, d in read_detections(tmp_path / "b.txt")]
    want = [model.predict(d.boxes, d.scores, SIZE) for _, d in read_detections(shifted)]
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
    # the library report without writing anything, and a caller-supplied check
    again = file_domain_report(model, shifted, SIZE)
    assert again is not None and again.flagged == rep.flagged
    check = DomainCheck(model.fit_range, threshold=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        apply_model(model, shifted, tmp_path / "c.txt", SIZE, domain_check=check)
    assert check.report() is not None and check.report().num_detections == 150  # type: ignore[union-attr]


def test_fit_range_round_trips_and_old_files_load_without_a_check(tmp_path):
    rng = np.random.default_rng(2)
    model, feats = _fitted(rng)
    path = tmp_path / "m.json"
    model.save(path)
    loaded = load_model(path)
    assert model.fit_range is not None and loaded.fit_range is not None  # type: ignore[attr-defined]
    for key in ("low", "high", "minimum", "maximum", "outside_fraction"):
        np.testing.assert_array_equal(getattr(loaded.fit_range, key), getattr(model.fit_range, key))  # type: ignore[attr-defined]
    assert loaded.fit_range.num_detections == len(feats)  # type: ignore[attr-defined]
    # a file written before fit ranges were stored: same covariances, no check, no warning
    doc = json.loads(path.read_text())
    del doc["fit_range"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(doc))
    old_model = load_model(old)
    assert old_model.fit_range is None  # type: ignore[attr-defined]
    boxes = np.array([[10.0, 20.0, 60.0, 200.0], [300.0, 40.0, 340.0, 400.0]])
    np.testing.assert_array_equal(
        old_model.predict(boxes, np.array([0.99, 0.2]), SIZE),
        loaded.predict(boxes, np.array([0.99, 0.2]), SIZE),
    )
    dets = tmp_path / "d.txt"
    write_detections(dets, [(1, Detections(boxes=boxes, scores=[0.99, 0.2]))])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        apply_model(old_model, dets, tmp_path / "o.txt", SIZE)
    assert file_domain_report(old_model, dets, SIZE) is None
    baseline = SizeProportionalModel.fit(rng.normal(0, 2, (50, 4)), np.tile(boxes, (25, 1)))
    assert file_domain_report(baseline, dets, SIZE) is None
    # malformed fit ranges are rejected naming the file and the key
    for mutate, match in (
        (lambda d: d["fit_range"].__setitem__("low", [0.0]), "fit_range 'low' must be a finite"),
        (lambda d: d["fit_range"].pop("max"), "fit_range lacks 'max'"),
        (lambda d: d["fit_range"].__setitem__("quantiles", [0.01, 0.99]), "quantiles"),
        (lambda d: d["fit_range"].__setitem__("num_detections", 0), "num_detections"),
        (lambda d: d.__setitem__("fit_range", [1, 2]), "must be an object"),
    ):
        bad_doc = json.loads(path.read_text())
        mutate(bad_doc)
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps(bad_doc))
        with pytest.raises(UtrackError, match=match) as exc:
            load_model(bad)
        assert str(bad) in str(exc.value)
