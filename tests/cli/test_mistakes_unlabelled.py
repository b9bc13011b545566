"""Issue #29 part 2: the mistakes of ``utrack calibrate fit --unlabelled``, one test each.

Real files in ``tmp_path``, ``main(argv)`` in-process; each mistake exits non-zero with one
line naming what and where, and writes nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from utrack_core.calibration import ConstantCovarianceModel
from utrack_core.cli import main
from utrack_core.io import write_detections

from ..calibration.test_unlabelled import stream
from .test_conventions import det_file

Cap = pytest.CaptureFixture[str]


def run(capsys: Cap, argv: list[str]) -> tuple[int, str]:
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return rc, err[0]


def fit(*extra: str) -> list[str]:
    return ["calibrate", "fit", *extra]


@pytest.fixture
def dets(tmp_path: Path) -> Path:
    path = tmp_path / "seq.txt"
    write_detections(path, stream(1.0), covariances=True)
    return path


@pytest.fixture
def model(tmp_path: Path) -> Path:
    path = tmp_path / "m.json"
    ConstantCovarianceModel(np.eye(4) * 64.0).save(path, metadata={"min_score": 0.1})
    return path


def test_detections_without_covariances_and_no_model(tmp_path: Path, capsys: Cap) -> None:
    mot = det_file(tmp_path / "MOT-01.txt", range(1, 30))
    out = tmp_path / "out.txt"
    rc, msg = run(capsys, fit("--unlabelled", "--detections", str(mot), "--output", str(out)))
    assert rc == 1
    assert f"{mot}: the detections carry no covariances; pass --model FILE" in msg
    assert not out.exists()


def test_too_few_confident_matches(tmp_path: Path, model: Path, capsys: Cap) -> None:
    mot = det_file(tmp_path / "MOT-01.txt", range(1, 6))  # 2 people, 5 frames
    out = tmp_path / "out.json"
    rc, msg = run(capsys, fit("--unlabelled", "--model", str(model), "--detections", str(mot),
                              "--image-size", "400", "200", "--output", str(out)))  # fmt: skip
    assert rc == 1
    assert msg.startswith(f"utrack calibrate: error: --detections {mot}: only ")
    assert "confident matches (score > 0.6, IoU >= 0.5 with the prediction)" in msg
    assert "need at least 50 to fit a scale (give more frames or sequences)" in msg
    assert not out.exists()


def test_innovation_statistic_without_a_solution(tmp_path: Path, capsys: Cap) -> None:
    path = tmp_path / "seq.txt"
    write_detections(path, stream(1.0, sd=2.0), covariances=True)
    rc, msg = run(capsys, fit("--unlabelled", "--statistic", "innovation", "--detections",
                              str(path), "--output", str(tmp_path / "o.txt")))  # fmt: skip
    assert rc == 1
    assert "no scale in [0.001, 1000] brings the median innovation NIS" in msg
    assert "process noise alone explains the innovations" in msg
    assert "--statistic measurement" in msg


def test_gt_is_required_without_unlabelled(dets: Path, tmp_path: Path, capsys: Cap) -> None:
    rc, msg = run(capsys, fit("--detections", str(dets), "--output", str(tmp_path / "m.json")))
    assert rc == 2
    assert "--gt is required (or --unlabelled to fit a scale without labels)" in msg


@pytest.mark.parametrize(("option", "value"), [("--split", "first-half"), ("--kind", "constant"),
                                               ("--iou", "0.7")])  # fmt: skip
def test_labelled_options_are_refused(
    option: str, value: str, dets: Path, tmp_path: Path, capsys: Cap
) -> None:
    rc, msg = run(capsys, fit("--unlabelled", "--detections", str(dets), option, value,
                              "--output", str(tmp_path / "o.txt")))  # fmt: skip
    assert rc == 2
    assert f"{option} is a labelled fit's option; drop it" in msg


def test_unlabelled_options_need_unlabelled(
    dets: Path, model: Path, tmp_path: Path, capsys: Cap
) -> None:
    rc, msg = run(capsys, fit("--model", str(model), "--detections", str(dets), "--gt",
                              str(tmp_path), "--output", str(tmp_path / "o.json")))  # fmt: skip
    assert rc == 2
    assert "--model is an --unlabelled option; drop it or add --unlabelled" in msg


def test_missing_model_and_detections(dets: Path, tmp_path: Path, capsys: Cap) -> None:
    missing = tmp_path / "nope.json"
    rc, msg = run(capsys, fit("--unlabelled", "--model", str(missing), "--detections", str(dets),
                              "--output", str(tmp_path / "o.json")))  # fmt: skip
    assert rc == 1
    assert f"--model {missing}: no such file (write one with `calibrate fit`)" in msg
    rc, msg = run(capsys, fit("--unlabelled", "--detections", str(tmp_path / "none.txt"),
                              "--output", str(tmp_path / "o.json")))  # fmt: skip
    assert rc == 1
    assert f"--detections {tmp_path / 'none.txt'}: no such file or folder" in msg


def test_existing_output_needs_overwrite(
    dets: Path, model: Path, tmp_path: Path, capsys: Cap
) -> None:
    out = tmp_path / "o.json"
    out.write_text("keep")
    rc, msg = run(capsys, fit("--unlabelled", "--model", str(model), "--detections", str(dets),
                              "--image-size", "1280", "1024", "--output", str(out)))  # fmt: skip
    assert rc != 0
    assert str(out) in msg and "--overwrite" in msg
    assert out.read_text() == "keep"


def test_a_tracker_that_ignores_the_covariances(dets: Path, tmp_path: Path, capsys: Cap) -> None:
    rc, msg = run(capsys, fit("--unlabelled", "--detections", str(dets), "--set",
                              "uncertainty.measurement_noise=fixed", "--output",
                              str(tmp_path / "o.txt")))  # fmt: skip
    assert rc == 1
    assert "needs a tracker whose R is the detection covariance" in msg
    assert "got 'fixed'" in msg
