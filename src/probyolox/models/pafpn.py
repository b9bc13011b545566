"""Path-aggregation FPN neck of YOLOX (``YOLOPAFPN``), which owns the backbone.

Follows Megvii-BaseDetection/YOLOX, ``yolox/models/yolo_pafpn.py`` (Apache-2.0, (c) 2021
Megvii Inc.): same attribute names (``backbone``, ``lateral_conv0``, ``C3_p4``,
``reduce_conv1``, ``C3_p3``, ``bu_conv2``, ``C3_n3``, ``bu_conv1``, ``C3_n4``) and the same
order of operations. Our changes: batch-norm settings passed down explicitly.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from .blocks import BN_EPS, BN_MOMENTUM, Activation, BaseConv, CSPLayer, DWConv, NormKwargs
from .darknet import CSPDarknet

__all__ = ["YOLOPAFPN", "neck_depth"]


def neck_depth(depth: float) -> int:
    """Bottlenecks per CSP block of the neck: the official ``round(3 * depth)``."""
    return round(3 * depth)


class YOLOPAFPN(nn.Module):
    """Backbone plus top-down and bottom-up paths; outputs strides 8, 16, 32.

    Parameters
    ----------
    depth, width : float
        Multipliers.
    in_features : tuple of str
        Backbone stages fed to the neck (official default).
    in_channels : tuple of int
        Channels of those stages at width 1.0 (scaled by `width`).
    depthwise : bool
        Depthwise-separable 3x3 convolutions.
    act : {"silu", "relu", "lrelu"}
        Activation.
    """

    def __init__(
        self,
        depth: float = 1.0,
        width: float = 1.0,
        *,
        in_features: tuple[str, str, str] = ("dark3", "dark4", "dark5"),
        in_channels: tuple[int, int, int] = (256, 512, 1024),
        depthwise: bool = False,
        act: Activation = "silu",
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
    ) -> None:
        super().__init__()
        norm: NormKwargs = {"bn_eps": bn_eps, "bn_momentum": bn_momentum}
        self.backbone = CSPDarknet(
            depth, width, out_features=in_features, depthwise=depthwise, act=act, **norm
        )
        self.in_features = in_features
        self.in_channels = in_channels
        c0, c1, c2 = (int(c * width) for c in in_channels)
        n = neck_depth(depth)

        def conv(cin: int, cout: int, ksize: int, stride: int) -> nn.Module:
            if depthwise:
                return DWConv(cin, cout, ksize, stride, act=act, **norm)
            return BaseConv(cin, cout, ksize, stride, act=act, **norm)

        def csp(cin: int, cout: int) -> CSPLayer:
            return CSPLayer(cin, cout, n=n, shortcut=False, depthwise=depthwise, act=act, **norm)

        self.upsample = nn.Upsample(scale_factor=2, mode="nearest")
        self.lateral_conv0 = BaseConv(c2, c1, 1, 1, act=act, **norm)
        self.C3_p4 = csp(2 * c1, c1)
        self.reduce_conv1 = BaseConv(c1, c0, 1, 1, act=act, **norm)
        self.C3_p3 = csp(2 * c0, c0)
        self.bu_conv2 = conv(c0, c0, 3, 2)
        self.C3_n3 = csp(2 * c0, c1)
        self.bu_conv1 = conv(c1, c1, 3, 2)
        self.C3_n4 = csp(2 * c1, c2)

    def forward(self, x: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Tensor[B, 3, H, W] -> features at strides 8, 16 and 32."""
        features = self.backbone(x)
        x2, x1, x0 = (features[f] for f in self.in_features)
        fpn_out0 = self.lateral_conv0(x0)  # stride 32
        f_out0 = self.C3_p4(torch.cat([self.upsample(fpn_out0), x1], 1))  # stride 16
        fpn_out1 = self.reduce_conv1(f_out0)
        pan_out2 = self.C3_p3(torch.cat([self.upsample(fpn_out1), x2], 1))  # stride 8
        pan_out1 = self.C3_n3(torch.cat([self.bu_conv2(pan_out2), fpn_out1], 1))  # stride 16
        pan_out0 = self.C3_n4(torch.cat([self.bu_conv1(pan_out1), fpn_out0], 1))  # stride 32
        return pan_out2, pan_out1, pan_out0
