"""The converted COCO YOLOX-nano against the ONNX graph it came from (onnxruntime as oracle)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")
pytest.importorskip("onnx", reason="convert-onnx needs the 'onnx' package (extra 'onnx')")

from probyolox import (  # noqa: E402
    COCO_CLASSES,
    CheckpointError,
    ModelConfig,
    build_from_checkpoint,
    build_model,
    letterbox,
    load_checkpoint,
)
from probyolox.cli import main  # noqa: E402
from probyolox.onnx_convert import convert_onnx, verify_onnx  # noqa: E402

ONNX_SHA256 = "695e750a5d5754bb5a8d5325643b59282191a7e7a564e435a415fd3c578eab14"  # SOURCE.md
TOLERANCE = 1e-4


@pytest.fixture(scope="module")
def converted(onnx_path: Path):
    return convert_onnx(onnx_path)


@pytest.fixture(scope="module")
def ort_session(onnx_path: Path):
    ort = pytest.importorskip("onnxruntime", reason="the oracle needs onnxruntime")
    return ort.InferenceSession(str(onnx_path), providers=["CPUExecutionProvider"])


def test_rebuilds_the_official_state_dict(converted) -> None:
    assert converted.model_config.preset_name() == "nano"
    assert converted.model_config.test_size == (416, 416)
    assert converted.class_names == COCO_CLASSES
    assert converted.metadata["source"]["sha256"] == ONNX_SHA256
    reference = build_model(ModelConfig.preset("nano")).state_dict()
    official = {k: v for k, v in reference.items() if not k.startswith("head.logvar_preds.")}
    assert set(converted.state_dict) == set(official)
    for key, value in official.items():
        assert converted.state_dict[key].shape == value.shape, key
    bn = "backbone.backbone.dark3.1.m.2.conv2.dconv.bn."
    var = converted.state_dict[bn + "running_var"]
    assert torch.equal(torch.sqrt(var + 1e-3), torch.ones_like(var))  # exactly 1 in float32
    assert torch.equal(converted.state_dict[bn + "weight"], torch.ones_like(var))
    assert torch.equal(converted.state_dict[bn + "running_mean"], torch.zeros_like(var))


def test_reproduces_onnxruntime_on_random_inputs(converted, onnx_path: Path, ort_session) -> None:
    model = build_model(converted.model_config).eval()
    model.load_state_dict(converted.state_dict, strict=False)
    generator = torch.Generator().manual_seed(0)
    images = torch.rand((1, 3, 416, 416), generator=generator) * 255.0
    assert verify_onnx(model, onnx_path, images) <= TOLERANCE
    images = torch.rand((1, 3, 416, 416), generator=generator) * 255.0
    reference = ort_session.run(None, {"images": images.numpy()})[0]
    with torch.no_grad():
        assert np.abs(model(images).official().numpy() - reference).max() <= TOLERANCE


def test_reproduces_onnxruntime_on_video_frames(converted, ort_session, vtest_frames) -> None:
    """Scores to 1e-4 everywhere; raw deltas to 1e-4 up to float32 noise.

    The raw deltas of a real frame reach differences of about 1.5e-4 in a handful of the
    14196 values: both float32 implementations are that far from a float64 evaluation of the
    same network (measured: onnxruntime 1.2e-4, ours 1.6e-4), so the bound there is 1e-4
    for 99.9 % of the values and 5e-4 for all.
    """
    model = build_model(converted.model_config).eval()
    model.load_state_dict(converted.state_dict, strict=False)
    for frame in vtest_frames:
        image, _ = letterbox(frame, (416, 416))
        reference = ort_session.run(None, {"images": image[None].numpy()})[0]
        with torch.no_grad():
            ours = model(image[None]).official().numpy()
        diff = np.abs(ours - reference)
        assert diff[..., 4:].max() <= TOLERANCE  # objectness and class probabilities
        assert np.mean(diff[..., :4] > TOLERANCE) <= 1e-3
        assert diff[..., :4].max() <= 5 * TOLERANCE


def test_cli_convert_onnx(onnx_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    output = tmp_path / "nano.pth"
    assert main(["convert-onnx", str(onnx_path), "--output", str(output)]) == 0
    assert "YOLOX-nano, 80 classes, input 416x416" in capsys.readouterr().out
    ckpt = load_checkpoint(output)
    assert ckpt.class_names == COCO_CLASSES
    assert ckpt.metadata["source"]["sha256"] == ONNX_SHA256
    # an official-style loader sees {"model": state_dict}: only the new head is missing
    raw = torch.load(output, weights_only=True)
    model = build_model(ckpt.model_config)
    result = model.load_state_dict(raw["model"], strict=False)
    assert result.unexpected_keys == []
    assert sorted(result.missing_keys) == sorted(
        f"head.logvar_preds.{i}.{p}" for i in range(3) for p in ("weight", "bias")
    )
    assert not build_from_checkpoint(ckpt).training


def test_converter_errors(onnx_path: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.onnx"
    bad.write_text("not a model")
    with pytest.raises(CheckpointError, match="not a readable ONNX model"):
        convert_onnx(bad)
    with pytest.raises(CheckpointError, match="not an export of this architecture"):
        convert_onnx(onnx_path, model_config=ModelConfig.preset("tiny"))
    with pytest.raises(CheckpointError, match=r"Conv_314.*does not fit module 'head.cls_preds.0'"):
        convert_onnx(onnx_path, model_config=ModelConfig.preset("nano", num_classes=1))
    with pytest.raises(FileNotFoundError):
        convert_onnx(tmp_path / "missing.onnx")
    assert main(["convert-onnx", str(bad), "--output", str(tmp_path / "x.pth")]) == 1
