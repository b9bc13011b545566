"""CSPDarknet backbone of YOLOX.

Follows Megvii-BaseDetection/YOLOX, ``yolox/models/darknet.py`` (class ``CSPDarknet``,
Apache-2.0, (c) 2021 Megvii Inc.). Our changes: batch-norm settings passed down
explicitly, ``forward`` returns the requested stages as a dict in a fixed order.
"""

from __future__ import annotations

from torch import Tensor, nn

from .blocks import (
    BN_EPS,
    BN_MOMENTUM,
    Activation,
    BaseConv,
    CSPLayer,
    DWConv,
    Focus,
    NormKwargs,
    SPPBottleneck,
)

__all__ = ["CSPDarknet", "backbone_depth"]

_STAGES = ("stem", "dark2", "dark3", "dark4", "dark5")


def backbone_depth(depth: float) -> int:
    """Return the bottlenecks per CSP block of ``dark2`` and ``dark5``.

    ``dark3`` and ``dark4`` hold three times as many; the official
    ``max(round(depth * 3), 1)``.
    """
    return max(round(depth * 3), 1)


class CSPDarknet(nn.Module):
    """CSPDarknet with a Focus stem; strides 2, 4, 8, 16, 32 for stem, dark2 ... dark5.

    Parameters
    ----------
    dep_mul, wid_mul : float
        Depth and width multipliers (official names).
    out_features : tuple of str
        Stages returned by ``forward``, of ``stem, dark2, dark3, dark4, dark5``.
    depthwise : bool
        Depthwise-separable 3x3 convolutions (YOLOX-nano).
    act : {"silu", "relu", "lrelu"}
        Activation.
    """

    def __init__(
        self,
        dep_mul: float,
        wid_mul: float,
        *,
        out_features: tuple[str, ...] = ("dark3", "dark4", "dark5"),
        depthwise: bool = False,
        act: Activation = "silu",
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
    ) -> None:
        super().__init__()
        unknown = [f for f in out_features if f not in _STAGES]
        if unknown or not out_features:
            raise ValueError(
                f"out_features must be a non-empty subset of {_STAGES}, got {out_features}"
            )
        self.out_features = tuple(out_features)
        norm: NormKwargs = {"bn_eps": bn_eps, "bn_momentum": bn_momentum}

        def conv(cin: int, cout: int, ksize: int, stride: int) -> nn.Module:
            if depthwise:
                return DWConv(cin, cout, ksize, stride, act=act, **norm)
            return BaseConv(cin, cout, ksize, stride, act=act, **norm)

        def csp(cin: int, cout: int, n: int, shortcut: bool = True) -> CSPLayer:
            return CSPLayer(cin, cout, n=n, shortcut=shortcut, depthwise=depthwise, act=act, **norm)

        base = int(wid_mul * 64)
        depth = backbone_depth(dep_mul)
        self.stem = Focus(3, base, ksize=3, act=act, **norm)
        self.dark2 = nn.Sequential(conv(base, base * 2, 3, 2), csp(base * 2, base * 2, depth))
        self.dark3 = nn.Sequential(
            conv(base * 2, base * 4, 3, 2), csp(base * 4, base * 4, depth * 3)
        )
        self.dark4 = nn.Sequential(
            conv(base * 4, base * 8, 3, 2), csp(base * 8, base * 8, depth * 3)
        )
        self.dark5 = nn.Sequential(
            conv(base * 8, base * 16, 3, 2),
            SPPBottleneck(base * 16, base * 16, act=act, **norm),
            csp(base * 16, base * 16, depth, shortcut=False),
        )

    def forward(self, x: Tensor) -> dict[str, Tensor]:
        """Tensor[B, 3, H, W] -> the requested stages, by name."""
        outputs: dict[str, Tensor] = {}
        for name in _STAGES:
            x = getattr(self, name)(x)
            if name in self.out_features:
                outputs[name] = x
        return outputs
