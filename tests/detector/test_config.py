from __future__ import annotations

import pytest

pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox import (
    COCO_CLASSES,
    ConfigError,
    ModelConfig,
    PostprocessConfig,
    config_from_mapping,
    resolve_classes,
)
from probyolox.config import parse_assignment
from probyolox.sources import SourceError, open_source, parse_frame_range


def test_presets() -> None:
    nano = ModelConfig.preset("nano")
    assert (nano.depth, nano.width, nano.depthwise, nano.test_size) == (
        0.33,
        0.25,
        True,
        (416, 416),
    )
    assert ModelConfig.preset("yolox_s").width == 0.5
    assert ModelConfig.preset("x").preset_name() == "x"
    with pytest.raises(ConfigError, match="unknown model size 'xl'"):
        ModelConfig.preset("xl")


def test_model_config_errors() -> None:
    with pytest.raises(ConfigError, match="depth and width must be > 0"):
        ModelConfig(depth=0, width=0.5)
    with pytest.raises(ConfigError, match="multiples of 32"):
        ModelConfig(depth=0.33, width=0.5, test_size=(400, 416))
    with pytest.raises(ConfigError, match="num_classes must be >= 1"):
        ModelConfig(depth=0.33, width=0.5, num_classes=0)
    with pytest.raises(ConfigError, match="act must be"):
        ModelConfig(depth=0.33, width=0.5, act="gelu")


def test_postprocess_defaults_follow_the_spec() -> None:
    config = PostprocessConfig()
    assert config.nms_iou_threshold == 0.7 and config.cluster_iou_threshold == 0.9
    assert config.fusion == "ifci" and config.covariance == "closed_form"


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"score_threshold": 1.5}, r"score_threshold must be a number in \[0, 1\]"),
        ({"nms_iou_threshold": "high"}, "nms_iou_threshold must be a number"),
        ({"fusion": "mean"}, "fusion must be 'ifci', 'bayesian' or 'none'"),
        ({"covariance": "jacobian"}, "covariance must be 'closed_form' or 'monte_carlo'"),
        ({"num_samples": 1}, "num_samples must be >= 2"),
        ({"seed": -1}, "seed must be a non-negative integer"),
        ({"classes": []}, "classes must be a non-empty list"),
        ({"fussion": "ifci"}, r"unknown PostprocessConfig keys: \['fussion'\]"),
    ],
)
def test_postprocess_config_errors(values: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        config_from_mapping(PostprocessConfig, values)


def test_classes_are_sorted_unique() -> None:
    assert config_from_mapping(PostprocessConfig, {"classes": [2, 0, 2]}).classes == (0, 2)


def test_parse_assignment() -> None:
    assert parse_assignment("seed=3") == ("seed", 3)
    assert parse_assignment("fusion=none") == ("fusion", "none")
    assert parse_assignment("classes=[0,1]") == ("classes", [0, 1])
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        parse_assignment("seed")


def test_resolve_classes() -> None:
    assert resolve_classes(["Person", "traffic_light", 2], COCO_CLASSES, 80) == (0, 2, 9)
    with pytest.raises(ConfigError, match="did you mean 'person'"):
        resolve_classes(["persons"], COCO_CLASSES, 80)
    with pytest.raises(ConfigError, match="out of range for a 80-class model"):
        resolve_classes(["80"], COCO_CLASSES, 80)
    with pytest.raises(ConfigError, match="records no class names"):
        resolve_classes(["person"], None, 1)


def test_frame_ranges() -> None:
    assert parse_frame_range("0:10") == (0, 10)
    assert parse_frame_range("5:") == (5, None)
    for bad, message in [
        ("5", "START:STOP"),
        ("a:b", "integers"),
        ("-1:3", ">= 0"),
        ("3:3", "greater than START"),
    ]:
        with pytest.raises(SourceError, match=message):
            parse_frame_range(bad)


def test_source_errors(tmp_path) -> None:
    with pytest.raises(SourceError, match="does not exist"):
        open_source(tmp_path / "missing.avi")
    with pytest.raises(SourceError, match="holds no images"):
        open_source(tmp_path)
    pytest.importorskip("cv2")
    (tmp_path / "clip.avi").write_bytes(b"not a video")
    with pytest.raises(SourceError, match="cannot open video"):
        open_source(tmp_path / "clip.avi")
