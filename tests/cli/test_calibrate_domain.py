"""``utrack calibrate apply`` on detections of another detector and dataset: one warning line."""

from __future__ import annotations

import json

from ..conftest import shared_path
from .test_cli import utrack


def test_apply_warns_on_another_detector_and_not_in_distribution(tmp_path):
    mot17 = shared_path("data", "MOT17")
    mot15 = shared_path("data", "MOT15")
    dets = mot17 / "detections" / "yolox_x_ablation"
    model = tmp_path / "m.json"
    utrack("calibrate", "fit", "--detections", dets, "--gt", mot17 / "train",
           "--split", "first-half", "--exclude", "MOT17-02", "MOT17-04", "MOT17-10",
           "MOT17-11", "MOT17-13", "--output", model, "--quiet")  # fmt: skip
    fit_range = json.loads(model.read_text())["fit_range"]
    assert fit_range["num_detections"] == json.loads(model.read_text())["metadata"][
        "matched_detections"
    ]
    # the fit's own detector and sequence (all frames): no warning
    same = utrack("calibrate", "apply", "--model", model, "--detections",
                  dets / "MOT17-09-SDP.txt", "--output", tmp_path / "a.txt",
                  "--image-size", 1920, 1080, "--min-score", 0.1, "--json")  # fmt: skip
    assert "warning" not in same.stderr
    assert json.loads(same.stdout)["domain_check"]["flagged"] == []
    # SORT's Faster R-CNN on MOT15 PETS09-S2L1: its scores lie above any YOLOX-X score
    pets = "PETS09-S2L1"
    other = utrack("calibrate", "apply", "--model", model, "--detections",
                   mot15 / "detections" / "sort_frcnn" / pets / "det.txt",
                   "--output", tmp_path / "b.txt", "--seqinfo",
                   mot15 / "train" / pets / "seqinfo.ini", "--json", "--quiet")  # fmt: skip
    lines = [ln for ln in other.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warning: ")
    assert "score" in lines[0] and "utrack calibrate fit" in lines[0]
    report = json.loads(other.stdout)["domain_check"]
    assert "score" in report["flagged"]
    assert report["features"]["score"]["above_max"] > 0.3
    assert report["num_detections"] == 4359
