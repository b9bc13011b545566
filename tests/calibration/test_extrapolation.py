"""The covariance model is not extrapolated beyond what it predicted on its fit data."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from utrack_core import calibration as cal
from utrack_core.errors import UtrackError

SIZE = (640.0, 480.0)
SHARED = Path(__file__).resolve().parents[3] / "shared" / "data"


def _fitted_away_from_the_left_border() -> tuple:
    """A model fitted on boxes that never come near the left border (near_left <= 0.08)."""
    rng = np.random.default_rng(3)
    n = 3000
    xy = np.column_stack([rng.uniform(150, 450, n), rng.uniform(100, 300, n)])
    wh = np.column_stack([rng.uniform(20, 60, n), rng.uniform(60, 120, n)])
    boxes = np.column_stack([xy, xy + wh])
    scores = rng.uniform(0.3, 1.0, n)
    feats = np.concatenate([cal.detection_features(boxes[i : i + 20], scores[i : i + 20], SIZE)
                            for i in range(0, n, 20)])
    std = 0.02 + 0.08 * (1 - scores)  # box-size units
    errors = rng.normal(size=(n, 4)) * std[:, None] * np.column_stack([wh, wh])
    return cal.fit_model(feats, errors, boxes), feats


def test_fit_data_predictions_unchanged_and_new_boxes_kept_inside_the_fitted_range():
    model, feats = _fitted_away_from_the_left_border()
    unclipped = dataclasses.replace(model, bias_range=None, log_std_range=None)
    # on its own fit data the clip never binds: the same moments, bit for bit
    for a, b in zip(model.normalised_moments(feats), unclipped.normalised_moments(feats),
                    strict=True):
        np.testing.assert_array_equal(a, b)
    # a box across the left border, which no fitted box touched
    test = np.array([[-30.0, 150.0, 20.0, 250.0]])
    f = cal.detection_features(test, np.array([0.9]), SIZE)
    assert f[0, 4] > 10 * feats[:, 4].max()
    mu, std = model.normalised_moments(f)
    mu0, std0 = unclipped.normalised_moments(f)
    lo, hi = np.exp(model.log_std_range)
    assert ((std >= lo) & (std <= hi)).all()
    assert ((mu >= model.bias_range[0]) & (mu <= model.bias_range[1])).all()
    # ... where the linear regressions alone leave that range
    assert ((std0 < lo) | (std0 > hi)).any() or (
        (mu0 < model.bias_range[0]) | (mu0 > model.bias_range[1])
    ).any()
    np.testing.assert_array_equal(std, np.clip(std0, lo, hi))


def test_ranges_round_trip_and_an_older_file_predicts_as_before(tmp_path):
    model, _ = _fitted_away_from_the_left_border()
    path = tmp_path / "m.json"
    model.save(path)
    doc = json.loads(path.read_text())
    assert np.shape(doc["bias_range"]) == (2, 4) and np.shape(doc["log_std_range"]) == (2, 4)
    again = cal.load_model(path)
    np.testing.assert_array_equal(again.log_std_range, model.log_std_range)
    np.testing.assert_array_equal(again.bias_range, model.bias_range)
    test = np.array([[-30.0, 150.0, 20.0, 250.0], [200.0, 150.0, 240.0, 250.0]])
    scores = np.array([0.9, 0.5])
    np.testing.assert_array_equal(again.predict(test, scores, SIZE),
                                  model.predict(test, scores, SIZE))
    # a file written before the ranges were stored: no clip, its earlier covariances
    del doc["bias_range"], doc["log_std_range"]
    path.write_text(json.dumps(doc))
    old = cal.load_model(path)
    assert old.bias_range is None and old.log_std_range is None
    unclipped = dataclasses.replace(model, bias_range=None, log_std_range=None)
    np.testing.assert_array_equal(old.predict(test, scores, SIZE),
                                  unclipped.predict(test, scores, SIZE))


@pytest.mark.parametrize("key", ["bias_range", "log_std_range"])
def test_a_malformed_range_is_refused_with_its_name(tmp_path, key):
    model, _ = _fitted_away_from_the_left_border()
    path = tmp_path / "m.json"
    model.save(path)
    doc = json.loads(path.read_text())
    doc[key] = doc[key][::-1]  # high above low
    path.write_text(json.dumps(doc))
    with pytest.raises(UtrackError, match=f"{key}.*low.*<= row 1"):
        cal.load_model(path)
    doc[key] = [[0.0] * 4]
    path.write_text(json.dumps(doc))
    with pytest.raises(UtrackError, match=f"'{key}' must be a finite array of shape"):
        cal.load_model(path)


@pytest.mark.skipif(not (SHARED / "MOT17" / "train").is_dir(),
                    reason="needs ../shared/data/MOT17 (the team's shared data)")
def test_a_first_half_model_on_the_second_half_keeps_every_kalman_box_positive(tmp_path):
    """MOT17-02: no first-half box touches the left border; second-half boxes do. Before the
    clip their covariances had standard deviations at both ends of LOG_STD_RANGE (0.1 % and
    200 % of the box) and the covariance Kalman filter output a box of negative width."""
    from utrack_core.config import ByteTrackConfig, UncertaintyConfig
    from utrack_core.eval import slice_mot_file
    from utrack_core.io import iter_frames, read_detections, read_seqinfo
    from utrack_core.trackers import ByteTrack

    (src,) = [s for s in cal.find_sequences(SHARED / "MOT17" / "detections" / "yolox_x_ablation",
                                        SHARED / "MOT17" / "train") if s.name == "MOT17-02-FRCNN"]
    fit = cal.collect_matches(src, cal.split_frames(src.gt_dir, "first_half"))
    model = cal.fit_model(fit.features, fit.errors, fit.boxes)
    info = read_seqinfo(src.gt_dir / "seqinfo.ini")
    raw = tmp_path / "raw.txt"
    slice_mot_file(src.detections, raw, num_frames=info.seq_length, split="second_half")

    def smallest_side(m):
        dets = tmp_path / "dets.txt"
        with warnings.catch_warnings():  # the domain check may or may not speak (< 5 % out)
            warnings.simplefilter("ignore")
            cal.apply_model(m, raw, dets, (float(info.im_width), float(info.im_height)),
                        min_score=0.1)
        tracker = ByteTrack(ByteTrackConfig(uncertainty=UncertaintyConfig(
            measurement_noise="jacobian")))
        sides = [np.inf]
        for _, d in iter_frames(read_detections(dets), 1, 60):
            out = tracker.update(d)
            if len(out):
                sides.append(float((out.boxes[:, 2:] - out.boxes[:, :2]).min()))
        return min(sides)

    assert smallest_side(model) > 0
    # the same model extrapolated, as before the clip: a box of negative width
    assert smallest_side(dataclasses.replace(model, bias_range=None, log_std_range=None)) < 0


def test_the_domain_check_reports_the_share_of_clipped_predictions(tmp_path, capsys):
    """The clip bounds what a few extreme boxes get, and the report says how many there were
    (fewer than the 5 % that flag a feature, so no warning)."""
    from utrack_core.cli import main
    from utrack_core.detections import Detections
    from utrack_core.io import write_detections

    model, feats = _fitted_away_from_the_left_border()
    assert not model.clipped(feats).any()  # its own fit data: nothing clipped
    rng = np.random.default_rng(5)
    frames = []
    for f in range(1, 41):  # 40 frames of 10 ordinary boxes, one crossing the left border
        xy = np.column_stack([rng.uniform(160, 440, 10), rng.uniform(110, 290, 10)])
        boxes = np.hstack([xy, xy + np.array([40.0, 90.0])])
        if f == 7:
            boxes[0] = [-30.0, 150.0, 20.0, 250.0]
        frames.append((f, Detections(boxes=boxes, scores=rng.uniform(0.35, 0.95, 10))))
    dets, mpath = tmp_path / "dets.txt", tmp_path / "m.json"
    write_detections(dets, frames)
    model.save(mpath)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not flagged: 1 of 400 boxes is out
        rep = cal.file_domain_report(model, dets, SIZE)
        cal.apply_model(model, dets, tmp_path / "out.txt", SIZE)
    assert rep is not None and not rep.flagged
    assert rep.clipped == pytest.approx(1 / 400)
    assert rep.to_dict()["clipped"] == pytest.approx(1 / 400)
    # a kind without a clip never reports one
    plain = cal.ConstantCovarianceModel(np.eye(4))
    assert not plain.clipped(feats).any()
    # the command line says it in one note
    code = main(["calibrate", "apply", "--model", str(mpath), "--detections", str(dets),
                 "--output", str(tmp_path / "cli.txt"), "--image-size", "640", "480", "--json"])
    assert code == 0
    out = capsys.readouterr()
    assert "0.2 % of the detections got a clipped covariance" in out.err
    assert json.loads(out.out)["domain_check"]["clipped"] == pytest.approx(1 / 400)


def test_a_clipped_mask_of_the_wrong_length_is_refused() -> None:
    model, feats = _fitted_away_from_the_left_border()
    check = cal.DomainCheck(model.fit_range)
    with pytest.raises(UtrackError, match=r"clipped must have shape \(20,\).*got \(19,\)"):
        check.add(feats[:20], model.clipped(feats[:19]))
