"""Frozen configurations of Prob-YOLOX training: loss, augmentation, schedule.

Every default says where it comes from (STYLE rule 11): YOLOX means
Megvii-BaseDetection/YOLOX ``yolox/exp/yolox_base.py`` (``Exp``) and
``yolox/models/yolo_head.py`` (Apache-2.0); "paper" means UncertaintyTrack (Lee & Waslander
2024) and SPEC section 8. The command line builds the same objects through
:func:`probyolox.config.config_from_mapping`, which rejects unknown keys.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from ..errors import ConfigError

__all__ = [
    "AugmentConfig",
    "LossConfig",
    "RegressionLoss",
    "TrainConfig",
    "Trainable",
]

#: YOLOX's EMA ramp over its horizon: 2000 updates against ``1 / (1 - 0.9998) = 5000``.
_EMA_RAMP_PER_HORIZON = 0.4

#: Loss on the box deltas: Energy Score (paper), Gaussian NLL (ablation), or YOLOX's L1.
RegressionLoss = Literal["energy_score", "nll", "l1"]
BoxLoss = Literal["sample_iou", "iou"]
#: Fine-tuning mode: only the log-variance branch, the whole head, or everything.
Trainable = Literal["variance", "head", "neck", "all"]


def _check_positive(obj: Any, *names: str, allow_zero: bool = False) -> None:
    for name in names:
        value = getattr(obj, name)
        ok = (
            isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        )
        if not ok or value < 0 or (value == 0 and not allow_zero):
            relation = ">= 0" if allow_zero else "> 0"
            raise ConfigError(f"{name} must be a finite number {relation}, got {value!r}")


def _check_int(obj: Any, name: str, minimum: int) -> None:
    value = getattr(obj, name)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _check_choice(obj: Any, name: str, choices: tuple[str, ...]) -> None:
    value = getattr(obj, name)
    if value not in choices:
        raise ConfigError(f"{name} must be one of {list(choices)}, got {value!r}")


def _to_dict(obj: Any) -> dict[str, Any]:
    return {
        f.name: list(v) if isinstance(v, tuple) else v
        for f in dataclasses.fields(obj)
        for v in [getattr(obj, f.name)]
    }


@dataclass(frozen=True, kw_only=True)
class LossConfig:
    """The Prob-YOLOX criterion: SimOTA assignment and the weighted loss terms.

    Parameters
    ----------
    regression : {"energy_score", "nll", "l1"}
        Loss on the deltas of the positives. ``"energy_score"`` (paper, SPEC section 8,
        replaces YOLOX's L1 loss) on `num_samples` reparameterised delta samples;
        ``"nll"``: Gaussian negative log-likelihood (ablation); ``"l1"``: YOLOX's L1 loss on
        the mean deltas (trains no variance).
    es_norm : {"l2", "l1"}
        Distance of the Energy Score: Euclidean (paper) or L1 (released code).
    box_loss : {"sample_iou", "iou"}
        ``"sample_iou"``: the energy score with distance ``1 - IoU**iou_power`` of decoded
        samples (paper, replaces the IoU loss); ``"iou"``: YOLOX's ``1 - IoU**2`` on the
        mean box (``IOUloss(loss_type="iou")``).
    iou_power : int
        ``p`` of Sample-IoU: 1 (paper) or 2 (released code, as YOLOX's IoU loss).
    box_weight : float
        Weight of the box (IoU / Sample-IoU) term; YOLOX ``reg_weight = 5.0``, released
        Prob-YOLOX 5.
    regression_weight, obj_weight, cls_weight : float
        Weights of the other terms (YOLOX: 1).
    num_samples : int
        Monte-Carlo samples M per positive for the Energy Score and Sample-IoU (1000, as
        Harakeh & Waslander).
    center_radius : float
        SimOTA centre prior: an anchor is a candidate when its centre lies inside a gt box
        or within ``center_radius * stride`` of the gt centre (YOLOX 2.5).
    candidate_topk : int
        Dynamic k is the sum of the top ``candidate_topk`` IoUs of a gt (YOLOX 10).
    iou_cost_weight : float
        Weight of ``-log(IoU)`` in the SimOTA cost (YOLOX 3.0).
    outside_cost : float
        Cost added to candidates outside the box-and-centre intersection (YOLOX 1e5).
    """

    regression: RegressionLoss = "energy_score"
    es_norm: Literal["l2", "l1"] = "l2"
    box_loss: BoxLoss = "sample_iou"
    iou_power: int = 1
    box_weight: float = 5.0
    regression_weight: float = 1.0
    obj_weight: float = 1.0
    cls_weight: float = 1.0
    num_samples: int = 1000
    center_radius: float = 2.5
    candidate_topk: int = 10
    iou_cost_weight: float = 3.0
    outside_cost: float = 1e5

    def __post_init__(self) -> None:
        _check_choice(self, "regression", ("energy_score", "nll", "l1"))
        _check_choice(self, "es_norm", ("l2", "l1"))
        _check_choice(self, "box_loss", ("sample_iou", "iou"))
        _check_int(self, "iou_power", 1)
        _check_int(self, "num_samples", 2)
        _check_int(self, "candidate_topk", 1)
        _check_positive(
            self, "box_weight", "regression_weight", "obj_weight", "cls_weight", allow_zero=True
        )
        _check_positive(self, "center_radius", "iou_cost_weight", "outside_cost")

    @classmethod
    def released(cls, **overrides: Any) -> LossConfig:
        """The released code's forms: L1 Energy Score and ``1 - IoU**2`` Sample-IoU."""
        return cls(**{"es_norm": "l1", "iou_power": 2, **overrides})

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for checkpoints and logs."""
        return _to_dict(self)


@dataclass(frozen=True, kw_only=True)
class AugmentConfig:
    """Training-time augmentation (YOLOX ``TrainTransform`` and ``MosaicDetection``).

    Parameters
    ----------
    hsv_gains : (float, float, float)
        Hue, saturation, value gains of the colour jitter (YOLOX ``augment_hsv``:
        5, 30, 30; each channel is jittered with probability 1/2 by up to its gain, in
        OpenCV's HSV units).
    hsv_prob : float
        Probability of applying the colour jitter (YOLOX ``hsv_prob = 1.0``).
    flip_prob : float
        Probability of a horizontal flip (YOLOX ``flip_prob = 0.5``).
    mosaic_prob : float
        Probability of a 4-image mosaic followed by a random affine (YOLOX 1.0 for training
        from scratch; 0 here, the fine-tuning default).
    mosaic_scale : (float, float)
        Scale range of the mosaic's random affine (YOLOX ``mosaic_scale = (0.1, 2)``).
    degrees, translate, shear : float
        Rotation (degrees), translation (fraction of the input) and shear (degrees) of
        that affine (YOLOX 10, 0.1, 2.0).
    min_box_side : float
        After augmentation, boxes whose shorter side is not above this (input pixels) are
        dropped (YOLOX ``TrainTransform``: 1).
    """

    hsv_gains: tuple[float, float, float] = (5.0, 30.0, 30.0)
    hsv_prob: float = 1.0
    flip_prob: float = 0.5
    mosaic_prob: float = 0.0
    mosaic_scale: tuple[float, float] = (0.1, 2.0)
    degrees: float = 10.0
    translate: float = 0.1
    shear: float = 2.0
    min_box_side: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "hsv_gains", tuple(float(v) for v in self.hsv_gains))
        object.__setattr__(self, "mosaic_scale", tuple(float(v) for v in self.mosaic_scale))
        if len(self.hsv_gains) != 3 or any(v < 0 for v in self.hsv_gains):
            raise ConfigError(f"hsv_gains must be three numbers >= 0, got {self.hsv_gains}")
        for name in ("hsv_prob", "flip_prob", "mosaic_prob"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not 0 <= value <= 1
            ):
                raise ConfigError(f"{name} must be a probability in [0, 1], got {value!r}")
        lo, hi = self.mosaic_scale if len(self.mosaic_scale) == 2 else (0.0, -1.0)
        if not 0 < lo <= hi:
            raise ConfigError(
                f"mosaic_scale must be (low, high) with 0 < low <= high, got {self.mosaic_scale}"
            )
        _check_positive(self, "degrees", "translate", "shear", "min_box_side", allow_zero=True)

    @classmethod
    def none(cls) -> AugmentConfig:
        """No augmentation at all (letterbox only), e.g. for YOLOX's last no-aug epochs."""
        return cls(hsv_prob=0.0, flip_prob=0.0, mosaic_prob=0.0)

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for checkpoints and logs."""
        return _to_dict(self)


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """Optimiser, schedule, EMA and bookkeeping (YOLOX ``Exp`` / ``Trainer``).

    Parameters
    ----------
    epochs : int
        Training epochs (YOLOX ``max_epoch = 300`` from scratch).
    batch_size : int
        Images per iteration summed over all processes (YOLOX ``-b``); each of W processes
        takes ``batch_size / W``.
    basic_lr_per_img : float
        Learning rate per image: ``lr = basic_lr_per_img * batch_size`` (YOLOX 0.01 / 64).
    warmup_epochs : float
        Quadratic warm-up length (YOLOX 5).
    warmup_lr : float
        Learning rate at iteration 0 (YOLOX ``warmup_lr = 0``).
    min_lr_ratio : float
        Final learning rate as a fraction of ``lr`` (YOLOX 0.05).
    no_aug_epochs : int
        The last epochs run at the minimum learning rate without augmentation (YOLOX 15;
        there it also switches mosaic off and the L1 loss on).
    momentum, nesterov, weight_decay : float, bool, float
        SGD settings (YOLOX 0.9, True, 5e-4; no decay on biases and batch-norm weights).
    ema : bool
        Keep an exponential moving average of the weights (YOLOX ``ema = True``); it is what
        the checkpoints' ``model`` entry holds.
    ema_decay, ema_ramp : float
        EMA decay ``ema_decay * (1 - exp(-updates / ema_ramp))`` (YOLOX ``ModelEMA``:
        0.9998 and 2000). Used as given when `ema_horizon` is None.
    ema_horizon : float, optional
        Scale the EMA to the run instead: its averaging horizon ``1 / (1 - decay)`` becomes
        this fraction of the planned iterations, ``decay = 1 - 1 / (ema_horizon * T)``, and
        the ramp keeps YOLOX's ramp-to-horizon ratio, ``ramp = 0.4 * ema_horizon * T``
        (2000 / 5000). YOLOX's constants are sized for ~500k iterations; on a fine-tune of a
        few hundred the ramp alone keeps the decay near 0.2, so the "EMA" is the last
        weights, and a 0.9998 decay with a short ramp would freeze the average early. None
        (default) keeps `ema_decay` and `ema_ramp`.
    variance_lr_scale : float
        Learning-rate multiplier of the log-variance branch (``head.logvar_preds``), which
        starts from zero weights while everything else is pretrained (1: no difference).
    backbone_lr_scale, neck_lr_scale : float
        Learning-rate multipliers of the CSPDarknet backbone (``backbone.backbone.*``) and
        of the PAFPN neck (the rest of ``backbone.*``); 1: no difference. A checkpoint
        converted from ONNX has its batch norms folded into the convolutions, so nothing
        normalises the activations of a layer whose weights move: the folded stem sees the
        raw 0-255 input, and the backbone diverges at the head's learning rate
        (``docs/training.md``, "Fine-tuning more of the network").
    freeze_stem : bool
        With ``trainable="all"``: keep the Focus stem frozen. It is the one convolution fed
        the raw 0-255 pixels; on the converted COCO nano its gradient is about 4000 times
        its weight norm against medians of 0.04-0.2 for the other parts (``docs/training.md``), so
        any learning rate that moves the rest of the network wrecks it.
    grad_clip_norm : float, optional
        Clip the global gradient norm of the trainable parameters to this value before each
        step (``torch.nn.utils.clip_grad_norm_``; YOLOX does not clip). None: no clipping.
    trainable : {"variance", "head", "neck", "all"}
        Fine-tuning mode: only the log-variance branch, the whole head, the PAFPN neck and
        the head (CSPDarknet frozen), or everything.
    freeze_bn : bool
        Keep every batch norm in eval mode (running statistics fixed; affine parameters
        still train where the mode allows). Needed for checkpoints converted from ONNX,
        whose batch norms are folded into the convolutions (``docs/probyolox.md``); set it to
        False to train batch norms from scratch.
    input_size : (int, int)
        Network input ``(height, width)``, multiples of 32 (YOLOX 640; nano 416).
    seed : int
        Seeds the sampler, the augmentation and the loss samples; every random draw is a
        function of ``(seed, epoch or iteration, image index)``, so results do not depend
        on the number of processes or data-loader workers.
    log_interval : int
        Iterations between loss-log records (YOLOX ``print_interval = 10``).
    checkpoint_interval : int
        Epochs between numbered checkpoints (``last.pt`` is written every epoch).
    num_workers : int
        Data-loader worker processes per training process.
    amp : bool
        Mixed precision (CUDA only; losses are computed in float32).
    """

    epochs: int = 300
    batch_size: int = 64
    basic_lr_per_img: float = 0.01 / 64.0
    warmup_epochs: float = 5.0
    warmup_lr: float = 0.0
    min_lr_ratio: float = 0.05
    no_aug_epochs: int = 15
    momentum: float = 0.9
    nesterov: bool = True
    weight_decay: float = 5e-4
    ema: bool = True
    ema_decay: float = 0.9998
    ema_ramp: float = 2000.0
    ema_horizon: float | None = None
    variance_lr_scale: float = 1.0
    backbone_lr_scale: float = 1.0
    neck_lr_scale: float = 1.0
    grad_clip_norm: float | None = None
    freeze_stem: bool = False
    trainable: Trainable = "all"
    freeze_bn: bool = True
    input_size: tuple[int, int] = (416, 416)
    seed: int = 0
    log_interval: int = 10
    checkpoint_interval: int = 10
    num_workers: int = 0
    amp: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "input_size", tuple(int(v) for v in self.input_size))
        _check_int(self, "epochs", 1)
        _check_int(self, "batch_size", 1)
        _check_int(self, "no_aug_epochs", 0)
        _check_int(self, "seed", 0)
        _check_int(self, "log_interval", 1)
        _check_int(self, "checkpoint_interval", 1)
        _check_int(self, "num_workers", 0)
        _check_positive(
            self,
            "basic_lr_per_img",
            "ema_ramp",
            "variance_lr_scale",
            "backbone_lr_scale",
            "neck_lr_scale",
        )
        if self.grad_clip_norm is not None and not (
            isinstance(self.grad_clip_norm, (int, float))
            and not isinstance(self.grad_clip_norm, bool)
            and math.isfinite(self.grad_clip_norm)
            and self.grad_clip_norm > 0
        ):
            raise ConfigError(
                f"grad_clip_norm must be a positive number or None, got {self.grad_clip_norm!r}"
            )
        _check_positive(
            self,
            "warmup_epochs",
            "warmup_lr",
            "min_lr_ratio",
            "momentum",
            "weight_decay",
            allow_zero=True,
        )
        if self.ema_horizon is not None and not (
            isinstance(self.ema_horizon, (int, float))
            and not isinstance(self.ema_horizon, bool)
            and 0 < self.ema_horizon <= 1
        ):
            raise ConfigError(
                f"ema_horizon must be a fraction of the run in (0, 1] or None, got "
                f"{self.ema_horizon!r}"
            )
        if not 0 <= self.ema_decay < 1:
            raise ConfigError(f"ema_decay must lie in [0, 1), got {self.ema_decay!r}")
        if self.min_lr_ratio > 1:
            raise ConfigError(f"min_lr_ratio must be <= 1, got {self.min_lr_ratio}")
        if self.warmup_epochs + self.no_aug_epochs > self.epochs:
            raise ConfigError(
                f"warmup_epochs ({self.warmup_epochs}) + no_aug_epochs ({self.no_aug_epochs}) "
                f"must not exceed epochs ({self.epochs})"
            )
        _check_choice(self, "trainable", ("variance", "head", "neck", "all"))
        if len(self.input_size) != 2 or any(v <= 0 or v % 32 for v in self.input_size):
            raise ConfigError(
                f"input_size must be (height, width), positive multiples of 32, got "
                f"{self.input_size}"
            )

    def ema_schedule(self, total_iters: int) -> tuple[float, float]:
        """``(decay, ramp)`` of the EMA for a run of `total_iters` iterations.

        With `ema_horizon` set: ``decay = 1 - 1 / max(H, 1)`` and ``ramp = 0.4 H`` for
        ``H = ema_horizon * total_iters`` (at least 1 update); otherwise ``(ema_decay,
        ema_ramp)``.

        Examples
        --------
        >>> TrainConfig(ema_horizon=0.1).ema_schedule(400)
        (0.975, 16.0)
        >>> TrainConfig().ema_schedule(400)
        (0.9998, 2000.0)
        """
        if self.ema_horizon is None:
            return self.ema_decay, self.ema_ramp
        horizon = max(float(self.ema_horizon) * total_iters, 1.0)
        return 1.0 - 1.0 / horizon, _EMA_RAMP_PER_HORIZON * horizon

    @property
    def learning_rate(self) -> float:
        """Peak learning rate ``basic_lr_per_img * batch_size``."""
        return self.basic_lr_per_img * self.batch_size

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping for checkpoints and logs."""
        return _to_dict(self)
