"""The YOLOX detector module: ``backbone`` (YOLOPAFPN, which owns the CSPDarknet) + ``head``.

Follows Megvii-BaseDetection/YOLOX, ``yolox/models/yolox.py`` (Apache-2.0, (c) 2021
Megvii Inc.), so the state-dict keys start with ``backbone.`` and ``head.`` as in the official
checkpoints. Our changes: ``forward`` returns :class:`~probyolox.models.head.HeadOutput`
(training losses are not part of the module), an input-shape check, and :meth:`YOLOX.fuse`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from torch import Tensor, nn

from .blocks import BaseConv, NormKwargs
from .head import HeadOutput, YOLOXHead
from .pafpn import YOLOPAFPN

if TYPE_CHECKING:
    from ..config import ModelConfig

__all__ = ["MAX_STRIDE", "YOLOX", "build_model"]

#: Input height and width must be multiples of the coarsest stride.
MAX_STRIDE = 32


class YOLOX(nn.Module):
    """YOLOX with the Prob-YOLOX log-variance branch.

    Parameters
    ----------
    backbone : YOLOPAFPN
        Backbone and neck.
    head : YOLOXHead
        Decoupled head.

    Notes
    -----
    Input: ``Tensor[B, 3, H, W]`` float, BGR, values 0-255 (not normalised), ``H`` and ``W``
    multiples of 32, as the official models since v0.2 (``legacy=False``).
    """

    def __init__(self, backbone: YOLOPAFPN, head: YOLOXHead) -> None:
        super().__init__()
        self.backbone = backbone
        self.head = head

    def forward(self, x: Tensor) -> HeadOutput:
        """Tensor[B, 3, H, W] (letterboxed BGR 0-255) -> raw head outputs."""
        if x.ndim != 4 or x.shape[1] != 3:
            raise ValueError(f"input must have shape (B, 3, H, W), got {tuple(x.shape)}")
        if x.shape[-1] % MAX_STRIDE or x.shape[-2] % MAX_STRIDE:
            raise ValueError(
                f"input height and width must be multiples of {MAX_STRIDE}, got "
                f"{tuple(x.shape[-2:])}; letterbox the image first (probyolox.letterbox)"
            )
        out: HeadOutput = self.head(self.backbone(x))
        return out

    def fuse(self) -> YOLOX:
        """Fold every batch norm into its convolution (inference only), in place.

        Returns
        -------
        YOLOX
            ``self``, in eval mode.
        """
        self.eval()
        for module in self.modules():
            if isinstance(module, BaseConv):
                module.fuse()
        return self


def build_model(config: ModelConfig) -> YOLOX:
    """Build an (untrained) :class:`YOLOX` from a :class:`~probyolox.config.ModelConfig`."""
    norm: NormKwargs = {"bn_eps": config.bn_eps, "bn_momentum": config.bn_momentum}
    backbone = YOLOPAFPN(
        config.depth,
        config.width,
        in_channels=config.in_channels,
        depthwise=config.depthwise,
        act=config.act,
        **norm,
    )
    head = YOLOXHead(
        config.num_classes,
        config.width,
        strides=config.strides,
        in_channels=config.in_channels,
        act=config.act,
        depthwise=config.depthwise,
        logvar_init=config.logvar_init,
        logvar_clamp=config.logvar_clamp,
        **norm,
    )
    return YOLOX(backbone, head)
