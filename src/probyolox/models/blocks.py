"""Building blocks of YOLOX (Conv-BN-activation, CSP, SPP, Focus), in pure torch.

Layout and attribute names follow Megvii-BaseDetection/YOLOX, ``yolox/models/network_blocks.py``
(Apache-2.0, (c) 2021 Megvii Inc.), so that official state-dict keys such as
``backbone.backbone.dark2.1.m.0.conv1.bn.running_var`` map one to one. Our changes: the
batch-norm ``eps`` / ``momentum`` are constructor arguments (the official code patches them
after construction in ``Exp.get_model``: eps 1e-3, momentum 0.03, which are our defaults),
``torch.nn.SiLU`` replaces the hand-written export-friendly SiLU (same function), and
:meth:`BaseConv.fuse` folds the batch norm into the convolution for inference.
"""

from __future__ import annotations

from typing import Literal, TypedDict

import torch
from torch import Tensor, nn

__all__ = [
    "BN_EPS",
    "BN_MOMENTUM",
    "Activation",
    "BaseConv",
    "NormKwargs",
    "Bottleneck",
    "CSPLayer",
    "DWConv",
    "Focus",
    "SPPBottleneck",
    "make_activation",
]

#: Activation functions of the YOLOX blocks.
Activation = Literal["silu", "relu", "lrelu"]

#: Batch-norm epsilon of the official models (``init_yolo`` in ``yolox/exp/yolox_base.py``).
BN_EPS = 1e-3
#: Batch-norm momentum of the official models (same place).
BN_MOMENTUM = 0.03


class NormKwargs(TypedDict):
    """Batch-norm settings passed down the module tree."""

    bn_eps: float
    bn_momentum: float


#: Negative slope of the official ``lrelu`` activation.
_LRELU_SLOPE = 0.1


def make_activation(name: Activation) -> nn.Module:
    """Return the activation module the official ``get_activation(name)`` builds."""
    if name == "silu":
        return nn.SiLU(inplace=True)
    if name == "relu":
        return nn.ReLU(inplace=True)
    if name == "lrelu":
        return nn.LeakyReLU(_LRELU_SLOPE, inplace=True)
    raise ValueError(f"act must be 'silu', 'relu' or 'lrelu', got {name!r}")


class BaseConv(nn.Module):
    """Conv2d -> BatchNorm2d -> activation, with "same" padding for odd kernels.

    Attributes ``conv``, ``bn``, ``act`` as the official module. After :meth:`fuse` the
    batch norm is folded into ``conv`` (which then has a bias) and ``bn`` is ``Identity``.
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        ksize: int,
        stride: int,
        *,
        groups: int = 1,
        bias: bool = False,
        act: Activation = "silu",
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
    ) -> None:
        super().__init__()
        pad = (ksize - 1) // 2
        self.conv = nn.Conv2d(
            in_channels,
            out_channels,
            kernel_size=ksize,
            stride=stride,
            padding=pad,
            groups=groups,
            bias=bias,
        )
        self.bn: nn.Module = nn.BatchNorm2d(out_channels, eps=bn_eps, momentum=bn_momentum)
        self.act = make_activation(act)

    def forward(self, x: Tensor) -> Tensor:
        """Tensor[B, C_in, H, W] -> Tensor[B, C_out, H / stride, W / stride]."""
        out: Tensor = self.act(self.bn(self.conv(x)))
        return out

    @torch.no_grad()
    def fuse(self) -> None:
        """Fold the (eval-mode) batch norm into the convolution, in place.

        ``W' = W * g / sqrt(v + eps)``, ``b' = (b - m) * g / sqrt(v + eps) + beta``. The
        result equals the eval-mode forward up to float rounding; training afterwards is
        no longer the official model.
        """
        bn = self.bn
        if not isinstance(bn, nn.BatchNorm2d):
            return
        if bn.running_mean is None or bn.running_var is None:
            return  # no running statistics: nothing to fold
        conv = self.conv
        gamma = bn.weight if bn.weight is not None else torch.ones_like(bn.running_var)
        beta = bn.bias if bn.bias is not None else torch.zeros_like(bn.running_mean)
        scale = gamma / torch.sqrt(bn.running_var + bn.eps)
        fused = nn.Conv2d(
            conv.in_channels,
            conv.out_channels,
            kernel_size=(conv.kernel_size[0], conv.kernel_size[1]),
            stride=(conv.stride[0], conv.stride[1]),
            padding=(int(conv.padding[0]), int(conv.padding[1])),
            groups=conv.groups,
            bias=True,
        ).to(conv.weight)
        fused.weight.copy_(conv.weight * scale.reshape(-1, 1, 1, 1))
        bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
        fused_bias = fused.bias
        if fused_bias is not None:
            fused_bias.copy_((bias - bn.running_mean) * scale + beta)
        self.conv = fused
        self.bn = nn.Identity()


class DWConv(nn.Module):
    """Depthwise (``dconv``) then pointwise (``pconv``) convolution, both :class:`BaseConv`."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        ksize: int,
        stride: int = 1,
        *,
        act: Activation = "silu",
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
    ) -> None:
        super().__init__()
        norm: NormKwargs = {"bn_eps": bn_eps, "bn_momentum": bn_momentum}
        self.dconv = BaseConv(
            in_channels, in_channels, ksize, stride, groups=in_channels, act=act, **norm
        )
        self.pconv = BaseConv(in_channels, out_channels, 1, 1, groups=1, act=act, **norm)

    def forward(self, x: Tensor) -> Tensor:
        """Depthwise then pointwise convolution."""
        out: Tensor = self.pconv(self.dconv(x))
        return out


def _conv(
    depthwise: bool,
    in_channels: int,
    out_channels: int,
    ksize: int,
    stride: int,
    act: Activation,
    bn_eps: float,
    bn_momentum: float,
) -> nn.Module:
    """``DWConv if depthwise else BaseConv``, as the official ``Conv = ...`` switch."""
    if depthwise:
        return DWConv(
            in_channels,
            out_channels,
            ksize,
            stride,
            act=act,
            bn_eps=bn_eps,
            bn_momentum=bn_momentum,
        )
    return BaseConv(
        in_channels, out_channels, ksize, stride, act=act, bn_eps=bn_eps, bn_momentum=bn_momentum
    )


class Bottleneck(nn.Module):
    """1x1 conv then 3x3 conv, with a residual add when ``shortcut`` and shapes allow."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        *,
        shortcut: bool = True,
        expansion: float = 0.5,
        depthwise: bool = False,
        act: Activation = "silu",
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
    ) -> None:
        super().__init__()
        hidden = int(out_channels * expansion)
        self.conv1 = BaseConv(
            in_channels, hidden, 1, 1, act=act, bn_eps=bn_eps, bn_momentum=bn_momentum
        )
        self.conv2 = _conv(depthwise, hidden, out_channels, 3, 1, act, bn_eps, bn_momentum)
        self.use_add = shortcut and in_channels == out_channels

    def forward(self, x: Tensor) -> Tensor:
        """Two convolutions, plus the input when ``use_add``."""
        y: Tensor = self.conv2(self.conv1(x))
        if self.use_add:
            y = y + x
        return y


class SPPBottleneck(nn.Module):
    """Spatial pyramid pooling (max pools of 5, 9, 13, stride 1) between two 1x1 convs."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        *,
        kernel_sizes: tuple[int, ...] = (5, 9, 13),
        act: Activation = "silu",
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
    ) -> None:
        super().__init__()
        hidden = in_channels // 2
        norm: NormKwargs = {"bn_eps": bn_eps, "bn_momentum": bn_momentum}
        self.conv1 = BaseConv(in_channels, hidden, 1, 1, act=act, **norm)
        self.m = nn.ModuleList(
            [nn.MaxPool2d(kernel_size=ks, stride=1, padding=ks // 2) for ks in kernel_sizes]
        )
        self.conv2 = BaseConv(hidden * (len(kernel_sizes) + 1), out_channels, 1, 1, act=act, **norm)

    def forward(self, x: Tensor) -> Tensor:
        """Pool at several scales and fuse."""
        x = self.conv1(x)
        x = torch.cat([x] + [pool(x) for pool in self.m], dim=1)
        out: Tensor = self.conv2(x)
        return out


class CSPLayer(nn.Module):
    """Cross-stage-partial layer: two 1x1 branches, ``n`` bottlenecks on one, concat, 1x1."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        *,
        n: int = 1,
        shortcut: bool = True,
        expansion: float = 0.5,
        depthwise: bool = False,
        act: Activation = "silu",
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
    ) -> None:
        super().__init__()
        hidden = int(out_channels * expansion)
        norm: NormKwargs = {"bn_eps": bn_eps, "bn_momentum": bn_momentum}
        self.conv1 = BaseConv(in_channels, hidden, 1, 1, act=act, **norm)
        self.conv2 = BaseConv(in_channels, hidden, 1, 1, act=act, **norm)
        self.conv3 = BaseConv(2 * hidden, out_channels, 1, 1, act=act, **norm)
        self.m = nn.Sequential(
            *[
                Bottleneck(
                    hidden,
                    hidden,
                    shortcut=shortcut,
                    expansion=1.0,
                    depthwise=depthwise,
                    act=act,
                    **norm,
                )
                for _ in range(n)
            ]
        )

    def forward(self, x: Tensor) -> Tensor:
        """Split, transform one branch, concatenate, fuse."""
        # official order (conv1, conv2, then m): ONNX conversion pairs convs in this order
        x1 = self.conv1(x)
        x2 = self.conv2(x)
        out: Tensor = self.conv3(torch.cat((self.m(x1), x2), dim=1))
        return out


class Focus(nn.Module):
    """Space-to-depth (2x2 pixel blocks to channels), then a :class:`BaseConv`.

    Channel order of the concatenation as the official code: top-left, bottom-left,
    top-right, bottom-right (the converted ONNX weights depend on it).
    """

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        ksize: int = 1,
        stride: int = 1,
        *,
        act: Activation = "silu",
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
    ) -> None:
        super().__init__()
        self.conv = BaseConv(
            in_channels * 4,
            out_channels,
            ksize,
            stride,
            act=act,
            bn_eps=bn_eps,
            bn_momentum=bn_momentum,
        )

    def forward(self, x: Tensor) -> Tensor:
        """Tensor[B, C, H, W] -> conv of Tensor[B, 4C, H/2, W/2]."""
        top_left = x[..., ::2, ::2]
        top_right = x[..., ::2, 1::2]
        bot_left = x[..., 1::2, ::2]
        bot_right = x[..., 1::2, 1::2]
        out: Tensor = self.conv(torch.cat((top_left, bot_left, top_right, bot_right), dim=1))
        return out
