"""The shipped ``pets09-person`` checkpoint: integrity, loading by name, stored outputs.

``tests/data/pets09_person/detections_398_400.json`` was written by
``benchmarks/train_pets09.py --install`` from the shipped file; the full second-half
evaluation is ``benchmarks/train_pets09.py --evaluate-only pets09-person``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.checkpoint import load_checkpoint  # noqa: E402
from probyolox.errors import CheckpointError  # noqa: E402
from probyolox.weights import BUNDLED_CHECKPOINTS, bundled_card, bundled_checkpoint_path  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
FIXTURE = ROOT / "tests" / "data" / "pets09_person" / "detections_398_400.json"
#: Scores above this are compared one to one (a box near the 0.01 output threshold may
#: appear or not with another CPU's float rounding).
COMPARED_SCORE = 0.05


def test_card_and_file_agree() -> None:
    card = bundled_card("pets09-person")
    path = bundled_checkpoint_path("pets09-person")
    assert path is not None and path.name == card["file"] == "pets09-person.pt"
    assert hashlib.sha256(path.read_bytes()).hexdigest() == card["sha256"]
    assert path.stat().st_size == card["bytes"] < 5_000_000
    assert "CC BY-NC-SA 3.0" in card["licence"] and card["command"]
    metrics = card["evaluation"]["metrics"]
    shipped = metrics["fine-tuned + calibration (pets09-person)"]
    assert shipped["nll"] < metrics["baseline (COCO person, untrained variance)"]["nll"]
    assert shipped["invalid_covariances"] == 0
    # the model it replaced stays on record, with its own second-half numbers
    previous = card["previous"]
    assert previous["sha256"] != card["sha256"]
    prev_metrics = previous["evaluation"]["metrics"]
    prev_row = next(
        prev_metrics[k]
        for k in ("fine-tuned + calibration (pets09-person)", "fine-tuned (pets09-person)")
        if k in prev_metrics
    )
    assert prev_row["ap50"] > 0.9
    assert bundled_checkpoint_path("no-such-name") is None
    assert list(BUNDLED_CHECKPOINTS) == ["pets09-person"]


def test_loads_by_name_and_upcasts() -> None:
    ckpt = load_checkpoint("pets09-person")
    assert ckpt.class_names == ("person",) and ckpt.model_config.num_classes == 1
    assert {v.dtype for v in ckpt.state_dict.values() if v.ndim >= 2} == {torch.float16}
    from probyolox.checkpoint import build_from_checkpoint

    model = build_from_checkpoint(ckpt)
    assert {p.dtype for p in model.parameters()} == {torch.float32}
    assert model.head.logvar_preds[0].weight.abs().sum() > 0  # a trained variance branch


def test_the_stored_calibration_is_applied() -> None:
    from probyolox import Detector, PostprocessConfig
    from probyolox.calibration import CALIBRATION_KEY, CovarianceCalibration

    ckpt = load_checkpoint("pets09-person")
    cal = CovarianceCalibration.from_mapping(ckpt.metadata[CALIBRATION_KEY])
    assert cal.scale == tuple(bundled_card("pets09-person")["calibration"]["scale"])
    assert all(s > 1 for s in cal.scale)  # the trained variances are too narrow
    assert Detector.from_checkpoint(ckpt, device="cpu").postprocess_config.covariance_scale == (
        cal.scale
    )
    raw = Detector.from_checkpoint(ckpt, postprocess=PostprocessConfig(calibration="none"))
    assert raw.postprocess_config.covariance_scale is None


def test_a_corrupt_bundled_file_is_refused(monkeypatch) -> None:
    import probyolox.weights as weights

    card = dict(bundled_card("pets09-person"), sha256="0" * 64)
    monkeypatch.setattr(weights, "bundled_card", lambda name: card)
    with pytest.raises(CheckpointError, match="reinstall the package"):
        load_checkpoint("pets09-person")


def test_missing_file_error_names_the_bundled_checkpoints(tmp_path) -> None:
    with pytest.raises(
        FileNotFoundError, match=r"does not exist.*bundled checkpoints: pets09-person"
    ):
        load_checkpoint(tmp_path / "nope.pt")


def test_reproduces_the_stored_detections(vtest_path) -> None:
    from probyolox import Detector

    expected = json.loads(FIXTURE.read_text())
    path = bundled_checkpoint_path("pets09-person")
    assert expected["checkpoint_sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    torch.set_num_threads(1)
    detector = Detector.from_checkpoint("pets09-person", device="cpu")
    got = list(detector.detect_source(vtest_path, frames=(398, 401)))
    assert [f for f, _ in got] == [e["frame"] for e in expected["frames"]] == [399, 400, 401]
    for (_, dets), exp in zip(got, expected["frames"], strict=True):
        scores = np.array(exp["scores"])
        keep_e = scores >= COMPARED_SCORE
        keep_g = dets.scores >= COMPARED_SCORE
        assert keep_g.sum() == keep_e.sum() > 0
        np.testing.assert_allclose(dets.scores[keep_g], scores[keep_e], atol=2e-3)
        np.testing.assert_allclose(dets.boxes[keep_g], np.array(exp["boxes"])[keep_e], atol=0.05)
        np.testing.assert_allclose(
            dets.covariances[keep_g], np.array(exp["covariances"])[keep_e], rtol=0.02, atol=0.02
        )


def test_detect_cli_accepts_the_bundled_name(vtest_path, tmp_path, capsys) -> None:
    from probyolox.cli import main
    from utrack_core.io import read_detections

    out = tmp_path / "dets.txt"
    argv = [
        "detect", "--checkpoint", "pets09-person", "--source", str(vtest_path),
        "--frames", "399", "--output", str(out), "--no-progress", "--threads", "1",
    ]  # fmt: skip
    assert main(argv) == 0
    frames = list(read_detections(out))
    assert [f for f, _ in frames] == [399] and len(frames[0][1]) > 0
    assert frames[0][1].covariances.shape[1:] == (4, 4)


def test_the_card_keeps_every_previous_model() -> None:
    """The card chain: the replaced models' rows are copied into a new card's tables."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "train_pets09", ROOT / "benchmarks" / "train_pets09.py"
    )
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    card = bundled_card("pets09-person")
    chain = []
    entry = card
    while entry:
        chain.append(entry["sha256"])
        entry = entry.get("previous")
    assert len(chain) == len(set(chain)) >= 3  # this model and the two before it
    rows = bench.previous_rows(card, "second half")
    shipped = card["evaluation"]["metrics"]["fine-tuned + calibration (pets09-person)"]
    assert list(rows) == [
        "baseline (COCO person, untrained variance)",
        *(f"previous pets09-person {sha[:8]} (from its card)" for sha in chain),
    ]
    assert rows[f"previous pets09-person {chain[0][:8]} (from its card)"] == shipped
    # the rows of the models before this one are the ones in this card
    for sha in chain[1:]:
        key = f"previous pets09-person {sha[:8]} (from its card)"
        assert card["evaluation"]["metrics"][key] == rows[key]
    check = bench.previous_rows(card, "issue check")
    assert list(check) == [f"previous pets09-person {chain[0][:8]} (from its card)"]
