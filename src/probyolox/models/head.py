"""Decoupled YOLOX head with the probabilistic (log-variance) branch of Prob-YOLOX.

The official part follows Megvii-BaseDetection/YOLOX, ``yolox/models/yolo_head.py``
(class ``YOLOXHead``, Apache-2.0, (c) 2021 Megvii Inc.): attribute names ``stems``,
``cls_convs``, ``reg_convs``, ``cls_preds``, ``reg_preds``, ``obj_preds``, the order of
operations and the prior-probability bias initialisation. Our changes:

* ``logvar_preds`` (new): per level a 1x1 conv on the regression features predicting the
  log-variance of the four deltas ``(dx, dy, dw, dh)``, clamped to
  ``[-LOGVAR_CLAMP, LOGVAR_CLAMP]`` (UncertaintyTrack, Lee & Waslander 2024). It is a separate
  module list, so the official output channels (``reg_preds``: 4, ``obj_preds``: 1,
  ``cls_preds``: C) and their checkpoint keys are untouched.
* ``forward`` returns the raw per-anchor outputs (:class:`HeadOutput`) in train and eval
  mode alike; decoding and losses live elsewhere (``probyolox.boxdist``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch
from torch import Tensor, nn

from .blocks import BN_EPS, BN_MOMENTUM, Activation, BaseConv, DWConv, NormKwargs

__all__ = [
    "DEFAULT_LOGVAR_INIT",
    "LOGVAR_CLAMP",
    "PRIOR_PROB",
    "HeadOutput",
    "YOLOXHead",
    "anchor_points",
]

#: Bound of the predicted log-variances (SPEC section 8): variances lie in [1e-4, 1e4].
LOGVAR_CLAMP = 9.21
#: Initial log-variance of an untrained ``logvar_preds`` (weights 0): ``log(0.1**2)``, a
#: standard deviation of 0.1 grid cells for the centre and 10 % for width and height.
DEFAULT_LOGVAR_INIT = 2.0 * math.log(0.1)
#: Prior foreground probability of the official bias initialisation.
PRIOR_PROB = 1e-2


class HeadOutput(NamedTuple):
    """Raw head outputs over all anchor points, flattened level by level, row-major.

    Attributes
    ----------
    reg : Tensor[B, A, 4]
        Deltas ``(dx, dy, dw, dh)`` in grid units (not decoded).
    logvar : Tensor[B, A, 4]
        Log-variances of the deltas, clamped to ``[-LOGVAR_CLAMP, LOGVAR_CLAMP]``.
    obj_logits : Tensor[B, A]
        Objectness logits.
    cls_logits : Tensor[B, A, C]
        Class logits.
    grids : Tensor[A, 2]
        Grid-cell indices ``(gx, gy)`` of each anchor point (float, same dtype as `reg`).
    strides : Tensor[A]
        Stride in input pixels of each anchor point.
    """

    reg: Tensor
    logvar: Tensor
    obj_logits: Tensor
    cls_logits: Tensor
    grids: Tensor
    strides: Tensor

    def official(self) -> Tensor:
        """Return the official non-decoded inference output ``(B, A, 5 + C)``.

        ``[dx, dy, dw, dh, sigmoid(obj), sigmoid(cls_0), ...]``: what
        ``YOLOXHead.forward`` returns with ``decode_in_inference=False`` (and what the
        ONNX export holds).
        """
        return torch.cat(
            [self.reg, self.obj_logits.sigmoid().unsqueeze(-1), self.cls_logits.sigmoid()], dim=-1
        )


def anchor_points(
    sizes: list[tuple[int, int]],
    strides: tuple[int, ...],
    *,
    dtype: torch.dtype,
    device: torch.device,
) -> tuple[Tensor, Tensor]:
    """Grid cells and strides of every anchor point, level by level, row-major.

    Parameters
    ----------
    sizes : list of (int, int)
        Feature-map ``(height, width)`` per level.
    strides : tuple of int
        Stride in pixels per level.

    Returns
    -------
    grids : Tensor[A, 2]
        ``(gx, gy)`` per anchor.
    strides : Tensor[A]
        Stride per anchor.
    """
    grids, strides_out = [], []
    for (h, w), stride in zip(sizes, strides, strict=True):
        yv, xv = torch.meshgrid(
            torch.arange(h, device=device), torch.arange(w, device=device), indexing="ij"
        )
        grids.append(torch.stack((xv, yv), dim=-1).reshape(-1, 2))
        strides_out.append(torch.full((h * w,), float(stride), device=device))
    return torch.cat(grids).to(dtype), torch.cat(strides_out).to(dtype)


class YOLOXHead(nn.Module):
    """Decoupled head: per level a stem, a class branch and a regression branch.

    Parameters
    ----------
    num_classes : int
        Number of classes C.
    width : float
        Width multiplier (hidden channels ``int(256 * width)``).
    strides : tuple of int
        Stride per level.
    in_channels : tuple of int
        Input channels per level at width 1.0.
    act : {"silu", "relu", "lrelu"}
        Activation.
    depthwise : bool
        Depthwise-separable 3x3 convolutions.
    logvar_init : float
        Bias of the freshly initialised ``logvar_preds`` (weights are zero).
    logvar_clamp : float
        Log-variances are clamped to ``[-logvar_clamp, logvar_clamp]``.
    """

    def __init__(
        self,
        num_classes: int,
        width: float = 1.0,
        *,
        strides: tuple[int, ...] = (8, 16, 32),
        in_channels: tuple[int, ...] = (256, 512, 1024),
        act: Activation = "silu",
        depthwise: bool = False,
        logvar_init: float = DEFAULT_LOGVAR_INIT,
        logvar_clamp: float = LOGVAR_CLAMP,
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
    ) -> None:
        super().__init__()
        if num_classes < 1:
            raise ValueError(f"num_classes must be >= 1, got {num_classes}")
        if len(strides) != len(in_channels):
            raise ValueError(f"need one stride per level, got {strides} for {in_channels}")
        if not logvar_clamp > 0:
            raise ValueError(f"logvar_clamp must be > 0, got {logvar_clamp}")
        self.num_classes = num_classes
        self.n_anchors = 1
        self.strides = tuple(strides)
        self.logvar_clamp = float(logvar_clamp)
        norm: NormKwargs = {"bn_eps": bn_eps, "bn_momentum": bn_momentum}
        hidden = int(256 * width)

        def conv() -> nn.Module:
            if depthwise:
                return DWConv(hidden, hidden, 3, 1, act=act, **norm)
            return BaseConv(hidden, hidden, 3, 1, act=act, **norm)

        self.stems = nn.ModuleList()
        self.cls_convs = nn.ModuleList()
        self.reg_convs = nn.ModuleList()
        self.cls_preds = nn.ModuleList()
        self.reg_preds = nn.ModuleList()
        self.obj_preds = nn.ModuleList()
        self.logvar_preds = nn.ModuleList()
        for cin in in_channels:
            self.stems.append(BaseConv(int(cin * width), hidden, 1, 1, act=act, **norm))
            self.cls_convs.append(nn.Sequential(conv(), conv()))
            self.reg_convs.append(nn.Sequential(conv(), conv()))
            self.cls_preds.append(nn.Conv2d(hidden, self.n_anchors * num_classes, 1, 1, 0))
            self.reg_preds.append(nn.Conv2d(hidden, 4, 1, 1, 0))
            self.obj_preds.append(nn.Conv2d(hidden, self.n_anchors, 1, 1, 0))
            self.logvar_preds.append(nn.Conv2d(hidden, 4, 1, 1, 0))
        self.initialize_biases(PRIOR_PROB)
        self.initialize_logvar(logvar_init)

    @staticmethod
    def _convs(*lists: nn.ModuleList) -> list[nn.Conv2d]:
        return [m for modules in lists for m in modules if isinstance(m, nn.Conv2d)]

    @torch.no_grad()
    def initialize_biases(self, prior_prob: float) -> None:
        """Set the class and objectness biases to ``-log((1 - p) / p)`` (official init)."""
        value = -math.log((1.0 - prior_prob) / prior_prob)
        for conv in self._convs(self.cls_preds, self.obj_preds):
            if conv.bias is not None:
                conv.bias.fill_(value)

    @torch.no_grad()
    def initialize_cls_preds(self) -> None:
        """Re-initialise ``cls_preds`` after a class-count change.

        Default conv initialisation and the prior-probability bias.
        """
        value = -math.log((1.0 - PRIOR_PROB) / PRIOR_PROB)
        for conv in self._convs(self.cls_preds):
            conv.reset_parameters()
            if conv.bias is not None:
                conv.bias.fill_(value)

    @torch.no_grad()
    def initialize_logvar(self, value: float) -> None:
        """Zero the ``logvar_preds`` weights and set their bias to `value`.

        The branch then predicts a constant log-variance until it is trained.
        """
        for conv in self._convs(self.logvar_preds):
            conv.weight.zero_()
            if conv.bias is not None:
                conv.bias.fill_(value)

    def forward(self, xin: tuple[Tensor, ...]) -> HeadOutput:
        """Neck features (strides 8, 16, 32) -> raw per-anchor outputs."""
        if len(xin) != len(self.stems):
            raise ValueError(f"expected {len(self.stems)} feature levels, got {len(xin)}")
        reg, logvar, obj, cls, sizes = [], [], [], [], []

        def flat(t: Tensor) -> Tensor:  # (B, C, H, W) -> (B, H*W, C)
            return t.flatten(start_dim=2).transpose(1, 2)

        for k, x in enumerate(xin):
            x = self.stems[k](x)
            cls_feat = self.cls_convs[k](x)
            cls_out = self.cls_preds[k](cls_feat)
            reg_feat = self.reg_convs[k](x)
            reg_out = self.reg_preds[k](reg_feat)
            obj_out = self.obj_preds[k](reg_feat)
            logvar_out = self.logvar_preds[k](reg_feat)
            sizes.append((int(x.shape[-2]), int(x.shape[-1])))
            reg.append(flat(reg_out))
            obj.append(flat(obj_out))
            cls.append(flat(cls_out))
            logvar.append(flat(logvar_out))
        reg_t = torch.cat(reg, dim=1)
        grids, strides = anchor_points(sizes, self.strides, dtype=reg_t.dtype, device=reg_t.device)
        return HeadOutput(
            reg=reg_t,
            logvar=torch.cat(logvar, dim=1).clamp(-self.logvar_clamp, self.logvar_clamp),
            obj_logits=torch.cat(obj, dim=1).squeeze(-1),
            cls_logits=torch.cat(cls, dim=1),
            grids=grids,
            strides=strides,
        )
