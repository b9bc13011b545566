from __future__ import annotations

import ast
import logging
import pickle
import re
from pathlib import Path

import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox import (  # noqa: E402
    CheckpointError,
    ModelConfig,
    build_from_checkpoint,
    build_model,
    infer_model_config,
    load_checkpoint,
    load_weights,
    save_checkpoint,
)
from probyolox.checkpoint import NEW_HEAD_PREFIX  # noqa: E402

SRC = Path(__file__).resolve().parents[2] / "src" / "probyolox"


def _official_state_dict(config: ModelConfig, seed: int = 0) -> dict:
    """A state dict as an official YOLOX checkpoint holds it (no log-variance branch)."""
    torch.manual_seed(seed)
    model = build_model(config)
    return {k: v for k, v in model.state_dict().items() if not k.startswith(NEW_HEAD_PREFIX)}


def test_official_checkpoint_loads_with_only_the_new_head_missing(tmp_path: Path) -> None:
    state = _official_state_dict(ModelConfig.preset("nano"))
    path = tmp_path / "yolox_nano.pth"
    torch.save({"start_epoch": 300, "model": state, "optimizer": {"state": {}}}, path)
    ckpt = load_checkpoint(path)
    assert ckpt.model_config.preset_name() == "nano"
    assert ckpt.class_names is None and ckpt.metadata == {}
    model = build_model(ckpt.model_config)
    report = load_weights(model, ckpt.state_dict)
    assert report.dropped == ()
    assert sorted(report.initialized) == sorted(
        f"head.logvar_preds.{i}.{p}" for i in range(3) for p in ("weight", "bias")
    )
    loaded = model.state_dict()
    assert all(torch.equal(loaded[k], v) for k, v in state.items())


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    config = ModelConfig.preset("nano", num_classes=2, test_size=(320, 480))
    model = build_model(config)
    path = save_checkpoint(
        tmp_path / "sub" / "ours.pth",
        model.state_dict(),
        model_config=config,
        class_names=["person", "car"],
        metadata={"note": "test"},
    )
    ckpt = load_checkpoint(path)
    assert ckpt.model_config == config
    assert ckpt.class_names == ("person", "car")
    assert ckpt.metadata["note"] == "test"
    rebuilt = build_from_checkpoint(ckpt)
    for key, value in model.state_dict().items():
        assert torch.equal(rebuilt.state_dict()[key], value), key
    assert not list(tmp_path.joinpath("sub").glob("*.tmp"))  # atomic write left nothing


def test_bare_and_data_parallel_state_dicts(tmp_path: Path) -> None:
    state = _official_state_dict(ModelConfig.preset("nano"))
    torch.save(state, tmp_path / "bare.pth")
    torch.save({"model": {"module." + k: v for k, v in state.items()}}, tmp_path / "dp.pth")
    for name in ("bare.pth", "dp.pth"):
        ckpt = load_checkpoint(tmp_path / name)
        assert set(ckpt.state_dict) == set(state)


def test_class_count_change_drops_cls_preds(caplog: pytest.LogCaptureFixture) -> None:
    state = _official_state_dict(ModelConfig.preset("nano"))  # 80 classes
    model = build_model(ModelConfig.preset("nano", num_classes=1))
    with caplog.at_level(logging.WARNING, logger="probyolox.checkpoint"):
        report = load_weights(model, state)
    assert report.dropped == tuple(
        sorted(f"head.cls_preds.{i}.{p}" for i in range(3) for p in ("weight", "bias"))
    )
    assert "80 classes, the model 1" in caplog.text
    assert model.head.cls_preds[0].weight.shape == (1, 64, 1, 1)
    assert torch.equal(
        model.state_dict()["head.reg_preds.0.weight"], state["head.reg_preds.0.weight"]
    )


def test_build_from_checkpoint_with_other_class_count(tmp_path: Path) -> None:
    torch.save({"model": _official_state_dict(ModelConfig.preset("nano"))}, tmp_path / "n.pth")
    model = build_from_checkpoint(tmp_path / "n.pth", num_classes=3)
    assert model.head.num_classes == 3 and not model.training


def test_mismatched_architecture_names_the_keys() -> None:
    state = _official_state_dict(ModelConfig.preset("nano"))
    model = build_model(ModelConfig.preset("s"))
    pattern = r"shape mismatches: backbone\.backbone\.stem"
    with pytest.raises(CheckpointError, match=pattern) as info:
        load_weights(model, state)
    message = str(info.value)
    assert "looks like YOLOX-nano" in message
    assert "missing from the checkpoint" in message  # s has no depthwise keys


def test_unexpected_and_missing_keys_are_named() -> None:
    state = _official_state_dict(ModelConfig.preset("nano"))
    state["head.extra_preds.0.weight"] = torch.zeros(1)
    del state["head.obj_preds.1.bias"]
    model = build_model(ModelConfig.preset("nano"))
    with pytest.raises(CheckpointError) as info:
        load_weights(model, state)
    message = str(info.value)
    assert "missing from the checkpoint: head.obj_preds.1.bias" in message
    assert "not in the model: head.extra_preds.0.weight" in message


@pytest.mark.parametrize("name", ["nano", "tiny", "s"])
def test_infer_model_config_recognises_presets(name: str) -> None:
    config = infer_model_config(_official_state_dict(ModelConfig.preset(name, num_classes=5)))
    assert config.preset_name() == name and config.num_classes == 5


def test_infer_model_config_custom() -> None:
    state = _official_state_dict(ModelConfig(depth=0.67, width=0.125, num_classes=2))
    config = infer_model_config(state)
    assert config.preset_name() is None and config.width == 0.125 and config.depth == 2 / 3
    load_weights(build_model(config), state)


def test_not_a_checkpoint_errors(tmp_path: Path) -> None:
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(CheckpointError, match="is not a PyTorch checkpoint"):
        load_checkpoint(text)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pth")
    fake_onnx = tmp_path / "model.onnx"
    fake_onnx.write_bytes(b"\x08\x06\x12\x07pytorch")
    with pytest.raises(CheckpointError, match="probyolox convert-onnx"):
        load_checkpoint(fake_onnx)
    torch.save([torch.zeros(1)], tmp_path / "list.pth")
    with pytest.raises(CheckpointError, match="not a model checkpoint"):
        load_checkpoint(tmp_path / "list.pth")
    torch.save({"model": {"a": 3}}, tmp_path / "nontensor.pth")
    with pytest.raises(CheckpointError, match="'a' is a int, not a tensor"):
        load_checkpoint(tmp_path / "nontensor.pth")
    torch.save({"model": {"a.weight": torch.zeros(1)}}, tmp_path / "other.pth")
    with pytest.raises(CheckpointError, match="not a YOLOX state dict"):
        load_checkpoint(tmp_path / "other.pth")
    good = tmp_path / "good.pth"
    torch.save({"model": {"a": torch.zeros(10)}}, good)
    truncated = tmp_path / "truncated.pth"
    truncated.write_bytes(good.read_bytes()[:200])
    with pytest.raises(CheckpointError):
        load_checkpoint(truncated)


class _Payload:
    """Anything that is not a tensor or a plain container."""


def test_arbitrary_objects_are_refused_not_unpickled(tmp_path: Path) -> None:
    path = tmp_path / "evil.pth"
    torch.save({"model": {"x": torch.zeros(1)}, "extra": _Payload()}, path, pickle_protocol=2)
    with pytest.raises(CheckpointError, match=re.escape("weights_only=True")):
        load_checkpoint(path)
    legacy = tmp_path / "legacy.pth"
    torch.save({"obj": _Payload()}, legacy, _use_new_zipfile_serialization=False)
    with pytest.raises(CheckpointError, match="weights_only"):
        load_checkpoint(legacy)
    assert pickle  # the module exists; nothing above was unpickled with it


def test_torch_load_only_in_load_checkpoint() -> None:
    """Every torch.load call in the package is the weights-only one in checkpoint.py."""
    calls = []
    for path in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            func = getattr(node, "func", None)
            if (
                isinstance(node, ast.Call)
                and isinstance(func, ast.Attribute)
                and func.attr == "load"
            ):
                if isinstance(func.value, ast.Name) and func.value.id == "torch":
                    kwargs = {k.arg: getattr(k.value, "value", None) for k in node.keywords}
                    calls.append((path.name, kwargs.get("weights_only")))
    assert calls == [("checkpoint.py", True)]
