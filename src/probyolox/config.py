"""Frozen configurations of the network and of the post-processing.

Every threshold of the detector is a field here (STYLE rules 11-12); the command line builds
the same objects through :func:`config_from_mapping` (``--config file.toml`` and
``--set key=value``), which rejects unknown keys.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

from .calibration import check_covariance_scale
from .errors import ConfigError
from .models.blocks import BN_EPS, BN_MOMENTUM, Activation
from .models.head import DEFAULT_LOGVAR_INIT, LOGVAR_CLAMP

__all__ = [
    "MODEL_PRESETS",
    "CalibrationSource",
    "CovarianceMethod",
    "FusionMethod",
    "ModelConfig",
    "PostprocessConfig",
    "config_from_mapping",
    "load_toml",
    "parse_assignment",
]

#: How a cluster of boxes is fused: IFCI (paper), Bayesian product, or no fusion.
FusionMethod = Literal["ifci", "bayesian", "none"]
#: How delta-space Gaussians become xyxy covariances: closed form or Monte Carlo.
CovarianceMethod = Literal["closed_form", "monte_carlo"]
#: Where the detector takes its covariance calibration from: the checkpoint, or none.
CalibrationSource = Literal["checkpoint", "none"]

#: The official YOLOX sizes (``exps/default/yolox_*.py``): depth and width multipliers,
#: depthwise convolutions, and the test size (height, width).
MODEL_PRESETS: dict[str, dict[str, Any]] = {
    "nano": {"depth": 0.33, "width": 0.25, "depthwise": True, "test_size": (416, 416)},
    "tiny": {"depth": 0.33, "width": 0.375, "depthwise": False, "test_size": (416, 416)},
    "s": {"depth": 0.33, "width": 0.50, "depthwise": False, "test_size": (640, 640)},
    "m": {"depth": 0.67, "width": 0.75, "depthwise": False, "test_size": (640, 640)},
    "l": {"depth": 1.0, "width": 1.0, "depthwise": False, "test_size": (640, 640)},
    "x": {"depth": 1.33, "width": 1.25, "depthwise": False, "test_size": (640, 640)},
}

C = TypeVar("C")


@dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """Architecture of a (Prob-)YOLOX network.

    Parameters
    ----------
    depth, width : float
        Depth and width multipliers (official ``Exp.depth`` / ``Exp.width``).
    depthwise : bool
        Depthwise-separable 3x3 convolutions (YOLOX-nano).
    num_classes : int
        Number of classes (80 for COCO).
    act : {"silu", "relu", "lrelu"}
        Activation (the official models use SiLU).
    test_size : tuple of int
        Default network input ``(height, width)`` in pixels, multiples of 32.
    logvar_init : float
        Bias of an untrained log-variance branch (weights zero).
    logvar_clamp : float
        Log-variances are clamped to ``[-logvar_clamp, logvar_clamp]``.
    bn_eps, bn_momentum : float
        Batch-norm settings (official: 1e-3 and 0.03).
    strides, in_channels : tuple of int
        Head strides and neck channels at width 1 (official values; not meant to change).
    """

    depth: float
    width: float
    depthwise: bool = False
    num_classes: int = 80
    act: Activation = "silu"
    test_size: tuple[int, int] = (640, 640)
    logvar_init: float = DEFAULT_LOGVAR_INIT
    logvar_clamp: float = LOGVAR_CLAMP
    bn_eps: float = BN_EPS
    bn_momentum: float = BN_MOMENTUM
    strides: tuple[int, int, int] = (8, 16, 32)
    in_channels: tuple[int, int, int] = (256, 512, 1024)

    def __post_init__(self) -> None:
        object.__setattr__(self, "test_size", tuple(int(v) for v in self.test_size))
        object.__setattr__(self, "strides", tuple(int(v) for v in self.strides))
        object.__setattr__(self, "in_channels", tuple(int(v) for v in self.in_channels))
        if not (self.depth > 0 and self.width > 0):
            raise ConfigError(f"depth and width must be > 0, got {self.depth} and {self.width}")
        if int(64 * self.width) < 1:
            raise ConfigError(f"width {self.width} gives a stem with no channels (need >= 1/64)")
        if isinstance(self.num_classes, bool) or int(self.num_classes) != self.num_classes:
            raise ConfigError(f"num_classes must be an integer, got {self.num_classes!r}")
        if self.num_classes < 1:
            raise ConfigError(f"num_classes must be >= 1, got {self.num_classes}")
        if self.act not in ("silu", "relu", "lrelu"):
            raise ConfigError(f"act must be 'silu', 'relu' or 'lrelu', got {self.act!r}")
        if len(self.test_size) != 2 or any(v <= 0 or v % 32 for v in self.test_size):
            raise ConfigError(
                f"test_size must be (height, width), positive multiples of 32, got {self.test_size}"
            )
        if not (math.isfinite(self.logvar_clamp) and self.logvar_clamp > 0):
            raise ConfigError(f"logvar_clamp must be finite and > 0, got {self.logvar_clamp}")
        if len(self.strides) != 3 or len(self.in_channels) != 3:
            raise ConfigError("strides and in_channels must have three levels")

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> ModelConfig:
        """Return the official size `name` (``nano, tiny, s, m, l, x``), with overrides.

        Examples
        --------
        >>> ModelConfig.preset("nano").width
        0.25
        >>> ModelConfig.preset("s", num_classes=1).num_classes
        1
        """
        key = name.lower().removeprefix("yolox_").removeprefix("yolox-")
        if key not in MODEL_PRESETS:
            raise ConfigError(f"unknown model size {name!r}; choose one of {sorted(MODEL_PRESETS)}")
        return config_from_mapping(cls, {**MODEL_PRESETS[key], **overrides})

    def preset_name(self) -> str | None:
        """Name of the official size with this depth, width and depthwise flag, if any."""
        for name, values in MODEL_PRESETS.items():
            if (values["depth"], values["width"], values["depthwise"]) == (
                self.depth,
                self.width,
                self.depthwise,
            ):
                return name
        return None

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping (lists for tuples), suitable for a checkpoint or TOML."""
        return {
            f.name: list(v) if isinstance(v, tuple) else v
            for f in dataclasses.fields(self)
            for v in [getattr(self, f.name)]
        }


@dataclass(frozen=True, kw_only=True)
class PostprocessConfig:
    """Post-processing of the head outputs into per-image detections (SPEC section 8).

    Parameters
    ----------
    score_threshold : float
        Keep candidates with ``objectness * class_probability >= score_threshold`` (the
        official comparison).
    nms_iou_threshold : float
        Class-aware NMS: a candidate is suppressed by a higher-scored one of the same class
        with IoU strictly above this. The survivors are the cluster centres.
    cluster_iou_threshold : float
        A cluster is every candidate of the centre's class with IoU strictly above this to
        the centre (the centre included).
    fusion : {"ifci", "bayesian", "none"}
        How a cluster's Gaussians are fused: Improved Fast Covariance Intersection (SPEC
        default), product of Gaussians, or none (plain NMS: the centre's own distribution).
    covariance : {"closed_form", "monte_carlo"}
        Box distribution from the delta distribution: exact moments (default, fast) or the
        paper's sample statistics over `num_samples` draws.
    num_samples : int
        Monte-Carlo sample count M (``covariance="monte_carlo"`` only).
    seed : int
        Seed of the Monte-Carlo draws; every image uses a generator seeded with it, so the
        result does not depend on how images are batched.
    classes : tuple of int or None
        Restrict detection to these class ids: the class of an anchor is the arg-max over
        these classes only (a detector for that subset). ``None``: all classes.
    covariance_scale : (float, float, float, float) or None
        Variance multipliers of ``(x1, y1, x2, y2)`` applied to every output covariance,
        ``C_ij sqrt(s_i s_j)`` (post-hoc calibration, :mod:`probyolox.calibration`);
        ``None``: none, unless `calibration` takes the checkpoint's.
    calibration : {"checkpoint", "none"}
        ``"checkpoint"`` (default): :meth:`Detector.from_checkpoint` fills an unset
        `covariance_scale` from the checkpoint's stored calibration, if it has one;
        ``"none"``: the raw covariances.
    """

    score_threshold: float = 0.01
    nms_iou_threshold: float = 0.7
    cluster_iou_threshold: float = 0.9
    fusion: FusionMethod = "ifci"
    covariance: CovarianceMethod = "closed_form"
    num_samples: int = 1000
    seed: int = 0
    classes: tuple[int, ...] | None = None
    covariance_scale: tuple[float, float, float, float] | None = None
    calibration: CalibrationSource = "checkpoint"

    def __post_init__(self) -> None:
        if self.covariance_scale is not None:
            object.__setattr__(
                self,
                "covariance_scale",
                check_covariance_scale(self.covariance_scale, "covariance_scale"),
            )
        if self.calibration not in ("checkpoint", "none"):
            raise ConfigError(
                f"calibration must be 'checkpoint' or 'none', got {self.calibration!r}"
            )
        for name in ("score_threshold", "nms_iou_threshold", "cluster_iou_threshold"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not 0 <= value <= 1
            ):
                raise ConfigError(f"{name} must be a number in [0, 1], got {value!r}")
        if self.fusion not in ("ifci", "bayesian", "none"):
            raise ConfigError(f"fusion must be 'ifci', 'bayesian' or 'none', got {self.fusion!r}")
        if self.covariance not in ("closed_form", "monte_carlo"):
            raise ConfigError(
                f"covariance must be 'closed_form' or 'monte_carlo', got {self.covariance!r}"
            )
        if isinstance(self.num_samples, bool) or not isinstance(self.num_samples, int):
            raise ConfigError(f"num_samples must be an integer, got {self.num_samples!r}")
        if self.num_samples < 2:
            raise ConfigError(
                f"num_samples must be >= 2 (unbiased covariance), got {self.num_samples}"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.classes is not None:
            classes = tuple(self.classes)
            if not classes or any(
                isinstance(c, bool) or not isinstance(c, int) or c < 0 for c in classes
            ):
                raise ConfigError(
                    f"classes must be a non-empty list of class ids >= 0, got {self.classes!r}"
                )
            object.__setattr__(self, "classes", tuple(sorted(set(classes))))

    def to_dict(self) -> dict[str, Any]:
        """Plain mapping (lists for `classes` and `covariance_scale`)."""
        out = dataclasses.asdict(self)
        if self.classes is not None:
            out["classes"] = list(self.classes)
        if self.covariance_scale is not None:
            out["covariance_scale"] = list(self.covariance_scale)
        return out


def config_from_mapping(cls: type[C], data: Mapping[str, Any]) -> C:
    """Build the frozen dataclass `cls` from `data`, failing on unknown keys.

    Examples
    --------
    >>> config_from_mapping(PostprocessConfig, {"fusion": "bayesian"}).fusion
    'bayesian'
    >>> config_from_mapping(PostprocessConfig, {"fussion": "bayesian"})
    Traceback (most recent call last):
    ...
    probyolox.errors.ConfigError: unknown PostprocessConfig keys: ['fussion']; did you mean ...
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names
    if unknown:
        import difflib

        close = [c for k in sorted(unknown) for c in difflib.get_close_matches(k, names, n=1)]
        hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
        raise ConfigError(
            f"unknown {cls.__name__} keys: {sorted(unknown)}{hint} (known: "
            f"{', '.join(sorted(names))})"
        )
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    try:
        return cls(**values)
    except TypeError as exc:  # a missing required field
        raise ConfigError(f"{cls.__name__}: {exc}") from None


def parse_assignment(text: str) -> tuple[str, Any]:
    """Parse a ``--set key=value`` argument; the value is read as JSON, else as a string.

    Examples
    --------
    >>> parse_assignment("score_threshold=0.1")
    ('score_threshold', 0.1)
    >>> parse_assignment("fusion=bayesian")
    ('fusion', 'bayesian')
    >>> parse_assignment("classes=[0, 2]")
    ('classes', [0, 2])
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set expects KEY=VALUE, got {text!r}")
    try:
        value = json.loads(raw)
    except ValueError:
        value = raw.strip()
    return key, value


def load_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a TOML file (``tomllib`` on Python 3.11+, else the ``tomli`` package)."""
    try:
        import tomllib as toml
    except ImportError:  # Python 3.10
        try:
            import tomli as toml  # type: ignore[no-redef,import-not-found,unused-ignore]
        except ImportError:
            raise ConfigError(
                "reading TOML on Python 3.10 needs the 'tomli' package; use --set instead"
            ) from None
    try:
        with open(path, "rb") as fh:
            data: dict[str, Any] = toml.load(fh)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read {path}: {exc}") from None
    return data
