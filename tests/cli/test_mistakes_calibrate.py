"""Issue #26: ``utrack calibrate``'s last silent wrong answers, one test per message.

An image size that contradicts the sequence (its seqinfo.ini, or boxes lying outside it), an
``apply`` score threshold other than the model's, a model file whose matrices are not
covariances, raw scores that ``fit`` could not take. Real files in ``tmp_path``, ``main(argv)``
in-process, exit code and the one-line message checked.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from utrack_core.calibration import (
    MAX_OUTSIDE_IMAGE_FRACTION,
    ConstantCovarianceModel,
    fitted_min_score,
    image_extent,
)
from utrack_core.io import read_detections

from ..conftest import shared_path
from .test_conventions import det_file, gt_file, one_error_line, run, seqinfo


def rows(path: Path, boxes: list[tuple[int, float, float, float, float, float]]) -> Path:
    """A MOT det.txt from ``(frame, x, y, w, h, score)`` tuples."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{f},-1,{x},{y},{w},{h},{s}\n" for f, x, y, w, h, s in boxes))
    return path


@pytest.fixture
def mot_seq(tmp_path: Path) -> Path:
    """``SEQ-01/det/det.txt`` with its 640x480 ``SEQ-01/seqinfo.ini`` beside (MOT layout)."""
    seqinfo(tmp_path, "SEQ-01", 40, (640, 480))
    return det_file(tmp_path / "SEQ-01" / "det" / "det.txt", range(1, 41))


@pytest.fixture
def model(tmp_path: Path) -> Path:
    """A constant model written by ``calibrate fit`` (default --min-score, recorded: 0.1)."""
    dets, gt = tmp_path / "fit_dets", tmp_path / "fit_gt"
    det_file(dets / "SEQ-01.txt", range(1, 41))
    seqinfo(gt, "SEQ-01", 40)
    gt_file(gt, "SEQ-01", range(1, 41))
    path = tmp_path / "m.json"
    code = run_quiet("calibrate", "fit", "--detections", dets, "--gt", gt, "--output", path,
                     "--kind", "constant", "--quiet")
    assert code == 0
    return path


def run_quiet(*argv: object) -> int:
    from utrack_core.cli import main

    return main([str(a) for a in argv])


# --------------------------------------------------------- --image-size against seqinfo.ini
@pytest.mark.parametrize(
    ("size", "swapped"), [(("1920", "1080"), False), (("480", "640"), True)]
)
def test_image_size_contradicting_the_seqinfo_beside_the_file(
    mot_seq: Path, model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    size: tuple[str, str], swapped: bool,
) -> None:
    out = tmp_path / "cov.txt"
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", mot_seq,
                       "--output", out, "--image-size", *size)
    line = one_error_line(err, "calibrate")
    assert code == 2
    assert f"--image-size {size[0]} {size[1]} contradicts " in line
    assert "seqinfo.ini (imWidth=640, imHeight=480)" in line
    assert "drop --image-size to use the seqinfo.ini, or pass --image-size 640 480" in line
    assert ("(W and H swapped?)" in line) is swapped
    assert not out.exists()
    # the size it names is accepted
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", mot_seq,
                       "--output", out, "--image-size", 640, 480)
    assert code == 0, err


def test_image_size_contradicting_gt_and_seqinfo_options(
    mot_seq: Path, model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    loose = tmp_path / "loose" / "SEQ-01.txt"
    loose.parent.mkdir()
    loose.write_text(mot_seq.read_text())
    ini = tmp_path / "SEQ-01" / "seqinfo.ini"
    for extra in (["--seqinfo", ini], ["--gt", tmp_path]):
        code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", loose,
                           "--output", tmp_path / "o.txt", "--image-size", 1280, 720, *extra)
        line = one_error_line(err, "calibrate")
        assert code == 2 and f"--image-size 1280 720 contradicts {ini}" in line
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", loose,
                       "--output", tmp_path / "o.txt", "--image-size", 640, 480,
                       "--seqinfo", tmp_path / "nope.ini")
    assert code == 1 and "--seqinfo " in one_error_line(err, "calibrate")
    assert "nope.ini: no such file" in err


# ------------------------------------------------------------- boxes outside the stated image
def test_boxes_outside_the_stated_image_are_refused(
    model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets = det_file(tmp_path / "d" / "SEQ-01.txt", range(1, 41))  # x 100..420, y 50..151
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                       "--output", tmp_path / "o.txt", "--image-size", 200, 120)
    line = one_error_line(err, "calibrate")
    assert code == 2
    assert f"--image-size 200 120: 40 of 80 detections of {dets} lie entirely outside a " in line
    assert "200x120 image (more than 1 %; first: frame 1, box x1=302 y1=51 x2=342 y2=151" in line
    assert "the boxes reach x=420, y=151" in line
    assert "give this sequence's frame size" in line and "swapped" not in line
    assert not (tmp_path / "o.txt").exists()


def test_swapped_width_and_height_are_named(
    model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a portrait 480x640 video: people in the lower part, below y = 480
    dets = rows(tmp_path / "P.txt", [(f, 100 + f, 500, 40, 100, 0.9) for f in range(1, 11)])
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                       "--output", tmp_path / "o.txt", "--image-size", 640, 480)
    line = one_error_line(err, "calibrate")
    assert code == 2 and "10 of 10 detections" in line
    assert "W and H swapped? --image-size 480 640 fits them" in line


def test_boxes_a_little_outside_the_frame_are_normal(
    model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 200 boxes cut by the left border (x1 < 0) and one junk box wholly outside: 0.5 % <= 1 %
    boxes = [(f, -20 + (f % 3), 100, 60, 120, 0.9) for f in range(1, 201)]
    dets = rows(tmp_path / "S.txt", [*boxes, (7, 700, 100, 30, 60, 0.2)])
    ext = image_extent(dets, (640, 480))
    assert (ext.num_outside, ext.num_detections) == (1, 201) and not ext.contradicts
    assert ext.fraction_outside < MAX_OUTSIDE_IMAGE_FRACTION
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                       "--output", tmp_path / "o.txt", "--image-size", 640, 480)
    assert code == 0, err
    assert len([d for _, d in read_detections(tmp_path / "o.txt")]) == 200


def test_an_image_far_larger_than_the_boxes_warns(
    model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets = det_file(tmp_path / "d" / "SEQ-01.txt", range(1, 41))  # reach x=420, y=151
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                       "--output", tmp_path / "o.txt", "--image-size", 1920, 1080)
    assert code == 0
    warnings = [ln for ln in err.splitlines() if ln.startswith("warning: ")]
    assert warnings == [
        f"warning: {dets}: the boxes reach only x=420, y=151 of the 1920x1080 image of "
        "--image-size (less than 60 % of a side); check that it is this sequence's frame "
        "size (--seqinfo its seqinfo.ini checks it)"
    ]


def test_a_folder_is_checked_before_any_output(
    model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets, gt = tmp_path / "dets", tmp_path / "gt"
    det_file(dets / "A.txt", range(1, 11))
    det_file(dets / "B.txt", range(1, 11))
    seqinfo(gt, "A", 10)
    seqinfo(gt, "B", 10, (300, 200))  # B's boxes reach x=320: half of them lie beyond 300
    out = tmp_path / "cov"
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                       "--gt", gt, "--output", out)
    line = one_error_line(err, "calibrate")
    assert code == 1
    assert f"{gt / 'B' / 'seqinfo.ini'} (imWidth=300, imHeight=200) does not fit its " in line
    assert f"10 of 20 detections of {dets / 'B.txt'} lie entirely outside" in line
    assert "check that the detections are of this sequence and in its pixels" in line
    assert not out.exists()


def test_fit_refuses_detections_outside_their_seqinfo_image(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets, gt = tmp_path / "dets", tmp_path / "gt"
    det_file(dets / "SEQ-01.txt", range(1, 41))
    seqinfo(gt, "SEQ-01", 40, (200, 120))  # the boxes of person 2 start at x=302
    gt_file(gt, "SEQ-01", range(1, 41))
    code, _, err = run(capsys, "calibrate", "fit", "--output", tmp_path / "m.json",
                       "--detections", dets, "--gt", gt)
    line = one_error_line(err, "calibrate")
    assert code == 1
    assert "seqinfo.ini (imWidth=200, imHeight=120) does not fit its detections: 40 of 80" in line
    assert not (tmp_path / "m.json").exists()


def test_evaluate_without_a_model_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dets, gt = tmp_path / "dets", tmp_path / "gt"
    det_file(dets / "SEQ-01.txt", range(1, 41))
    code, _, err = run(capsys, "calibrate", "evaluate", "--model", tmp_path / "none.json",
                       "--detections", dets, "--gt", gt)
    line = one_error_line(err, "calibrate")
    assert code == 1 and line.endswith(
        f"--model {tmp_path / 'none.json'}: no such file (write one with `calibrate fit`)")


# ------------------------------------------------------------------------ --min-score default
def test_apply_defaults_to_the_models_min_score(
    model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert fitted_min_score(model) == 0.1
    dets = rows(tmp_path / "S.txt", [(f, 100, 100, 40, 100, s) for f in (1, 2)
                                     for s in (0.05, 0.9)])
    code, out, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                         "--output", tmp_path / "o.txt", "--image-size", 640, 480, "--json")
    assert code == 0, err
    report = json.loads(out)
    assert (report["min_score"], report["min_score_from"], report["detections"]) == (
        0.1, "model", 2)
    assert "scores >= 0.1, the model's --min-score" in err
    assert "differs" not in err
    code, out, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                         "--output", tmp_path / "o.txt", "--image-size", 640, 480, "--json",
                         "--min-score", 0, "--overwrite")
    assert code == 0 and json.loads(out)["detections"] == 4
    assert json.loads(out)["min_score_from"] == "--min-score"
    assert f"note: --min-score 0 differs from the 0.1 {model} was fitted with; " in err


def test_a_model_without_a_recorded_min_score_keeps_every_detection(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "lib.json"
    ConstantCovarianceModel(np.eye(4)).save(path)  # the library records no metadata
    assert fitted_min_score(path) is None
    dets = rows(tmp_path / "S.txt", [(1, 100, 100, 40, 100, 0.05), (1, 300, 100, 40, 100, 0.9)])
    code, out, err = run(capsys, "calibrate", "apply", "--model", path, "--detections", dets,
                         "--output", tmp_path / "o.txt", "--image-size", 640, 480, "--json")
    assert code == 0 and json.loads(out)["detections"] == 2
    assert f"note: {path} records no min_score: keeping every detection" in err


def test_evaluate_defaults_to_the_models_min_score(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets, gt = tmp_path / "dets", tmp_path / "gt"
    det_file(dets / "SEQ-01.txt", range(1, 41), score=0.3)
    seqinfo(gt, "SEQ-01", 40)
    gt_file(gt, "SEQ-01", range(1, 41))
    model = tmp_path / "m.json"
    assert run(capsys, "calibrate", "fit", "--detections", dets, "--gt", gt, "--output", model,
               "--kind", "constant", "--min-score", 0.2)[0] == 0
    high = tmp_path / "high.json"
    doc = json.loads(model.read_text())
    doc["metadata"]["min_score"] = 0.5
    high.write_text(json.dumps(doc))
    code, out, _ = run(capsys, "calibrate", "evaluate", "--model", model, "--detections", dets,
                       "--gt", gt, "--json", "--quiet", "--samples", 5)
    assert code == 0 and json.loads(out)["SEQ-01"]["matched"] == 80
    code, _, err = run(capsys, "calibrate", "evaluate", "--model", high, "--detections", dets,
                       "--gt", gt, "--quiet")
    assert code == 1 and "(scores >= 0.5)" in one_error_line(err, "calibrate")


# ------------------------------------------------------------------------------ model files
@pytest.mark.parametrize(
    ("edit", "message"),
    [
        ({"kind": "constant", "covariance": (-np.eye(4)).tolist()},
         "'covariance' must be a symmetric positive semi-definite 4x4 matrix (smallest "
         "eigenvalue -1); refit the model with utrack calibrate fit"),
        ({"kind": "size_proportional", "normalised_covariance": [[1, 2, 0, 0], [0, 1, 0, 0],
                                                                [0, 0, 1, 0], [0, 0, 0, 1]]},
         "'normalised_covariance' must be a symmetric positive semi-definite 4x4 matrix"),
        ({"metadata": {"min_score": "0.1"}},
         "metadata 'min_score' must be a number in [0, 1], got '0.1'"),
        ({"metadata": {"min_score": 2}}, "metadata 'min_score' must be a number in [0, 1], got 2"),
        ({"version": 2}, "unsupported model version 2 (expected 1)"),
    ],
)
def test_malformed_model_files_name_themselves(
    model: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    edit: dict[str, object], message: str,
) -> None:
    doc = json.loads(model.read_text())
    doc.update(edit)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    dets = rows(tmp_path / "S.txt", [(1, 100, 100, 40, 100, 0.9)])
    code, _, err = run(capsys, "calibrate", "apply", "--model", bad, "--detections", dets,
                       "--output", tmp_path / "o.txt", "--image-size", 640, 480)
    assert code == 1 and f"{bad}: {message}" in one_error_line(err, "calibrate")
    assert not (tmp_path / "o.txt").exists()


def test_heteroscedastic_model_with_a_zero_feature_std(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = shared_path("data", "MOT17")
    dets = data / "detections" / "yolox_x_ablation"
    model = tmp_path / "m.json"
    assert run(capsys, "calibrate", "fit", "--detections", dets / "MOT17-09-SDP.txt", "--gt",
               data / "train", "--split", "first-half", "--output", model, "--quiet")[0] == 0
    doc = json.loads(model.read_text())
    doc["feature_std"][3] = 0.0
    model.write_text(json.dumps(doc))
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections",
                       dets / "MOT17-09-SDP.txt", "--output", tmp_path / "o.txt",
                       "--image-size", 1920, 1080)
    assert code == 1
    assert f"{model}: 'feature_std' must be positive, got 0" in one_error_line(err, "calibrate")


# ------------------------------------------------------------------------- raw scores in fit
def test_fit_takes_raw_scores_with_the_option_its_error_names(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets, gt = tmp_path / "dets", tmp_path / "gt"
    det_file(dets / "SEQ-01.txt", range(1, 41), score=7.5)
    seqinfo(gt, "SEQ-01", 40)
    gt_file(gt, "SEQ-01", range(1, 41))
    model = tmp_path / "m.json"
    code, _, err = run(capsys, "calibrate", "fit", "--detections", dets, "--gt", gt,
                       "--output", model, "--kind", "constant")
    line = one_error_line(err, "calibrate")
    assert code == 1 and "score must lie in [0, 1], got 7.5" in line and "--scores clip" in line
    code, _, err = run(capsys, "calibrate", "fit", "--detections", dets, "--gt", gt,
                       "--output", model, "--kind", "constant", "--scores", "clip")
    assert code == 0, err
    assert json.loads(model.read_text())["metadata"]["scores"] == "clip"


# ------------------------------------------------------- the README's fit + apply, on MOT17
def test_readme_fit_and_apply_print_no_spurious_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = shared_path("data", "MOT17")
    dets = data / "detections" / "yolox_x_ablation"
    model = tmp_path / "model.json"
    code, _, err = run(capsys, "calibrate", "fit", "--detections", dets, "--gt", data / "train",
                       "--split", "first-half", "--output", model, "--quiet")
    assert code == 0, err
    # README.md: utrack calibrate apply --model model.json --detections det.txt
    #     --output det_cov.txt --image-size 1920 1080
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections",
                       dets / "MOT17-09-SDP.txt", "--output", tmp_path / "det_cov.txt",
                       "--image-size", 1920, 1080)
    assert code == 0 and "warning" not in err, err
    assert "scores >= 0.1, the model's --min-score" in err
    # every sequence, sizes from --gt: no domain-shift warning on the model's own detector
    code, out, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                         "--gt", data / "train", "--output", tmp_path / "cov", "--json")
    assert code == 0 and "warning" not in err, err
    report = json.loads(out)
    assert len(report) == 7
    assert all(r["domain_check"]["flagged"] == [] and r["min_score"] == 0.1
               for r in report.values())
    # MOT17-05 is 640x480: 1920 1080 contradicts its seqinfo.ini
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections",
                       dets / "MOT17-05-SDP.txt", "--output", tmp_path / "05.txt",
                       "--image-size", 1920, 1080, "--gt", data / "train")
    assert code == 2 and "(imWidth=640, imHeight=480)" in one_error_line(err, "calibrate")
    # and swapped for MOT17-09, with no seqinfo.ini to compare: the boxes give it away
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections",
                       dets / "MOT17-09-SDP.txt", "--output", tmp_path / "09.txt",
                       "--image-size", 1080, 1920)
    line = one_error_line(err, "calibrate")
    assert code == 2 and "6722 of 10184 detections" in line
    assert "W and H swapped? --image-size 1920 1080 fits them" in line
