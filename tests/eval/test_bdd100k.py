"""BDD100K (Scalabel JSON) through TrackEval: the shipped sample, conversions, errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from utrack_core.errors import FormatError, UtrackError
from utrack_core.eval import BDD100K_CLASSES, evaluate_bdd100k
from utrack_core.eval._scalabel import load_videos, write_trackeval_files

trackeval = pytest.importorskip("trackeval")

ANNS = "track_sample_anns.json"
PREDS = "track_predictions.json"


def _trackeval_evaluator(tmp: Path, bdd_sample: Path) -> dict[str, Any]:
    """TrackEval's own Evaluator on the converted files: the oracle for our driver."""
    gt_dir, trk = tmp / "gt", tmp / "trk" / "t" / "data"
    gt_dir.mkdir()
    trk.mkdir(parents=True)
    write_trackeval_files(
        load_videos(bdd_sample / ANNS, "gt"), load_videos(bdd_sample / PREDS, "p"), gt_dir, trk
    )
    flags = (
        "PRINT_RESULTS",
        "PRINT_CONFIG",
        "TIME_PROGRESS",
        "OUTPUT_SUMMARY",
        "OUTPUT_DETAILED",
        "PLOT_CURVES",
    )
    off = dict.fromkeys(flags, False)
    evaluator = trackeval.Evaluator({**off, "LOG_ON_ERROR": None, "USE_PARALLEL": False})
    dataset = trackeval.datasets.BDD100K(
        {
            "GT_FOLDER": str(gt_dir),
            "TRACKERS_FOLDER": str(tmp / "trk"),
            "PRINT_CONFIG": False,
            "OUTPUT_FOLDER": str(tmp / "out"),
        }
    )
    metrics = [
        trackeval.metrics.HOTA(),
        trackeval.metrics.CLEAR({"PRINT_CONFIG": False}),
        trackeval.metrics.Identity({"PRINT_CONFIG": False}),
    ]
    res, _ = evaluator.evaluate([dataset], metrics)
    return dict(res["BDD100K"]["t"]["COMBINED_SEQ"])


def _scores(res: dict[str, Any]) -> tuple[float, float, float, int, int, int]:
    return (
        100 * float(np.mean(res["HOTA"]["HOTA"])),
        100 * float(res["CLEAR"]["MOTA"]),
        100 * float(res["Identity"]["IDF1"]),
        int(res["CLEAR"]["CLR_FP"]),
        int(res["CLEAR"]["CLR_FN"]),
        int(res["CLEAR"]["IDSW"]),
    )


def test_sample_matches_trackeval_evaluator(
    bdd_sample: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    expected = _trackeval_evaluator(tmp_path, bdd_sample)
    capsys.readouterr()  # the Evaluator prints a banner whatever the config
    r = evaluate_bdd100k(bdd_sample / ANNS, bdd_sample / PREDS)
    assert r.benchmark == "BDD100K"
    assert r.classes == BDD100K_CLASSES
    assert list(r.sequences) == ["b1c66a42-6f7d68ca"]
    for cls in BDD100K_CLASSES:
        c = r.per_class[cls].combined
        assert (c.HOTA, c.MOTA, c.IDF1, c.FP, c.FN, c.IDs) == pytest.approx(
            _scores(expected[cls]), abs=1e-9
        ), cls
    c = r.combined  # class mean over all eight classes = TrackEval's cls_comb_cls_av
    assert (c.HOTA, c.MOTA, c.IDF1, c.FP, c.FN, c.IDs) == pytest.approx(
        _scores(expected["cls_comb_cls_av"]), abs=1e-9
    )
    assert r.detection_averaged is not None
    d = r.detection_averaged
    assert (d.HOTA, d.MOTA, d.IDF1, d.FP, d.FN, d.IDs) == pytest.approx(
        _scores(expected["cls_comb_det_av"]), abs=1e-9
    )
    # close to the official BDD100K toolkit's test (py-motmetrics): mMOTA 24.32, mIDF1 32.25,
    # FP 126, FN 942, IDs 45
    assert r.m_metrics()["mMOTA"] == pytest.approx(24.32, abs=0.05)
    assert r.m_metrics()["mIDF1"] == pytest.approx(32.25, abs=0.05)
    assert (d.FP, d.FN, d.IDs) == (129, 945, 45)
    assert capsys.readouterr() == ("", "")


def test_sample_ignore_empty_classes(bdd_sample: Path) -> None:
    r = evaluate_bdd100k(bdd_sample / ANNS, bdd_sample / PREDS, empty_classes="ignore")
    # train and bicycle have neither gt nor predictions in this video
    assert r.averaged_classes == ("pedestrian", "rider", "car", "bus", "truck", "motorcycle")
    mean = np.mean([r.per_class[c].combined.HOTA for c in r.averaged_classes])
    assert r.combined.HOTA == pytest.approx(mean)
    assert r.combined.FP == sum(r.per_class[c].combined.FP for c in r.averaged_classes)


def test_sample_gt_against_itself(bdd_sample: Path) -> None:
    r = evaluate_bdd100k(bdd_sample / ANNS, bdd_sample / ANNS, empty_classes="ignore")
    for cls in r.averaged_classes:
        c = r.per_class[cls].combined
        assert (c.HOTA, c.MOTA, c.IDF1) == pytest.approx((100.0, 100.0, 100.0)), cls
    d = json.loads(json.dumps(r.to_dict()))
    assert set(d["m_metrics"]) == {"mHOTA", "mMOTA", "mIDF1"}
    assert d["m_metrics"]["mHOTA"] == pytest.approx(100.0)


# --- small synthetic Scalabel files ---------------------------------------------------


def _frame(video: str, index: int, labels: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "videoName": video,
        "name": f"{video}-{index}.jpg",
        "frameIndex": index,
        "labels": labels,
    }


def _label(tid: str, category: str, x: float, crowd: bool = False) -> dict[str, Any]:
    return {
        "id": tid,
        "category": category,
        "attributes": {"crowd": crowd},
        "box2d": {"x1": x, "y1": 0.0, "x2": x + 10.0, "y2": 10.0},
    }


def _dump(path: Path, data: Any) -> Path:
    path.write_text(json.dumps(data))
    return path


def test_string_ids_folders_and_missing_frames(tmp_path: Path) -> None:
    gt = [
        _frame("v", i, [_label("a-1", "car", 0.0), _label("b-2", "pedestrian", 50.0)])
        for i in range(3)
    ]
    # predictions leave frame 1 out entirely, and wrap the frames in {"frames": [...]}
    pred = [
        _frame("v", i, [_label("x", "car", 0.0), _label("y", "pedestrian", 50.0)]) for i in (0, 2)
    ]
    (tmp_path / "gt").mkdir()
    _dump(tmp_path / "gt" / "v.json", gt)
    p = _dump(tmp_path / "pred.json", {"frames": pred})
    r = evaluate_bdd100k(tmp_path / "gt", p, classes=["car", "pedestrian"])
    for cls in ("car", "pedestrian"):
        c = r.per_class[cls].combined
        assert (c.TP, c.FP, c.FN, c.IDs) == (2, 0, 1, 0)
    assert r.classes == ("car", "pedestrian")


def test_crowd_regions_hide_unmatched_predictions(tmp_path: Path) -> None:
    gt = [_frame("v", 0, [_label("1", "car", 0.0), _label("2", "car", 100.0, crowd=True)])]
    pred = [
        _frame(
            "v", 0, [_label("1", "car", 0.0), _label("2", "car", 100.0), _label("3", "car", 300.0)]
        )
    ]
    c = evaluate_bdd100k(
        _dump(tmp_path / "g.json", gt), _dump(tmp_path / "p.json", pred), classes=["car"]
    ).combined
    # the crowd box is an ignore region: prediction 2 is dropped, 3 is a false positive
    assert (c.TP, c.FP, c.FN) == (1, 1, 0)


def test_extra_predicted_videos_are_ignored(tmp_path: Path) -> None:
    gt = [_frame("v", 0, [_label("1", "car", 0.0)])]
    pred = [*gt, _frame("w", 0, [_label("1", "car", 0.0)])]
    r = evaluate_bdd100k(
        _dump(tmp_path / "g.json", gt), _dump(tmp_path / "p.json", pred), classes=["car"]
    )
    assert list(r.sequences) == ["v"]


@pytest.mark.parametrize(
    ("gt", "pred", "error", "match"),
    [
        (
            [_frame("v", 0, [])],
            [_frame("w", 0, [])],
            UtrackError,
            "no predictions for 1 ground-truth video",
        ),
        (
            [_frame("v", 0, [])],
            [_frame("v", 5, [])],
            FormatError,
            "predicted frame index 5 has no ground-truth",
        ),
        (
            [_frame("v", 0, [_label("1", "traffic light", 0.0)])],
            [_frame("v", 0, [])],
            FormatError,
            "unknown category 'traffic light'",
        ),
        (
            [_frame("v", 0, [{"id": "1", "category": "car"}])],
            [_frame("v", 0, [])],
            FormatError,
            "has no 'box2d'",
        ),
        ([{"frameIndex": 0, "labels": []}], [], FormatError, "no 'videoName'"),
        ([_frame("v", 0, []), _frame("v", 0, [])], [], FormatError, "frame index 0 twice"),
        ({"videos": []}, [], FormatError, "expected a JSON list of frames"),
        (
            [_frame("v", 0, [])],
            [_frame("v", 0, [])],
            UtrackError,
            "no ground truth and no predictions",
        ),
    ],
)
def test_scalabel_errors(
    tmp_path: Path, gt: Any, pred: Any, error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match):
        evaluate_bdd100k(
            _dump(tmp_path / "g.json", gt), _dump(tmp_path / "p.json", pred), empty_classes="ignore"
        )


def test_file_errors(tmp_path: Path) -> None:
    good = _dump(tmp_path / "g.json", [_frame("v", 0, [_label("1", "car", 0.0)])])
    with pytest.raises(UtrackError, match="does not exist"):
        evaluate_bdd100k(tmp_path / "nope.json", good)
    (tmp_path / "empty").mkdir()
    with pytest.raises(UtrackError, match=r"holds no \*\.json"):
        evaluate_bdd100k(good, tmp_path / "empty")
    (tmp_path / "bad.json").write_text("[{]")
    with pytest.raises(FormatError, match=r"bad\.json:1: not valid JSON"):
        evaluate_bdd100k(good, tmp_path / "bad.json")
    with pytest.raises(UtrackError, match="classes must be a non-empty subset"):
        evaluate_bdd100k(good, good, classes=["person"])  # type: ignore[list-item]
    with pytest.raises(UtrackError, match="must be a list of class names"):
        evaluate_bdd100k(good, good, classes="car")  # type: ignore[arg-type]
    with pytest.raises(UtrackError, match="empty_classes must be"):
        evaluate_bdd100k(good, good, empty_classes="drop")  # type: ignore[arg-type]
