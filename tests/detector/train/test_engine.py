"""The trainer: the loss goes down, resume is exact, modes, schedule, EMA, class subsets."""

from __future__ import annotations

import itertools
import math

import pytest

torch = pytest.importorskip("torch", reason="probyolox needs torch")

from probyolox.checkpoint import load_checkpoint, save_checkpoint  # noqa: E402
from probyolox.errors import ConfigError  # noqa: E402
from probyolox.train import (  # noqa: E402
    AugmentConfig,
    LossConfig,
    ModelEMA,
    ProbYOLOXCriterion,
    TrainConfig,
    Trainer,
    build_optimizer,
    freeze_batchnorm,
    prepare_model,
    select_class_weights,
    set_trainable,
    yolox_warm_cos_lr,
)


def small_config(**overrides) -> TrainConfig:
    values = {
        "epochs": 2, "batch_size": 4, "warmup_epochs": 0.0, "no_aug_epochs": 0,
        "input_size": (64, 64), "basic_lr_per_img": 0.02 / 4, "log_interval": 1,
        "checkpoint_interval": 1,
    }  # fmt: skip
    values.update(overrides)
    return TrainConfig(**values)


def make_trainer(tiny, tmp_path, *, config=None, loss=None, augment=None, n=8):
    torch.set_num_threads(1)
    return Trainer(
        tiny.model(),
        tiny.config(),
        tiny.dataset(n),
        tmp_path,
        config=small_config() if config is None else config,
        loss=LossConfig(num_samples=16) if loss is None else loss,
        augment=AugmentConfig.none() if augment is None else augment,
        class_names=["box"],
    )


@pytest.mark.parametrize("mode", ["all", "variance"])
def test_steps_on_a_tiny_batch_reduce_the_loss(tiny, tmp_path, mode: str) -> None:
    steps = 50 if mode == "all" else 30
    trainer = make_trainer(
        tiny,
        tmp_path,
        config=small_config(trainable=mode, freeze_bn=mode != "all", ema=False,
                            basic_lr_per_img=(0.02 if mode == "all" else 3.0) / 4),
    )  # fmt: skip
    images, targets, indices = tiny.batch(trainer.training_set.dataset, range(4))

    def loss_now():
        with torch.no_grad():
            return trainer.compute_loss(images, targets, indices, iteration=0).terms

    before = loss_now()
    for _ in range(steps):
        result, _ = trainer.train_step(images, targets, indices)
        assert math.isfinite(float(result.total.detach()))
    after = loss_now()
    total_before = sum(before[k] for k in ("box", "regression", "obj", "cls"))
    total_after = sum(after[k] for k in ("box", "regression", "obj", "cls"))
    if mode == "all":
        assert total_after < 0.7 * total_before, (before, after)
    else:  # only the variance trains: its terms fall, objectness and classes stay put
        assert after["regression"] < 0.9 * before["regression"], (before, after)
        assert after["box"] < 0.9 * before["box"], (before, after)
        assert after["obj"] == pytest.approx(before["obj"], rel=1e-5)


def test_resume_is_exact(tiny, tmp_path) -> None:
    augment = AugmentConfig(flip_prob=0.5, hsv_prob=1.0)
    straight = make_trainer(tiny, tmp_path / "a", augment=augment)
    straight.fit()
    first = make_trainer(tiny, tmp_path / "b", augment=augment)
    first.fit(max_iterations=first.iters_per_epoch)  # stops after epoch 1, writes last.pt
    assert (tmp_path / "b" / "last.pt").is_file() and first.epoch == 1
    resumed = make_trainer(tiny, tmp_path / "b", augment=augment)
    result = resumed.fit(resume=True)
    assert resumed.iteration == straight.iteration == 4 and result.iterations == 4
    for key, value in straight.model.state_dict().items():
        assert torch.equal(value, resumed.model.state_dict()[key]), key
    for key, value in straight.ema.ema.state_dict().items():
        assert torch.equal(value, resumed.ema.ema.state_dict()[key]), key


def test_checkpoints_load_safely_and_hold_the_ema(tiny, tmp_path) -> None:
    trainer = make_trainer(tiny, tmp_path, config=small_config(epochs=1))
    result = trainer.fit()
    assert result.model_path == tmp_path / "model.pt"
    ckpt = load_checkpoint(result.model_path)  # torch.load(weights_only=True)
    assert ckpt.class_names == ("box",) and "train_state" not in ckpt.metadata
    assert ckpt.metadata["train"]["iteration"] == 2
    for key, value in trainer.ema.ema.state_dict().items():
        assert torch.equal(ckpt.state_dict[key], value)
    last = load_checkpoint(tmp_path / "last.pt")
    assert set(last.metadata["train_state"]) == {
        "model",
        "optimizer",
        "ema_updates",
        "epoch",
        "iteration",
    }
    lines = (tmp_path / "train_log.jsonl").read_text().splitlines()
    assert len(lines) == 2 and '"total"' in lines[0]
    from probyolox import Detector

    dets = Detector.from_checkpoint(result.model_path, device="cpu").detect(
        tiny.dataset(1).load(0).image
    )
    assert dets[0].covariances.shape[1:] == (4, 4)


def test_fine_tuning_modes(tiny) -> None:
    model = tiny.model()
    names = set_trainable(model, "variance")
    assert names and all(n.startswith("head.logvar_preds.") for n in names)
    names = set_trainable(model, "head")
    assert all(n.startswith("head.") for n in names) and any("cls_preds" in n for n in names)
    assert not any(p.requires_grad for p in model.backbone.parameters())
    model.train()
    freeze_batchnorm(model, all_bn=False)
    bns = [m for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert all(not m.training for m in model.backbone.modules() if m in bns)
    assert any(m.training for m in model.head.modules() if m in bns)
    freeze_batchnorm(model, all_bn=True)
    assert not any(m.training for m in bns)
    assert len(set_trainable(model, "all")) == len(list(model.parameters()))
    with pytest.raises(ConfigError, match="nothing to train"):
        set_trainable(model, "variance", variance=False)
    with pytest.raises(ConfigError, match="trainable must be"):
        set_trainable(model, "backbone")
    names = set_trainable(model, "neck")
    darknet = {f"backbone.backbone.{n}" for n, _ in model.backbone.backbone.named_parameters()}
    assert darknet and not darknet & set(names)
    assert set(names) == {n for n, _ in model.named_parameters()} - darknet
    assert any(n.startswith("backbone.") for n in names) and any("cls_preds" in n for n in names)
    names = set_trainable(model, "all", freeze_stem=True)
    stem = {
        f"backbone.backbone.stem.{n}" for n, _ in model.backbone.backbone.stem.named_parameters()
    }
    assert stem and set(names) == {n for n, _ in model.named_parameters()} - stem


def test_backbone_and_neck_learning_rate_scales(tiny) -> None:
    model = tiny.model()
    opt = build_optimizer(model, lr=0.01, momentum=0.9, weight_decay=5e-4, nesterov=True,
                          backbone_lr_scale=0.01, neck_lr_scale=0.1)  # fmt: skip
    scale_of = {id(p): g["lr_scale"] for g in opt.param_groups for p in g["params"]}
    for name, param in model.named_parameters():
        want = (0.01 if name.startswith("backbone.backbone.")
                else 0.1 if name.startswith("backbone.") else 1.0)  # fmt: skip
        assert scale_of[id(param)] == want, name
    # each (kind, scale) pair keeps YOLOX's decay rule
    for group in opt.param_groups:
        kinds = {p.ndim for p in group["params"]}
        if group["weight_decay"]:
            assert kinds - {1} and group["lr_scale"] in (0.01, 0.1, 1.0)


def test_gradient_clipping_bounds_the_step(tiny, tmp_path) -> None:
    """With momentum 0 and no decay, one SGD step moves the weights by lr * clipped grad."""
    def one_step(clip):
        config = small_config(ema=False, momentum=0.0, weight_decay=0.0, nesterov=False,
                              grad_clip_norm=clip)  # fmt: skip
        trainer = make_trainer(tiny, tmp_path / str(clip), config=config)
        images, targets, indices = tiny.batch(trainer.training_set.dataset, range(4))
        before = [p.detach().clone() for p in trainer.model.parameters()]
        trainer.train_step(images, targets, indices)
        lr = trainer.optimizer.param_groups[0]["lr"]
        moved = zip(trainer.model.parameters(), before, strict=True)
        return torch.sqrt(sum(((p.detach() - b) ** 2).sum() for p, b in moved)) / lr

    free = float(one_step(None))
    assert free > 1e-3
    clipped = float(one_step(free / 10))
    assert clipped == pytest.approx(free / 10, rel=1e-3)
    assert float(one_step(free * 10)) == pytest.approx(free, rel=1e-5)


def test_optimizer_groups_follow_yolox(tiny) -> None:
    model = tiny.model()
    opt = build_optimizer(model, lr=0.01, momentum=0.9, weight_decay=5e-4, nesterov=True)
    decays = [g["weight_decay"] for g in opt.param_groups]
    assert decays == [0.0, 5e-4, 0.0] and opt.defaults["nesterov"]
    bn_ids = {
        id(p)
        for m in model.modules()
        if isinstance(m, torch.nn.BatchNorm2d)
        for p in m.parameters()
    }
    assert {id(p) for p in opt.param_groups[0]["params"]} == {
        id(m.weight) for m in model.modules() if isinstance(m, torch.nn.BatchNorm2d)
    }
    assert not any(id(p) in bn_ids for p in opt.param_groups[1]["params"])
    assert all(p.ndim == 1 for p in opt.param_groups[2]["params"])
    assert sum(len(g["params"]) for g in opt.param_groups) == len(list(model.parameters()))
    scaled = build_optimizer(model, lr=0.01, momentum=0.9, weight_decay=5e-4, nesterov=True,
                             variance_lr_scale=10.0)  # fmt: skip
    assert [g["lr_scale"] for g in scaled.param_groups] == [1.0, 1.0, 1.0, 10.0, 10.0]
    var_ids = {id(p) for p in model.head.logvar_preds.parameters()}
    assert {id(p) for g in scaled.param_groups[3:] for p in g["params"]} == var_ids
    assert [g["weight_decay"] for g in scaled.param_groups[3:]] == [5e-4, 0.0]


def test_warm_cos_schedule() -> None:
    kw = {"lr": 0.01, "total_iters": 100, "warmup_iters": 10, "no_aug_iters": 10}
    assert yolox_warm_cos_lr(0, **kw) == 0.0
    assert yolox_warm_cos_lr(5, **kw) == pytest.approx(0.0025)  # 0.01 * (5/10)^2
    assert yolox_warm_cos_lr(10, **kw) == pytest.approx(0.01)
    assert yolox_warm_cos_lr(50, **kw) == pytest.approx(0.00525)  # halfway: (lr + min) / 2
    assert yolox_warm_cos_lr(90, **kw) == pytest.approx(0.0005)  # no-aug phase: min_lr
    lrs = [yolox_warm_cos_lr(i, **kw) for i in range(10, 90)]
    assert all(a >= b for a, b in itertools.pairwise(lrs))
    assert yolox_warm_cos_lr(3, lr=0.01, total_iters=4, warmup_iters=0, no_aug_iters=4) == 0.0005


def test_ema_follows_the_yolox_ramp() -> None:
    model = torch.nn.Linear(1, 1, bias=False)
    torch.nn.init.zeros_(model.weight)
    ema = ModelEMA(model, decay=0.9998, ramp=2000.0)
    with torch.no_grad():
        model.weight.fill_(1.0)
    ema.update(model)
    d = 0.9998 * (1 - math.exp(-1 / 2000))
    assert float(ema.ema.weight) == pytest.approx(1 - d)
    assert ema.updates == 1


def test_ema_scaled_to_the_run_averages_its_last_fraction(tiny, tmp_path) -> None:
    # YOLOX's constants on a 392-iteration run end at decay ~0.18 (the review's finding);
    # ema_horizon=0.1 gives a horizon of 10 % of the run whatever its length.
    cfg = TrainConfig(epochs=8, batch_size=8, warmup_epochs=1, no_aug_epochs=1)
    d_yolox, ramp_yolox = cfg.ema_schedule(392)
    assert d_yolox * (1 - math.exp(-392 / ramp_yolox)) < 0.2
    scaled = TrainConfig(epochs=8, batch_size=8, warmup_epochs=1, no_aug_epochs=1, ema_horizon=0.1)
    decay, ramp = scaled.ema_schedule(392)
    assert decay == pytest.approx(1 - 1 / 39.2)
    assert ramp == pytest.approx(0.4 * 39.2)
    final = decay * (1 - math.exp(-392 / ramp))
    assert final > 0.97
    trainer = make_trainer(tiny, tmp_path, config=small_config(ema_horizon=0.5), n=8)
    assert trainer.total_iters == 4
    assert trainer.ema.decay == pytest.approx(0.5)
    assert trainer.ema.ramp == pytest.approx(0.8)
    with pytest.raises(ConfigError, match="ema_horizon"):
        TrainConfig(ema_horizon=0.0)
    with pytest.raises(ConfigError, match="ema_horizon"):
        TrainConfig(ema_horizon=2.0)


def test_select_class_weights_keeps_the_class_scores(tiny) -> None:
    full = tiny.model(num_classes=3).eval()
    sub_state = select_class_weights(full.state_dict(), [1])
    sub = tiny.model(num_classes=1)
    sub.load_state_dict(sub_state)
    x = torch.rand((1, 3, *tiny.SIZE)) * 255
    with torch.no_grad():
        a, b = full(x), sub.eval()(x)
    torch.testing.assert_close(b.cls_logits, a.cls_logits[..., 1:2])
    torch.testing.assert_close(b.reg, a.reg)


def test_prepare_model_from_a_checkpoint(tiny, tmp_path) -> None:
    full = tiny.model(num_classes=3)
    path = save_checkpoint(tmp_path / "c.pt", full.state_dict(), model_config=tiny.config(3),
                           class_names=["cat", "person", "dog"])  # fmt: skip
    _, config, names, prov = prepare_model(path, classes=["person"])
    assert config.num_classes == 1 and names == ("person",) and prov["init_classes"] == [1]
    _, config, names, _ = prepare_model(path, num_classes=2, class_names=["a", "b"])
    assert config.num_classes == 2 and names == ("a", "b")
    with pytest.raises(ConfigError, match="give an initial checkpoint"):
        prepare_model(None)


def test_criterion_edge_cases(tiny) -> None:
    model = tiny.model()
    model.train()
    out = model(torch.rand((2, 3, *tiny.SIZE)) * 255)
    crit = ProbYOLOXCriterion(LossConfig(num_samples=8))
    empty = [torch.zeros((0, 5)), torch.zeros((0, 5))]
    result = crit(out, empty)
    assert result.terms["num_fg"] == 0 and result.terms["box"] == 0.0
    result.total.backward()
    assert torch.isfinite(model.head.obj_preds[0].weight.grad).all()
    with pytest.raises(ValueError, match="class ids outside"):
        crit(out, [torch.tensor([[3.0, 0, 0, 10, 10]]), torch.zeros((0, 5))])
    with pytest.raises(ValueError, match="got 1 target tensors"):
        crit(out, empty[:1])


@pytest.mark.parametrize("regression", ["energy_score", "nll", "l1"])
@pytest.mark.parametrize("box_loss", ["sample_iou", "iou"])
def test_every_loss_variant_runs(tiny, regression: str, box_loss: str) -> None:
    model = tiny.model()
    model.train()
    images, targets, _ = tiny.batch(tiny.dataset(2), range(2))
    crit = ProbYOLOXCriterion(LossConfig(regression=regression, box_loss=box_loss, num_samples=8))
    result = crit(model(images), targets)
    result.total.backward()
    assert math.isfinite(float(result.total.detach())) and result.terms["num_fg"] > 0
    var_grad = model.head.logvar_preds[0].bias.grad
    trains_variance = not (regression == "l1" and box_loss == "iou")
    assert (var_grad is not None and var_grad.abs().sum() > 0) == trains_variance


def test_config_errors() -> None:
    with pytest.raises(ConfigError, match="must not exceed epochs"):
        TrainConfig(epochs=3, warmup_epochs=2, no_aug_epochs=2)
    with pytest.raises(ConfigError, match="input_size must be"):
        TrainConfig(input_size=(100, 100))
    with pytest.raises(ConfigError, match="regression must be one of"):
        LossConfig(regression="l2")
    with pytest.raises(ConfigError, match="num_samples must be an integer >= 2"):
        LossConfig(num_samples=1)
    with pytest.raises(ConfigError, match="flip_prob must be a probability"):
        AugmentConfig(flip_prob=2)
    assert LossConfig.released().es_norm == "l1" and LossConfig.released().iou_power == 2
    assert TrainConfig(batch_size=64).learning_rate == pytest.approx(0.01)
    for bad in (0, -1.0, float("inf"), True, "1"):
        with pytest.raises(ConfigError, match="grad_clip_norm"):
            TrainConfig(grad_clip_norm=bad)
    with pytest.raises(ConfigError, match="backbone_lr_scale"):
        TrainConfig(backbone_lr_scale=0)
    with pytest.raises(ConfigError, match="neck_lr_scale"):
        TrainConfig(neck_lr_scale=-1)
    with pytest.raises(ConfigError, match="trainable"):
        TrainConfig(trainable="backbone")
    assert TrainConfig(trainable="neck", grad_clip_norm=10).grad_clip_norm == 10
