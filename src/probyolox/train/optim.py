"""YOLOX's optimiser, learning-rate schedule and weight EMA.

Follows Megvii-BaseDetection/YOLOX (Apache-2.0, (c) 2021 Megvii Inc.):
``yolox/exp/yolox_base.py`` (``get_optimizer``: SGD with three parameter groups),
``yolox/utils/lr_scheduler.py`` (``yolox_warm_cos_lr``) and ``yolox/utils/ema.py``
(``ModelEMA``). Our changes: parameters that do not train are left out of the groups; the
schedule is a pure function of the iteration; the EMA keeps its update count in its
state dict (exact resume).
"""

from __future__ import annotations

import copy
import math
from typing import Any

import torch
from torch import nn

__all__ = ["ModelEMA", "build_optimizer", "yolox_warm_cos_lr"]


def build_optimizer(
    model: nn.Module,
    *,
    lr: float,
    momentum: float,
    weight_decay: float,
    nesterov: bool,
    variance_lr_scale: float = 1.0,
    backbone_lr_scale: float = 1.0,
    neck_lr_scale: float = 1.0,
) -> torch.optim.SGD:
    """SGD over the trainable parameters in YOLOX's groups.

    Batch-norm weights and all biases get no weight decay; every other weight (the
    convolutions) gets `weight_decay`. Each group carries an ``lr_scale`` (the trainer sets
    ``lr = schedule * lr_scale``): 1, except for the log-variance branch
    (``head.logvar_preds``) when `variance_lr_scale` is not 1, which then gets two groups
    of its own (weights with decay, biases without). `backbone_lr_scale` does the same for
    the CSPDarknet (``backbone.backbone.*``) and `neck_lr_scale` for the PAFPN neck (the
    rest of ``backbone.*``).
    """
    groups: dict[tuple[str, float], list[nn.Parameter]] = {}
    seen: set[int] = set()
    for module_name, module in model.named_modules():
        for name, param in module.named_parameters(recurse=False):
            if not param.requires_grad or id(param) in seen:
                continue
            seen.add(id(param))
            prefix = f"{module_name}."
            if prefix.startswith("head.logvar_preds."):
                scale = variance_lr_scale
            elif prefix.startswith("backbone.backbone."):
                scale = backbone_lr_scale
            elif prefix.startswith("backbone."):
                scale = neck_lr_scale
            else:
                scale = 1.0
            if name == "bias":
                kind = "bias"
            elif isinstance(module, nn.modules.batchnorm._BatchNorm):
                kind = "bn"
            else:
                kind = "decay"
            groups.setdefault((kind, scale), []).append(param)
    order = {"bn": 0, "decay": 1, "bias": 2}
    param_groups: list[dict[str, Any]] = [
        {
            "params": params,
            "weight_decay": weight_decay if kind == "decay" else 0.0,
            "lr_scale": scale,
        }
        for (kind, scale), params in sorted(
            groups.items(), key=lambda kv: (kv[0][1] != 1.0, order[kv[0][0]])
        )
    ]
    if not param_groups:
        raise ValueError("the model has no trainable parameters")
    return torch.optim.SGD(param_groups, lr=lr, momentum=momentum, nesterov=nesterov)


def yolox_warm_cos_lr(
    iteration: int,
    *,
    lr: float,
    total_iters: int,
    warmup_iters: int,
    no_aug_iters: int,
    warmup_lr: float = 0.0,
    min_lr_ratio: float = 0.05,
) -> float:
    """YOLOX's ``yoloxwarmcos`` schedule at `iteration` (0-based).

    * warm-up (``iteration <= warmup_iters``): ``(lr - warmup_lr) (i / warmup_iters)^2 +
      warmup_lr``;
    * the last `no_aug_iters`: ``min_lr = lr * min_lr_ratio``;
    * between: cosine from `lr` to ``min_lr``.

    Examples
    --------
    >>> [round(yolox_warm_cos_lr(i, lr=0.01, total_iters=100, warmup_iters=10,
    ...                          no_aug_iters=10), 5) for i in (0, 5, 10, 50, 95)]
    [0.0, 0.0025, 0.01, 0.00525, 0.0005]
    """
    min_lr = lr * min_lr_ratio
    if warmup_iters > 0 and iteration <= warmup_iters:
        return (lr - warmup_lr) * (iteration / warmup_iters) ** 2 + warmup_lr
    if iteration >= total_iters - no_aug_iters:
        return min_lr
    span = total_iters - warmup_iters - no_aug_iters
    if span <= 0:
        return min_lr
    return min_lr + 0.5 * (lr - min_lr) * (
        1.0 + math.cos(math.pi * (iteration - warmup_iters) / span)
    )


class ModelEMA:
    """Exponential moving average of a model's weights and buffers (YOLOX ``ModelEMA``).

    After each optimiser step, ``v <- d v + (1 - d) w`` for every floating-point entry of
    the state dict, with ``d = decay * (1 - exp(-updates / ramp))`` (the ramp lets the
    average follow the weights closely at first). Integer buffers are copied.

    Parameters
    ----------
    model : nn.Module
        The model (unwrapped from DDP); the average starts from its weights.
    decay : float
        Asymptotic decay (YOLOX 0.9998).
    ramp : float
        Ramp length in updates (YOLOX 2000).
    updates : int
        Updates already done (when resuming).
    """

    def __init__(
        self, model: nn.Module, *, decay: float = 0.9998, ramp: float = 2000.0, updates: int = 0
    ) -> None:
        self.ema = copy.deepcopy(model).eval()
        for p in self.ema.parameters():
            p.requires_grad_(False)
        self.decay = decay
        self.ramp = ramp
        self.updates = updates

    def current_decay(self) -> float:
        """The decay ``d`` that the next update will use."""
        return self.decay * (1.0 - math.exp(-(self.updates + 1) / self.ramp))

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        """Fold the current weights of `model` into the average."""
        d = self.current_decay()
        self.updates += 1
        current = model.state_dict()
        for key, value in self.ema.state_dict().items():
            if value.dtype.is_floating_point:
                value.mul_(d).add_(current[key].detach(), alpha=1.0 - d)
            else:
                value.copy_(current[key])
