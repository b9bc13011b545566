"""probyolox: Prob-YOLOX, a YOLOX detector that emits box covariances (SPEC section 8).

The network is a pure-torch YOLOX in the official module layout (checkpoints of
Megvii-BaseDetection/YOLOX load unchanged) plus a per-level log-variance head; the
post-processing turns the Gaussian deltas into Gaussians over xyxy pixels, clusters and
fuses them, and hands ``utrack_core.Detections`` to the trackers. ``probyolox`` imports
``utrack_core``; the core never imports ``probyolox`` (or torch).
"""

from __future__ import annotations

from typing import Any

from ._version import __version__
from .errors import TORCH_MISSING, CheckpointError, ConfigError, ProbYOLOXError, SourceError

try:
    import torch as _torch  # noqa: F401
except ImportError:
    _HAS_TORCH = False
else:
    _HAS_TORCH = True

if _HAS_TORCH:
    from .adapter import to_detections
    from .boxdist import box_moments_closed_form, box_moments_monte_carlo, decode_boxes
    from .checkpoint import (
        Checkpoint,
        LoadReport,
        build_from_checkpoint,
        infer_model_config,
        load_checkpoint,
        load_weights,
        save_checkpoint,
    )
    from .classes import COCO_CLASSES, resolve_classes
    from .config import (
        MODEL_PRESETS,
        ModelConfig,
        PostprocessConfig,
        config_from_mapping,
    )
    from .detector import Detector
    from .fusion import fuse_bayesian, fuse_ifci
    from .letterbox import LetterboxGeometry, letterbox, letterbox_batch, letterbox_geometry
    from .losses import energy_score_loss, sample_iou_loss
    from .models import YOLOX, HeadOutput, build_model
    from .nms import batched_nms, box_iou, nms
    from .postprocess import ImageResult, postprocess
else:
    # Without torch the package still imports, so that ``probyolox.cli`` (the console
    # script) can print the install hint as one line; any torch-backed name raises it.
    def _needs_torch(name: str) -> Any:
        if name in __all__:
            raise ImportError(TORCH_MISSING)
        raise AttributeError(f"module 'probyolox' has no attribute {name!r}")

    globals()["__getattr__"] = _needs_torch  # hidden from mypy: with torch, names are real

__all__ = [
    "COCO_CLASSES",
    "MODEL_PRESETS",
    "YOLOX",
    "Checkpoint",
    "CheckpointError",
    "ConfigError",
    "Detector",
    "HeadOutput",
    "ImageResult",
    "LetterboxGeometry",
    "LoadReport",
    "ModelConfig",
    "PostprocessConfig",
    "ProbYOLOXError",
    "SourceError",
    "__version__",
    "batched_nms",
    "box_iou",
    "box_moments_closed_form",
    "box_moments_monte_carlo",
    "build_from_checkpoint",
    "build_model",
    "config_from_mapping",
    "decode_boxes",
    "energy_score_loss",
    "fuse_bayesian",
    "fuse_ifci",
    "infer_model_config",
    "letterbox",
    "letterbox_batch",
    "letterbox_geometry",
    "load_checkpoint",
    "load_weights",
    "nms",
    "postprocess",
    "resolve_classes",
    "sample_iou_loss",
    "save_checkpoint",
    "to_detections",
]
