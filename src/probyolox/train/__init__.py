"""Training Prob-YOLOX: SimOTA, the Energy Score / Sample-IoU criterion, a YOLOX trainer.

See ``docs/training.md``. Nothing here is imported by ``import probyolox``; import
``probyolox.train`` to train. The pieces:

* :mod:`~probyolox.train.simota`: YOLOX's SimOTA label assignment;
* :mod:`~probyolox.train.loss`: :class:`ProbYOLOXCriterion` (BCE, Energy Score, Sample-IoU,
  Gaussian NLL) and the sample-based loss functions;
* :mod:`~probyolox.train.data`: MOTChallenge / COCO / in-memory datasets, seeded
  augmentation, the process-aware batch sampler;
* :mod:`~probyolox.train.optim`: SGD groups, the warm-up + cosine schedule, weight EMA;
* :mod:`~probyolox.train.engine`: :class:`Trainer` (checkpoints, resume, DDP);
* :mod:`~probyolox.train.cli`: ``probyolox train`` / ``python -m probyolox.train``.
"""

from __future__ import annotations

from .config import AugmentConfig, LossConfig, TrainConfig
from .data import (
    COCODataset,
    EpochBatchSampler,
    InMemoryDataset,
    MOTChallengeDataset,
    Sample,
    TrainingSet,
    collate,
)
from .distributed import DistInfo, init_distributed
from .engine import (
    Trainer,
    TrainProgress,
    TrainResult,
    freeze_batchnorm,
    prepare_model,
    select_class_weights,
    set_trainable,
)
from .loss import (
    LossResult,
    ProbYOLOXCriterion,
    encode_deltas,
    energy_score_from_samples,
    gaussian_nll,
    noise_seed,
    sample_iou_from_samples,
)
from .optim import ModelEMA, build_optimizer, yolox_warm_cos_lr
from .simota import SimOTAAssignment, simota_assign

__all__ = [
    "COCODataset",
    "AugmentConfig",
    "DistInfo",
    "EpochBatchSampler",
    "InMemoryDataset",
    "LossConfig",
    "LossResult",
    "MOTChallengeDataset",
    "ModelEMA",
    "ProbYOLOXCriterion",
    "Sample",
    "SimOTAAssignment",
    "TrainConfig",
    "TrainProgress",
    "TrainResult",
    "Trainer",
    "TrainingSet",
    "build_optimizer",
    "collate",
    "encode_deltas",
    "energy_score_from_samples",
    "freeze_batchnorm",
    "gaussian_nll",
    "init_distributed",
    "noise_seed",
    "prepare_model",
    "sample_iou_from_samples",
    "select_class_weights",
    "set_trainable",
    "simota_assign",
    "yolox_warm_cos_lr",
]
