from __future__ import annotations

import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox import MODEL_PRESETS, ModelConfig, build_model  # noqa: E402
from probyolox.models.head import LOGVAR_CLAMP  # noqa: E402

# Parameter counts of the official models (YOLOX README, "Params (M)"); the log-variance
# branch is ours and not counted.
OFFICIAL_PARAMS_M = {"nano": 0.91, "tiny": 5.06, "s": 9.0, "m": 25.3, "l": 54.2, "x": 99.1}


def _official_params(model: torch.nn.Module) -> int:
    return sum(p.numel() for n, p in model.named_parameters() if "logvar_preds" not in n)


@pytest.mark.parametrize("name", sorted(MODEL_PRESETS))
def test_head_output_shapes_and_parameter_counts_for_every_size(name: str) -> None:
    model = build_model(ModelConfig.preset(name)).eval()
    digits = 2 if name in ("nano", "tiny") else 1
    assert round(_official_params(model) / 1e6, digits) == pytest.approx(OFFICIAL_PARAMS_M[name])
    with torch.no_grad():
        out = model(torch.zeros(2, 3, 64, 96))
    # strides 8, 16, 32 on 64x96: 8*12 + 4*6 + 2*3 = 126 anchor points
    a = 126
    assert out.reg.shape == (2, a, 4)
    assert out.logvar.shape == (2, a, 4)
    assert out.obj_logits.shape == (2, a)
    assert out.cls_logits.shape == (2, a, 80)
    assert out.grids.shape == (a, 2)
    assert out.strides.shape == (a,)
    assert out.official().shape == (2, a, 5 + 80)
    assert out.strides[:96].eq(8).all() and out.strides[-6:].eq(32).all()
    # row-major, (gx, gy): the 13th anchor of level 0 is the first cell of row 1
    assert out.grids[12].tolist() == [0.0, 1.0]


def test_custom_depth_and_width() -> None:
    config = ModelConfig(depth=0.1, width=0.125, depthwise=True, num_classes=3)
    model = build_model(config).eval()
    with torch.no_grad():
        out = model(torch.zeros(1, 3, 32, 32))
    assert out.reg.shape == (1, 16 + 4 + 1, 4)
    assert out.cls_logits.shape == (1, 21, 3)
    assert len(model.backbone.C3_p4.m) == 0  # round(3 * 0.1) == 0 neck bottlenecks


def test_official_key_names_and_batch_norm_settings() -> None:
    model = build_model(ModelConfig.preset("nano"))
    keys = set(model.state_dict())
    for key in [
        "backbone.backbone.stem.conv.conv.weight",
        "backbone.backbone.dark2.0.dconv.bn.running_var",
        "backbone.backbone.dark2.1.m.0.conv2.pconv.conv.weight",
        "backbone.backbone.dark5.1.conv2.bn.num_batches_tracked",
        "backbone.lateral_conv0.conv.weight",
        "backbone.C3_n4.conv3.bn.bias",
        "backbone.bu_conv1.dconv.conv.weight",
        "head.stems.2.conv.weight",
        "head.cls_convs.0.1.pconv.bn.weight",
        "head.reg_preds.1.bias",
        "head.obj_preds.2.weight",
        "head.cls_preds.0.weight",
    ]:
        assert key in keys, key
    assert sorted(k for k in keys if "logvar" in k) == [
        f"head.logvar_preds.{i}.{p}" for i in range(3) for p in ("bias", "weight")
    ]
    norms = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert norms and all(m.eps == 1e-3 and m.momentum == 0.03 for m in norms)


def test_logvar_is_clamped_and_starts_constant() -> None:
    model = build_model(ModelConfig.preset("nano", num_classes=2)).eval()
    with torch.no_grad():
        out = model(torch.rand(1, 3, 64, 64) * 255)
        assert torch.allclose(out.logvar, torch.tensor(model.head.logvar_preds[0].bias[0].item()))
        for conv in model.head.logvar_preds:
            conv.bias.fill_(100.0)
        assert model(torch.zeros(1, 3, 64, 64)).logvar.max().item() == pytest.approx(LOGVAR_CLAMP)
        for conv in model.head.logvar_preds:
            conv.bias.fill_(-100.0)
        assert model(torch.zeros(1, 3, 64, 64)).logvar.min().item() == pytest.approx(-LOGVAR_CLAMP)


def test_fuse_keeps_the_outputs() -> None:
    torch.manual_seed(0)
    model = build_model(ModelConfig.preset("nano", num_classes=3)).eval()
    for m in model.modules():  # non-trivial batch-norm statistics
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.5, 0.5)
            m.running_var.uniform_(0.5, 2.0)
            m.weight.data.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.5, 0.5)
    x = torch.rand(1, 3, 64, 64) * 255
    with torch.no_grad():
        before = model(x).official()
        after = model.fuse()(x).official()
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
    torch.testing.assert_close(after, before, atol=1e-4, rtol=1e-4)


def test_input_shape_errors() -> None:
    model = build_model(ModelConfig.preset("nano"))
    with pytest.raises(ValueError, match="multiples of 32"):
        model(torch.zeros(1, 3, 40, 64))
    with pytest.raises(ValueError, match=r"shape \(B, 3, H, W\)"):
        model(torch.zeros(3, 64, 64))
