"""The YOLOX network in the official module layout, with the probabilistic head.

Module and attribute names follow Megvii-BaseDetection/YOLOX (``yolox/models``, Apache-2.0),
so that an official checkpoint's state dict loads unchanged. See ``docs/probyolox.md``.
"""

from __future__ import annotations

from .blocks import BaseConv, Bottleneck, CSPLayer, DWConv, Focus, SPPBottleneck
from .darknet import CSPDarknet
from .head import HeadOutput, YOLOXHead, anchor_points
from .pafpn import YOLOPAFPN
from .yolox import YOLOX, build_model

__all__ = [
    "YOLOPAFPN",
    "YOLOX",
    "BaseConv",
    "Bottleneck",
    "CSPDarknet",
    "CSPLayer",
    "DWConv",
    "Focus",
    "HeadOutput",
    "SPPBottleneck",
    "YOLOXHead",
    "anchor_points",
    "build_model",
]
