"""Learned covariance models: fitting, splits, validity, files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.calibration import (
    FEATURE_NAMES,
    ConstantCovarianceModel,
    MatchedDetections,
    SizeProportionalModel,
    apply_to_detections,
    collect_matches,
    detection_features,
    find_sequences,
    fit_model,
    load_model,
    split_frames,
)
from utrack_core.errors import UtrackError

SIZE = (640.0, 480.0)


def _write_sequence(root, name, n_frames, *, rng, wild_second_half=False):
    """A synthetic sequence: 4 people, detections = gt + noise whose std grows as score drops."""
    seq = root / "gt" / name
    (seq / "gt").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text(
        f"[Sequence]\nname={name}\nframeRate=30\nseqLength={n_frames}\nimWidth=640\nimHeight=480\n"
    )
    det_dir = root / "dets"
    det_dir.mkdir(exist_ok=True)
    gt_lines, det_lines = [], []
    half_end = n_frames // 2 + 1
    for f in range(1, n_frames + 1):
        for k in range(4):
            x, y, w, h = 40 + 140 * k + f, 100 + 10 * k, 40 + 5 * k, 110 + 10 * k
            gx, gy = x, y
            if wild_second_half and f > half_end:
                gx, gy = x + 17.0, y - 9.0  # a very different second half of the gt
            gt_lines.append(f"{f},{k + 1},{gx},{gy},{w},{h},1,1,1.0")
            score = 0.5 + 0.12 * k
            std = 0.01 + 0.08 * (1 - score)
            e = rng.normal(0.0, std, size=4) * np.array([w, h, w, h])
            bx, by = x + e[0], y + e[1]
            bw, bh = w + e[2] - e[0], h + e[3] - e[1]
            det_lines.append(f"{f},-1,{bx:.4f},{by:.4f},{bw:.4f},{bh:.4f},{score:.2f},-1,-1,-1")
    (seq / "gt" / "gt.txt").write_text("\n".join(gt_lines) + "\n")
    (det_dir / f"{name}.txt").write_text("\n".join(det_lines) + "\n")
    return root / "dets", root / "gt"


def test_features_shape_and_names():
    boxes = np.array([[0.0, 0.0, 50.0, 100.0], [10.0, 10.0, 60.0, 110.0], [500, 300, 540, 400]])
    f = detection_features(boxes, np.array([0.9, 0.5, 0.7]), SIZE)
    assert f.shape == (3, len(FEATURE_NAMES))
    assert np.isfinite(f).all()
    i = FEATURE_NAMES.index("near_left")
    assert f[0, i] == 1.0 and f[2, i] < 1e-3  # at the border vs far from it
    j = FEATURE_NAMES.index("covered_by_higher")
    assert f[0, j] == 0.0 and f[1, j] > 0.5  # box 1 is mostly covered by the higher-scoring box 0
    assert (
        detection_features(boxes[:1], np.array([0.9]), SIZE)[
            0, FEATURE_NAMES.index("max_iou_neighbour")
        ]
        == 0
    )


def test_fit_recovers_a_known_heteroscedastic_error():
    rng = np.random.default_rng(0)
    n = 20000
    scores = rng.uniform(0.3, 1.0, n)
    boxes = np.column_stack([rng.uniform(50, 500, n), rng.uniform(50, 300, n)])
    wh = np.column_stack([rng.uniform(20, 80, n), rng.uniform(60, 160, n)])
    boxes = np.column_stack([boxes, boxes + wh])
    std = 0.01 + 0.1 * (1 - scores)  # in box-size units
    size = np.column_stack([wh, wh])
    errors = rng.normal(size=(n, 4)) * std[:, None] * size
    # features frame by frame (20 detections a frame), as at inference
    feats = np.concatenate(
        [detection_features(boxes[i : i + 20], scores[i : i + 20], SIZE) for i in range(0, n, 20)]
    )
    model = fit_model(feats, errors, boxes)
    _, got_std = model.normalised_moments(feats)
    rel = got_std / std[:, None]
    assert abs(np.median(rel) - 1.0) < 0.1
    # the learned model is better than both baselines on fresh data from the same law
    test_err = rng.normal(size=(n, 4)) * std[:, None] * size
    from utrack_core.eval import gaussian_nll

    nll = {
        "learned": gaussian_nll(
            boxes, model.covariance_from_features(feats, boxes), boxes + test_err
        ).mean(),
        "constant": gaussian_nll(
            boxes,
            ConstantCovarianceModel.fit(errors).covariance_from_features(feats, boxes),
            boxes + test_err,
        ).mean(),
        "size": gaussian_nll(
            boxes,
            SizeProportionalModel.fit(errors, boxes).covariance_from_features(feats, boxes),
            boxes + test_err,
        ).mean(),
    }
    assert nll["learned"] < nll["size"] < nll["constant"]


def test_fit_never_uses_ground_truth_outside_its_split(tmp_path):
    a_dets, a_gt = _write_sequence(tmp_path / "a", "SEQ-01", 40, rng=np.random.default_rng(5))
    b_dets, b_gt = _write_sequence(
        tmp_path / "b", "SEQ-01", 40, rng=np.random.default_rng(5), wild_second_half=True
    )
    models = []
    for dets, gt in ((a_dets, a_gt), (b_dets, b_gt)):
        (src,) = find_sequences(dets, gt)
        frames = split_frames(src.gt_dir, "first_half")
        assert (frames.start, frames.stop) == (1, 22)
        m = collect_matches(src, frames)
        assert m.frames.max() <= 21
        models.append(fit_model(m.features, m.errors, m.boxes))
    for key in ("alpha", "beta", "correlation", "feature_mean", "feature_std"):
        np.testing.assert_array_equal(getattr(models[0], key), getattr(models[1], key))
    # ... while the second half does see the difference
    (src_a,) = find_sequences(a_dets, a_gt)
    (src_b,) = find_sequences(b_dets, b_gt)
    second = split_frames(src_a.gt_dir, "second_half")
    ea = collect_matches(src_a, second).errors
    eb = collect_matches(src_b, second).errors
    assert np.abs(eb).mean() > 3 * np.abs(ea).mean()


@pytest.mark.parametrize("scale", [1e-6, 1e-3, 1.0, 1e3, 1e7])
def test_predicted_covariances_are_valid_for_extreme_boxes(scale):
    rng = np.random.default_rng(1)
    n = 400
    boxes = rng.uniform(0, 400, (n, 2))
    boxes = np.column_stack([boxes, boxes + rng.uniform(10, 100, (n, 2))])
    errors = rng.normal(0, 3, (n, 4))
    feats = detection_features(boxes, rng.uniform(0.1, 1, n), SIZE)
    model = fit_model(feats, errors, boxes)
    test = np.array(
        [[0.0, 0.0, scale, scale], [-scale, -scale, 0.0, 0.0], [5.0, 5.0, 5.0, 5.0 + scale]]
    )
    for m in (model, ConstantCovarianceModel.fit(errors), SizeProportionalModel.fit(errors, boxes)):
        covs = m.predict(test, np.array([0.9, 0.1, 0.5]), SIZE)
        assert np.isfinite(covs).all()
        assert np.linalg.eigvalsh(covs).min() > 0
        Detections(boxes=test, scores=[0.9, 0.1, 0.5], covariances=covs)  # validates, no warning


def test_model_file_round_trip_and_errors(tmp_path):
    rng = np.random.default_rng(2)
    boxes = np.column_stack([rng.uniform(0, 300, (300, 2)), rng.uniform(320, 600, (300, 2))])
    errors = rng.normal(0, 2, (300, 4))
    feats = detection_features(boxes, rng.uniform(0.2, 1, 300), SIZE)
    for model in (
        fit_model(feats, errors, boxes),
        ConstantCovarianceModel.fit(errors),
        SizeProportionalModel.fit(errors, boxes),
    ):
        path = tmp_path / f"{model.kind}.json"
        model.save(path, metadata={"note": "test"})
        again = load_model(path)
        np.testing.assert_array_equal(
            model.predict(boxes, np.full(300, 0.5), SIZE),
            again.predict(boxes, np.full(300, 0.5), SIZE),
        )
        assert json.loads(path.read_text())["metadata"] == {"note": "test"}
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(UtrackError, match="cannot read a covariance model"):
        load_model(bad)
    bad.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(UtrackError, match="not a utrack-covariance-model file"):
        load_model(bad)
    doc = json.loads((tmp_path / "heteroscedastic.json").read_text())
    doc["beta"] = doc["beta"][:-1]
    bad.write_text(json.dumps(doc))
    with pytest.raises(UtrackError, match="'beta' must be a finite array of shape"):
        load_model(bad)
    with pytest.raises(UtrackError, match="need at least"):
        fit_model(feats[:10], errors[:10], boxes[:10])


def test_apply_to_detections_keeps_boxes_and_adds_covariances():
    rng = np.random.default_rng(4)
    boxes = np.column_stack([rng.uniform(0, 300, (100, 2)), rng.uniform(320, 600, (100, 2))])
    model = SizeProportionalModel.fit(rng.normal(0, 2, (100, 4)), boxes)
    dets = Detections(boxes=boxes[:3], scores=[0.9, 0.8, 0.7])
    out = apply_to_detections(model, dets, SIZE)
    np.testing.assert_array_equal(out.boxes, dets.boxes)
    assert out.covariances.shape == (3, 4, 4)
    assert len(apply_to_detections(model, Detections.empty(), SIZE)) == 0


def test_find_sequences_pairs_detector_suffixes(tmp_path):
    (tmp_path / "gt" / "MOT17-02-FRCNN" / "gt").mkdir(parents=True)
    (tmp_path / "gt" / "MOT17-02-FRCNN" / "gt" / "gt.txt").write_text("")
    (tmp_path / "dets").mkdir()
    (tmp_path / "dets" / "MOT17-02-SDP.txt").write_text("")
    (src,) = find_sequences(tmp_path / "dets", tmp_path / "gt")
    assert src.name == "MOT17-02-FRCNN"
    with pytest.raises(UtrackError, match="no detection file"):
        find_sequences(tmp_path / "dets", tmp_path / "gt", exclude=["MOT17-02"])
    with pytest.raises(UtrackError, match="does not exist"):
        find_sequences(tmp_path / "nope", tmp_path / "gt")
    assert len(MatchedDetections.concatenate([])) == 0


def test_mot15_ground_truth_without_visibility_is_used(tmp_path):
    seq = tmp_path / "gt" / "TUD-X"
    (seq / "gt").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text(
        "[Sequence]\nname=TUD-X\nframeRate=25\nseqLength=4\nimWidth=640\nimHeight=480\n"
    )
    # MOT15: 10 columns, conf 1, world coordinates -1 (no class, no visibility)
    (seq / "gt" / "gt.txt").write_text(
        "".join(f"{f},1,100,100,50,120,1,-1,-1,-1\n" for f in range(1, 5))
    )
    (tmp_path / "dets").mkdir()
    (tmp_path / "dets" / "TUD-X.txt").write_text(
        "".join(f"{f},-1,102,99,49,122,0.9,-1,-1,-1\n" for f in range(1, 5))
    )
    (src,) = find_sequences(tmp_path / "dets", tmp_path / "gt")
    m = collect_matches(src, split_frames(src.gt_dir, "all"), min_visibility=0.25)
    assert len(m) == 4
    np.testing.assert_allclose(m.errors[0], [-2.0, 1.0, -1.0, -1.0])
