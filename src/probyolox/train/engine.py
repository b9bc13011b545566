"""The training loop: a YOLOX ``Trainer`` for Prob-YOLOX, single process or ``torchrun``.

One iteration: letterboxed batch -> network (train mode; batch norms frozen unless
``freeze_bn=False``) -> :class:`~probyolox.train.loss.ProbYOLOXCriterion` -> SGD step at
the learning rate of :func:`~probyolox.train.optim.yolox_warm_cos_lr` -> EMA update. Under
``torchrun`` the model is wrapped in ``DistributedDataParallel``; every process takes its
slice of each global batch (:class:`~probyolox.train.data.EpochBatchSampler`) and the loss
is normalised by the positives of all processes, so W processes compute the gradient one
process would compute on the joined batch.

Checkpoints (rank 0, ``output_dir``): ``last.pt`` after every epoch and
``epoch_<N>.pt`` every ``checkpoint_interval`` epochs. Each is a regular probyolox
checkpoint whose ``model`` entry holds the EMA weights (what YOLOX saves, and what
``probyolox detect`` uses); the raw weights, the optimiser state and the counters needed to
resume exactly sit in the metadata block (``train_state``), read back through
:func:`probyolox.load_checkpoint` like everything else. At the end ``model.pt`` holds the
EMA weights alone. ``train_log.jsonl`` records the averaged loss terms every
``log_interval`` iterations.

Fine-tuning modes (``TrainConfig.trainable``): ``"variance"`` trains only
``head.logvar_preds`` (the box means, scores and AP stay those of the initial model up to
the variance's effect on the fused mean); ``"head"`` trains the head; ``"neck"`` the PAFPN
neck and the head (the CSPDarknet frozen); ``"all"`` everything.
Modules without trainable parameters are kept in eval mode.
"""

from __future__ import annotations

import json
import logging
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from ..checkpoint import (
    NEW_HEAD_PREFIX,
    Checkpoint,
    load_checkpoint,
    load_weights,
    save_checkpoint,
)
from ..classes import resolve_classes
from ..config import ModelConfig, config_from_mapping
from ..errors import CheckpointError, ConfigError
from ..models.yolox import YOLOX, build_model
from .config import AugmentConfig, LossConfig, TrainConfig
from .data import DetectionDataset, EpochBatchSampler, TrainingSet, collate
from .distributed import DistInfo, reduce_sum
from .loss import LossResult, ProbYOLOXCriterion, noise_seed
from .optim import ModelEMA, build_optimizer, yolox_warm_cos_lr

__all__ = [
    "TRAIN_STATE_KEY",
    "TrainProgress",
    "TrainResult",
    "Trainer",
    "freeze_batchnorm",
    "prepare_model",
    "select_class_weights",
    "set_trainable",
]

logger = logging.getLogger(__name__)

#: Metadata entry of a training checkpoint that holds the resume state.
TRAIN_STATE_KEY = "train_state"
_CLS_PREFIX = "head.cls_preds."
#: The CSPDarknet inside ``YOLOPAFPN`` (frozen by ``trainable="neck"``).
DARKNET_PREFIX = "backbone.backbone."
#: Its Focus stem (frozen by ``freeze_stem``).
STEM_PREFIX = "backbone.backbone.stem."
_TERMS = ("total", "box", "regression", "obj", "cls", "num_fg")


def select_class_weights(
    state_dict: Mapping[str, Tensor], class_ids: Sequence[int]
) -> dict[str, Tensor]:
    """Keep only the rows of `class_ids` in ``head.cls_preds`` (e.g. COCO -> person).

    The returned model scores those classes exactly as the original one did, so a
    one-class fine-tune starts from the pretrained class, not from a fresh layer.
    """
    ids = torch.as_tensor(list(class_ids), dtype=torch.int64)
    out = {}
    for key, value in state_dict.items():
        if key.startswith(_CLS_PREFIX):
            if int(ids.max()) >= value.shape[0]:
                raise ConfigError(
                    f"class id {int(ids.max())} out of range for {key} {tuple(value.shape)}"
                )
            value = value.index_select(0, ids).clone()
        out[key] = value
    return out


def prepare_model(
    init: Checkpoint | str | os.PathLike[str] | None,
    *,
    model_config: ModelConfig | None = None,
    classes: Sequence[str | int] | None = None,
    num_classes: int | None = None,
    class_names: Sequence[str] | None = None,
) -> tuple[YOLOX, ModelConfig, tuple[str, ...] | None, dict[str, Any]]:
    """Build the network to train from a checkpoint (or from scratch).

    Parameters
    ----------
    init : Checkpoint, path, bundled name or None
        Initial weights (official YOLOX ``.pth``, a converted ONNX model, a probyolox
        checkpoint); ``None`` starts from random weights (needs `model_config`).
    model_config : ModelConfig, optional
        Architecture when starting from scratch.
    classes : sequence of str or int, optional
        Keep these classes of the checkpoint (their ``cls_preds`` rows), in id order.
    num_classes : int, optional
        Otherwise: a new class count (``cls_preds`` re-initialised).
    class_names : sequence of str, optional
        Names of the trained classes (default: the checkpoint's, or those kept).

    Returns
    -------
    model : YOLOX
    model_config : ModelConfig
    class_names : tuple of str or None
    provenance : dict
        What the weights came from (for the checkpoint metadata).
    """
    if init is None:
        if model_config is None:
            raise ConfigError("give an initial checkpoint or a model configuration")
        config = model_config
        if num_classes is not None:
            config = config_from_mapping(
                ModelConfig, {**config.to_dict(), "num_classes": num_classes}
            )
        model = build_model(config)
        names = None if class_names is None else tuple(class_names)
        return model, config, names, {"init": "random"}
    ckpt = init if isinstance(init, Checkpoint) else load_checkpoint(init)
    state = ckpt.state_dict
    config = ckpt.model_config
    names = ckpt.class_names
    provenance: dict[str, Any] = {
        "init": str(ckpt.path.name) if ckpt.path is not None else "checkpoint",
        "init_metadata": {
            k: v for k, v in ckpt.metadata.items() if k != TRAIN_STATE_KEY and _plain(v)
        },
    }
    if classes is not None:
        ids = resolve_classes(list(classes), ckpt.class_names, config.num_classes)
        state = select_class_weights(state, ids)
        config = config_from_mapping(ModelConfig, {**config.to_dict(), "num_classes": len(ids)})
        names = None if ckpt.class_names is None else tuple(ckpt.class_names[i] for i in ids)
        provenance["init_classes"] = list(ids)
    elif num_classes is not None and num_classes != config.num_classes:
        config = config_from_mapping(ModelConfig, {**config.to_dict(), "num_classes": num_classes})
        names = None
    if class_names is not None:
        names = tuple(class_names)
    if names is not None and len(names) != config.num_classes:
        raise ConfigError(
            f"{len(names)} class names for the {config.num_classes} classes of the model; keep "
            "classes of the checkpoint (classes=[...], --classes person) or set num_classes"
        )
    model = build_model(config)
    report = load_weights(model, state)
    if report.initialized:
        logger.info("initialised %d tensors of %s*", len(report.initialized), NEW_HEAD_PREFIX)
    return model, config, names, provenance


def _plain(value: Any) -> bool:
    """JSON-like (no tensors), for copying metadata."""
    if isinstance(value, (str, int, float, bool)) or value is None:
        return True
    if isinstance(value, (list, tuple)):
        return all(_plain(v) for v in value)
    if isinstance(value, Mapping):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    return False


def set_trainable(
    model: YOLOX, mode: str, *, variance: bool = True, freeze_stem: bool = False
) -> list[str]:
    """Set ``requires_grad`` for a fine-tuning mode; returns the trainable parameter names.

    Parameters
    ----------
    model : YOLOX
        Modified in place.
    mode : {"variance", "head", "neck", "all"}
        What trains: the log-variance branch, the head, the PAFPN neck and the head (every
        ``backbone.*`` parameter outside the CSPDarknet ``backbone.backbone.*``), or all.
    variance : bool
        Whether the loss trains the log-variance branch (False for the plain YOLOX losses:
        the branch is then frozen in every mode).
    freeze_stem : bool
        Keep the Focus stem (``backbone.backbone.stem.*``, the one convolution that sees the
        raw 0-255 pixels) frozen in mode ``"all"``.
    """
    if mode not in ("variance", "head", "neck", "all"):
        raise ConfigError(
            f"trainable must be 'variance', 'head', 'neck' or 'all', got {mode!r}"
        )
    names = []
    for name, param in model.named_parameters():
        is_var = name.startswith(NEW_HEAD_PREFIX)
        if is_var:
            train = variance
        elif mode == "variance":
            train = False
        elif mode == "head":
            train = name.startswith("head.")
        elif mode == "neck":
            train = not name.startswith(DARKNET_PREFIX)
        else:
            train = not (freeze_stem and name.startswith(STEM_PREFIX))
        param.requires_grad_(train)
        if train:
            names.append(name)
    if not names:
        raise ConfigError(
            f"nothing to train: mode {mode!r} with a loss that does not train the variance"
        )
    return names


def freeze_batchnorm(model: nn.Module, *, all_bn: bool) -> None:
    """Put batch norms in eval mode: all of them, or those without trainable parameters."""
    for module in model.modules():
        if isinstance(module, nn.modules.batchnorm._BatchNorm):
            if all_bn or not any(p.requires_grad for p in module.parameters()):
                module.eval()


@dataclass(frozen=True)
class TrainProgress:
    """Passed to the progress callback after every iteration (rank 0).

    Attributes
    ----------
    epoch, epochs : int
        Current epoch (0-based) and their number.
    iteration, total_iterations : int
        Iterations done (over all epochs) and planned.
    lr : float
        Learning rate of the last step.
    terms : dict of str to float
        Loss terms of the last step.
    elapsed : float
        Seconds since this run (or resume) started.
    """

    epoch: int
    epochs: int
    iteration: int
    total_iterations: int
    lr: float
    terms: dict[str, float]
    elapsed: float


@dataclass(frozen=True)
class TrainResult:
    """What :meth:`Trainer.fit` did.

    Attributes
    ----------
    model_path : Path or None
        ``model.pt`` (EMA weights, no optimiser), rank 0 only.
    last_checkpoint : Path or None
        ``last.pt`` (resumable).
    iterations : int
        Total iterations done.
    seconds : float
        Wall time of this call.
    history : list of dict
        The loss-log records of this call.
    """

    model_path: Path | None
    last_checkpoint: Path | None
    iterations: int
    seconds: float
    history: list[dict[str, Any]]


class Trainer:
    """Fine-tune or train a Prob-YOLOX network.

    Parameters
    ----------
    model : YOLOX
        Network with its initial weights (see :func:`prepare_model`).
    model_config : ModelConfig
        Its architecture (stored in the checkpoints).
    dataset : DetectionDataset
        Training images and boxes (class ids in ``[0, model classes)``).
    output_dir : str or PathLike
        Checkpoints and the loss log.
    config, loss, augment : TrainConfig, LossConfig, AugmentConfig, optional
        Settings (defaults: YOLOX's / the paper's).
    class_names : sequence of str, optional
        Stored in the checkpoints.
    device : str or torch.device
        ``"cpu"``, ``"cuda"`` (``cuda:LOCAL_RANK`` under torchrun).
    dist_info : DistInfo, optional
        From :func:`~probyolox.train.distributed.init_distributed`; default one process.
    metadata : mapping, optional
        Extra JSON-like provenance for the checkpoints (dataset, initial weights, command).
    """

    def __init__(
        self,
        model: YOLOX,
        model_config: ModelConfig,
        dataset: DetectionDataset,
        output_dir: str | os.PathLike[str],
        *,
        config: TrainConfig | None = None,
        loss: LossConfig | None = None,
        augment: AugmentConfig | None = None,
        class_names: Sequence[str] | None = None,
        device: str | torch.device = "cpu",
        dist_info: DistInfo | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> None:
        self.config = TrainConfig() if config is None else config
        self.loss_config = LossConfig() if loss is None else loss
        self.augment = AugmentConfig() if augment is None else augment
        self.dist = DistInfo() if dist_info is None else dist_info
        self.device = torch.device(device)
        self.model_config = model_config
        self.class_names = None if class_names is None else tuple(class_names)
        self.output_dir = Path(output_dir)
        self.metadata = dict(metadata or {})
        if self.config.amp and self.device.type != "cuda":
            raise ConfigError("amp needs a CUDA device")
        names = getattr(dataset, "class_names", None)
        if names is not None and len(names) > model.head.num_classes:
            raise ConfigError(
                f"the dataset has {len(names)} classes but the model {model.head.num_classes}"
            )
        trains_variance = not (
            self.loss_config.regression == "l1" and self.loss_config.box_loss == "iou"
        )
        self.trainable = set_trainable(
            model,
            self.config.trainable,
            variance=trains_variance,
            freeze_stem=self.config.freeze_stem,
        )
        self.model = model.to(self.device)
        self.criterion = ProbYOLOXCriterion(self.loss_config)
        no_aug_from = self.config.epochs - self.config.no_aug_epochs
        self.training_set = TrainingSet(
            dataset,
            self.config.input_size,
            self.augment,
            seed=self.config.seed,
            no_aug_from_epoch=no_aug_from if self.config.no_aug_epochs else None,
        )
        self.sampler = EpochBatchSampler(
            len(dataset),
            self.config.batch_size,
            seed=self.config.seed,
            rank=self.dist.rank,
            world_size=self.dist.world_size,
        )
        self.iters_per_epoch = len(self.sampler)
        self.total_iters = self.iters_per_epoch * self.config.epochs
        self.optimizer = build_optimizer(
            self.model,
            lr=self.config.learning_rate,
            momentum=self.config.momentum,
            weight_decay=self.config.weight_decay,
            nesterov=self.config.nesterov,
            variance_lr_scale=self.config.variance_lr_scale,
            backbone_lr_scale=self.config.backbone_lr_scale,
            neck_lr_scale=self.config.neck_lr_scale,
        )
        ema_decay, ema_ramp = self.config.ema_schedule(self.total_iters)
        self.ema = (
            ModelEMA(self.model, decay=ema_decay, ramp=ema_ramp) if self.config.ema else None
        )
        self.network: nn.Module = self.model
        if self.dist.distributed:
            self.network = nn.parallel.DistributedDataParallel(
                self.model,
                device_ids=[self.device.index] if self.device.type == "cuda" else None,
            )
        self.scaler = torch.amp.GradScaler("cuda") if self.config.amp else None
        self.epoch = 0
        self.iteration = 0
        logger.info(
            "training %d parameter tensors (%s mode), %d iterations per epoch, lr %.3g",
            len(self.trainable),
            self.config.trainable,
            self.iters_per_epoch,
            self.config.learning_rate,
        )

    # -- one step ------------------------------------------------------------------------

    def learning_rate(self, iteration: int) -> float:
        """Learning rate of `iteration` (0-based)."""
        cfg = self.config
        return yolox_warm_cos_lr(
            iteration,
            lr=cfg.learning_rate,
            total_iters=self.total_iters,
            warmup_iters=round(cfg.warmup_epochs * self.iters_per_epoch),
            no_aug_iters=cfg.no_aug_epochs * self.iters_per_epoch,
            warmup_lr=cfg.warmup_lr,
            min_lr_ratio=cfg.min_lr_ratio,
        )

    def _set_modes(self) -> None:
        self.model.train()
        freeze_batchnorm(self.model, all_bn=self.config.freeze_bn)

    def compute_loss(
        self, images: Tensor, targets: Sequence[Tensor], indices: Sequence[int], iteration: int
    ) -> LossResult:
        """Forward pass and loss of one (local) batch; no optimiser step."""
        self._set_modes()
        images = images.to(self.device, non_blocking=True)
        with torch.autocast(device_type=self.device.type, enabled=self.config.amp):
            output = self.network(images)
        seeds = [noise_seed(self.config.seed, iteration, int(i)) for i in indices]
        return self.criterion(
            output,
            [t.to(self.device) for t in targets],
            noise_seeds=seeds,
            reduce_sum=reduce_sum if self.dist.distributed else None,
            world_size=self.dist.world_size,
        )

    def train_step(
        self, images: Tensor, targets: Sequence[Tensor], indices: Sequence[int]
    ) -> tuple[LossResult, float]:
        """One optimiser step at the current iteration; returns the loss and the lr."""
        lr = self.learning_rate(self.iteration)
        for group in self.optimizer.param_groups:
            group["lr"] = lr * group.get("lr_scale", 1.0)
        result = self.compute_loss(images, targets, indices, self.iteration)
        if not torch.isfinite(result.total):
            raise FloatingPointError(
                f"non-finite loss at iteration {self.iteration}: {result.terms}; lower the "
                "learning rate or check the targets"
            )
        self.optimizer.zero_grad(set_to_none=True)
        if self.scaler is not None:
            self.scaler.scale(result.total).backward()  # type: ignore[no-untyped-call]
            if self.config.grad_clip_norm is not None:
                self.scaler.unscale_(self.optimizer)
                self._clip_gradients()
            self.scaler.step(self.optimizer)
            self.scaler.update()
        else:
            result.total.backward()  # type: ignore[no-untyped-call]
            self._clip_gradients()
            self.optimizer.step()
        if self.ema is not None:
            self.ema.update(self.model)
        self.iteration += 1
        return result, lr

    def _clip_gradients(self) -> None:
        """Clip the global gradient norm (``grad_clip_norm``); DDP has averaged them already."""
        if self.config.grad_clip_norm is not None:
            params = [p for g in self.optimizer.param_groups for p in g["params"]]
            nn.utils.clip_grad_norm_(params, self.config.grad_clip_norm)

    # -- checkpoints ---------------------------------------------------------------------

    def _train_metadata(self) -> dict[str, Any]:
        return {
            **self.metadata,
            "train": {
                "config": self.config.to_dict(),
                "loss": self.loss_config.to_dict(),
                "augment": self.augment.to_dict(),
                "epoch": self.epoch,
                "iteration": self.iteration,
                "world_size": self.dist.world_size,
                "torch": str(torch.__version__),
            },
        }

    def _eval_state(self) -> dict[str, Tensor]:
        source = self.ema.ema if self.ema is not None else self.model
        return source.state_dict()

    def save(self, path: str | os.PathLike[str], *, resumable: bool = True) -> Path:
        """Write a checkpoint (EMA weights as ``model``; with the resume state if asked)."""
        metadata = self._train_metadata()
        if resumable:
            metadata[TRAIN_STATE_KEY] = {
                "model": {k: v.detach().cpu() for k, v in self.model.state_dict().items()},
                "optimizer": self.optimizer.state_dict(),
                "ema_updates": self.ema.updates if self.ema is not None else 0,
                "epoch": self.epoch,
                "iteration": self.iteration,
            }
        return save_checkpoint(
            path,
            self._eval_state(),
            model_config=self.model_config,
            class_names=self.class_names,
            metadata=metadata,
        )

    def resume(self, path: str | os.PathLike[str]) -> None:
        """Restore weights, EMA, optimiser and counters from a ``last.pt``."""
        ckpt = load_checkpoint(path)
        state = ckpt.metadata.get(TRAIN_STATE_KEY)
        if not isinstance(state, Mapping):
            raise CheckpointError(f"{path} holds no training state (was it written by a Trainer?)")
        saved = ckpt.metadata.get("train", {})
        for key, current in (
            ("config", self.config.to_dict()),
            ("loss", self.loss_config.to_dict()),
            ("augment", self.augment.to_dict()),
        ):
            old = saved.get(key)
            if old is not None and _normalise(old) != _normalise(current):
                diff = sorted(
                    k for k in current if _normalise(old.get(k)) != _normalise(current[k])
                )
                logger.warning("resuming %s with changed %s settings: %s", path, key, diff)
        self.model.load_state_dict(state["model"])
        if self.ema is not None:
            self.ema.ema.load_state_dict(ckpt.state_dict)
            self.ema.updates = int(state["ema_updates"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.epoch = int(state["epoch"])
        self.iteration = int(state["iteration"])
        logger.info("resumed %s at epoch %d, iteration %d", path, self.epoch, self.iteration)

    # -- the loop ------------------------------------------------------------------------

    def fit(
        self,
        *,
        resume: bool | str | os.PathLike[str] = False,
        progress: Callable[[TrainProgress], None] | None = None,
        max_iterations: int | None = None,
    ) -> TrainResult:
        """Train to ``config.epochs`` (or `max_iterations` more iterations).

        Parameters
        ----------
        resume : bool or path
            ``True``: continue from ``output_dir/last.pt`` when it exists; a path: from that
            checkpoint.
        progress : callable, optional
            Called with a :class:`TrainProgress` after each iteration on rank 0.
        max_iterations : int, optional
            Stop after this many iterations of this call (checkpoints as usual at epoch
            ends; a partial epoch is not checkpointed).

        Returns
        -------
        TrainResult
        """
        last = self.output_dir / "last.pt"
        if resume:
            path = last if resume is True else Path(resume)
            if path.is_file():
                self.resume(path)
            elif resume is not True:
                raise FileNotFoundError(f"cannot resume: {path} does not exist")
        if self.dist.is_main:
            self.output_dir.mkdir(parents=True, exist_ok=True)
        log_path = self.output_dir / "train_log.jsonl"
        loader = torch.utils.data.DataLoader(
            self.training_set,
            batch_sampler=self.sampler,
            collate_fn=collate,
            num_workers=self.config.num_workers,
        )
        history: list[dict[str, Any]] = []
        window: dict[str, float] = dict.fromkeys(_TERMS, 0.0)
        in_window = 0
        start = time.perf_counter()
        done_here = 0
        stop = False
        while self.epoch < self.config.epochs and not stop:
            self.sampler.set_epoch(self.epoch)
            for images, targets, indices in loader:
                result, lr = self.train_step(images, targets, indices)
                done_here += 1
                terms = {"total": float(result.total.detach()), **result.terms}
                for k in _TERMS:
                    window[k] += terms[k]
                in_window += 1
                if self.dist.is_main and (
                    self.iteration % self.config.log_interval == 0
                    or self.iteration % self.iters_per_epoch == 0
                ):
                    record = {
                        "epoch": self.epoch,
                        "iteration": self.iteration,
                        "lr": lr,
                        **{k: window[k] / in_window for k in _TERMS},
                        "seconds": time.perf_counter() - start,
                    }
                    history.append(record)
                    with log_path.open("a", encoding="utf-8") as fh:
                        fh.write(json.dumps(record) + "\n")
                    logger.info(
                        "epoch %d iter %d/%d lr %.3g loss %.4f (box %.4f reg %.4f obj %.4f "
                        "cls %.4f) fg %.1f",
                        self.epoch + 1, self.iteration, self.total_iters, lr,
                        record["total"], record["box"], record["regression"], record["obj"],
                        record["cls"], record["num_fg"],
                    )  # fmt: skip
                    window = dict.fromkeys(_TERMS, 0.0)
                    in_window = 0
                if progress is not None and self.dist.is_main:
                    progress(
                        TrainProgress(
                            self.epoch,
                            self.config.epochs,
                            self.iteration,
                            self.total_iters,
                            lr,
                            terms,
                            time.perf_counter() - start,
                        )
                    )
                if max_iterations is not None and done_here >= max_iterations:
                    stop = True
                    break
            if stop and self.iteration % self.iters_per_epoch:
                break
            self.epoch += 1
            if self.dist.is_main:
                self.save(last)
                if self.epoch % self.config.checkpoint_interval == 0:
                    self.save(self.output_dir / f"epoch_{self.epoch}.pt", resumable=False)
        model_path = None
        if self.dist.is_main:
            model_path = self.save(self.output_dir / "model.pt", resumable=False)
        return TrainResult(
            model_path=model_path,
            last_checkpoint=last if self.dist.is_main and last.exists() else None,
            iterations=self.iteration,
            seconds=time.perf_counter() - start,
            history=history,
        )


def _normalise(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return [_normalise(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _normalise(v) for k, v in value.items()}
    return value
