"""Loading and saving checkpoints safely, and fitting their weights to a model.

All checkpoint reading goes through :func:`load_checkpoint`, which calls
``torch.load(weights_only=True)``: a file that holds arbitrary Python objects is refused, never
unpickled. Accepted layouts:

* the official YOLOX ``.pth``: ``{"model": state_dict, ...}`` (other entries such as
  ``optimizer`` or ``start_epoch`` are ignored);
* ours: the same plus ``"probyolox": {"format_version", "model_config", "class_names", ...}``
  (written by :func:`save_checkpoint` and ``probyolox convert-onnx``);
* a bare state dict (every value a tensor).

A state dict saved from ``DataParallel`` (every key prefixed ``module.``) is unwrapped.
Without our metadata the architecture is inferred from the tensor shapes
(:func:`infer_model_config`).
"""

from __future__ import annotations

import logging
import os
import pickle
import re
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from .config import MODEL_PRESETS, ModelConfig, config_from_mapping
from .errors import CheckpointError, ConfigError
from .models.darknet import backbone_depth
from .models.pafpn import neck_depth
from .models.yolox import YOLOX, build_model

__all__ = [
    "CHECKPOINT_FORMAT_VERSION",
    "NEW_HEAD_PREFIX",
    "Checkpoint",
    "LoadReport",
    "build_from_checkpoint",
    "infer_model_config",
    "load_checkpoint",
    "load_weights",
    "save_checkpoint",
]

logger = logging.getLogger(__name__)

#: Version of the ``"probyolox"`` metadata block we write.
CHECKPOINT_FORMAT_VERSION = 1
#: State-dict prefix of the Prob-YOLOX branch that official checkpoints lack.
NEW_HEAD_PREFIX = "head.logvar_preds."
_CLS_PREFIX = "head.cls_preds."
_META_KEY = "probyolox"
_STEM_KEY = "backbone.backbone.stem.conv.conv.weight"
_HEAD_STEM_KEY = "head.stems.0.conv.weight"
_CLS_KEY = "head.cls_preds.0.weight"
_LEGACY_MAGIC = b"\x80\x02"  # torch.save(_use_new_zipfile_serialization=False) / torch < 1.6
_MAX_LISTED = 8


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint.

    Attributes
    ----------
    state_dict : dict of str to Tensor
        Weights on the CPU, official key names.
    model_config : ModelConfig
        Architecture (from our metadata, else inferred from the shapes).
    class_names : tuple of str or None
        Class names in class-id order, when the checkpoint records them.
    metadata : dict
        Our ``"probyolox"`` block (empty for official checkpoints).
    path : Path or None
        Where it was read from.
    """

    state_dict: dict[str, Tensor]
    model_config: ModelConfig
    class_names: tuple[str, ...] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None


@dataclass(frozen=True)
class LoadReport:
    """What :func:`load_weights` did besides copying matching tensors.

    Attributes
    ----------
    initialized : tuple of str
        Keys absent from the checkpoint and freshly initialised (the new head).
    dropped : tuple of str
        Checkpoint keys discarded because the class count changed (``cls_preds``).
    """

    initialized: tuple[str, ...] = ()
    dropped: tuple[str, ...] = ()


def _listing(keys: list[str]) -> str:
    shown = ", ".join(keys[:_MAX_LISTED])
    return shown + (f", ... ({len(keys)} in all)" if len(keys) > _MAX_LISTED else "")


def _check_file_format(path: Path) -> None:
    with path.open("rb") as fh:
        head = fh.read(8)
    if zipfile.is_zipfile(path) or head.startswith(_LEGACY_MAGIC):
        return
    hint = ""
    if path.suffix.lower() == ".onnx" or head[:1] == b"\x08":
        hint = (
            " It looks like an ONNX model: convert it first with "
            f"`probyolox convert-onnx {path} --output model.pth`."
        )
    raise CheckpointError(
        f"{path} is not a PyTorch checkpoint (neither a torch.save zip archive nor the "
        f"legacy format; first bytes {head!r}).{hint}"
    )


def _torch_load(path: Path) -> Any:
    _check_file_format(path)
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise CheckpointError(
            f"{path} holds Python objects other than tensors and plain containers, and "
            "probyolox only loads checkpoints with torch.load(weights_only=True). If you "
            "trust the file, re-save its weights: torch.save({'model': model.state_dict()}, "
            f"path). (torch said: {first})"
        ) from None
    except (RuntimeError, EOFError, OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise CheckpointError(
            f"{path} could not be read as a PyTorch checkpoint (corrupt or truncated?): "
            f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        ) from None


def _extract_state_dict(obj: Any, path: Path) -> dict[str, Tensor]:
    if isinstance(obj, Mapping) and "model" in obj and isinstance(obj["model"], Mapping):
        raw = obj["model"]
    elif isinstance(obj, Mapping) and obj and all(isinstance(v, Tensor) for v in obj.values()):
        raw = obj
    else:
        found = sorted(map(str, obj)) if isinstance(obj, Mapping) else type(obj).__name__
        raise CheckpointError(
            f"{path} is a PyTorch file but not a model checkpoint: expected a mapping with a "
            f"'model' state dict (the official YOLOX layout) or a bare state dict; found {found}"
        )
    state: dict[str, Tensor] = {}
    for key, value in raw.items():
        if not isinstance(key, str) or not isinstance(value, Tensor):
            raise CheckpointError(
                f"{path}: state dict entry {key!r} is a {type(value).__name__}, not a tensor"
            )
        state[key] = value
    if state and all(k.startswith("module.") for k in state):
        logger.info("%s: removing the DataParallel 'module.' prefix", path)
        state = {k.removeprefix("module."): v for k, v in state.items()}
    return state


def _count_blocks(state: Mapping[str, Tensor], prefix: str) -> int:
    pattern = re.compile(re.escape(prefix) + r"(\d+)\.")
    return len({m.group(1) for k in state if (m := pattern.match(k))})


def infer_model_config(state_dict: Mapping[str, Tensor]) -> ModelConfig:
    """Infer the architecture of a YOLOX state dict from its tensor shapes.

    Parameters
    ----------
    state_dict : mapping of str to Tensor
        Official key names.

    Returns
    -------
    ModelConfig
        The official size that matches (with the checkpoint's class count), else a custom
        configuration with ``depth = blocks / 3`` and ``width = head channels / 256``.

    Raises
    ------
    CheckpointError
        When the keys are not those of a YOLOX model.
    """
    missing = [k for k in (_STEM_KEY, _HEAD_STEM_KEY, _CLS_KEY) if k not in state_dict]
    if missing:
        sample = _listing(sorted(state_dict)[:_MAX_LISTED])
        raise CheckpointError(
            f"not a YOLOX state dict: missing {missing} (first keys found: {sample or 'none'})"
        )
    stem_channels = int(state_dict[_STEM_KEY].shape[0])
    hidden = int(state_dict[_HEAD_STEM_KEY].shape[0])
    num_classes = int(state_dict[_CLS_KEY].shape[0])
    depthwise = "backbone.backbone.dark2.0.dconv.conv.weight" in state_dict
    n_backbone = _count_blocks(state_dict, "backbone.backbone.dark2.1.m.")
    n_neck = _count_blocks(state_dict, "backbone.C3_p4.m.")
    for name, preset in MODEL_PRESETS.items():
        depth, width = preset["depth"], preset["width"]
        if (
            int(64 * width) == stem_channels
            and int(256 * width) == hidden
            and preset["depthwise"] == depthwise
            and backbone_depth(depth) == n_backbone
            and neck_depth(depth) == n_neck
        ):
            return ModelConfig.preset(name, num_classes=num_classes)
    if n_neck == n_backbone:
        depth = n_backbone / 3
    elif n_neck == 0 and n_backbone == 1:
        depth = 0.1
    else:
        raise CheckpointError(
            f"cannot infer the depth multiplier: {n_backbone} bottleneck(s) in dark2 but "
            f"{n_neck} in C3_p4; build the model with an explicit ModelConfig"
        )
    logger.info(
        "checkpoint matches no official size; using depth %.4g, width %.4g", depth, hidden / 256
    )
    return ModelConfig(
        depth=depth, width=hidden / 256, depthwise=depthwise, num_classes=num_classes
    )


def load_checkpoint(path: str | os.PathLike[str]) -> Checkpoint:
    """Read a checkpoint safely (``torch.load(weights_only=True)``).

    Parameters
    ----------
    path : str or PathLike
        An official YOLOX ``.pth``, a checkpoint written by probyolox, or a bare state dict;
        or the name of a checkpoint bundled with the package (``"pets09-person"``, see
        :mod:`probyolox.weights`) when no such file exists.

    Returns
    -------
    Checkpoint
        State dict on the CPU, architecture, class names and our metadata.

    Raises
    ------
    FileNotFoundError
        If `path` does not exist.
    CheckpointError
        If the file is not a PyTorch checkpoint, holds arbitrary Python objects, has no
        model state dict, or its keys are not a YOLOX model's. The message says what was
        found and what to do.
    """
    path = Path(path)
    if not path.is_file():
        from .weights import BUNDLED_CHECKPOINTS, bundled_checkpoint_path

        bundled = bundled_checkpoint_path(str(path))  # a bundled name such as "pets09-person"
        if bundled is None:
            raise FileNotFoundError(
                f"checkpoint {path} does not exist or is not a file (bundled checkpoints: "
                f"{', '.join(BUNDLED_CHECKPOINTS)})"
            )
        path = bundled
    obj = _torch_load(path)
    state = _extract_state_dict(obj, path)
    meta_raw = obj.get(_META_KEY) if isinstance(obj, Mapping) else None
    metadata = dict(meta_raw) if isinstance(meta_raw, Mapping) else {}
    class_names = None
    try:
        if "model_config" in metadata:
            model_config = config_from_mapping(ModelConfig, metadata["model_config"])
        else:
            model_config = infer_model_config(state)
    except (ConfigError, CheckpointError) as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    names = metadata.get("class_names")
    if names is not None:
        if not isinstance(names, (list, tuple)) or not all(isinstance(n, str) for n in names):
            raise CheckpointError(f"{path}: metadata class_names must be a list of str")
        class_names = tuple(names)
        if len(class_names) != model_config.num_classes:
            raise CheckpointError(
                f"{path}: {len(class_names)} class names for {model_config.num_classes} classes"
            )
    return Checkpoint(state, model_config, class_names, metadata, path)


def load_weights(model: YOLOX, state_dict: Mapping[str, Tensor]) -> LoadReport:
    """Copy a checkpoint's weights into `model`, tolerating exactly two differences.

    * The Prob-YOLOX branch (``head.logvar_preds.*``) may be absent: it keeps its
      initialisation (constant log-variance), reported in ``initialized``.
    * A different class count: ``head.cls_preds.*`` are dropped (and re-initialised),
      reported in ``dropped`` and logged as a warning.

    Anything else (a key the model lacks, a model key the checkpoint lacks, a shape
    mismatch) raises :class:`~probyolox.errors.CheckpointError` naming the keys.

    Parameters
    ----------
    model : YOLOX
        Target network (modified in place).
    state_dict : mapping of str to Tensor
        Official key names.

    Returns
    -------
    LoadReport
    """
    expected = model.state_dict()
    provided = dict(state_dict)
    dropped: list[str] = []
    cls_keys = sorted(k for k in provided if k.startswith(_CLS_PREFIX))
    if any(k in expected and provided[k].shape != expected[k].shape for k in cls_keys):
        n_ckpt = int(provided[_CLS_KEY].shape[0]) if _CLS_KEY in provided else "?"
        logger.warning(
            "checkpoint has %s classes, the model %d: dropping head.cls_preds (re-initialised)",
            n_ckpt,
            model.head.num_classes,
        )
        for key in cls_keys:
            del provided[key]
        dropped = cls_keys
        model.head.initialize_cls_preds()
    missing = [k for k in expected if k not in provided]
    tolerated = [
        k
        for k in missing
        if k.startswith(NEW_HEAD_PREFIX) or (dropped and k.startswith(_CLS_PREFIX))
    ]
    missing = [k for k in missing if k not in tolerated]
    unexpected = [k for k in provided if k not in expected]
    mismatched = [
        f"{k} {tuple(provided[k].shape)} vs model {tuple(expected[k].shape)}"
        for k in provided
        if k in expected and provided[k].shape != expected[k].shape
    ]
    if missing or unexpected or mismatched:
        parts = []
        if mismatched:
            parts.append(f"shape mismatches: {_listing(mismatched)}")
        if missing:
            parts.append(f"missing from the checkpoint: {_listing(missing)}")
        if unexpected:
            parts.append(f"not in the model: {_listing(unexpected)}")
        hint = ""
        try:
            guess = infer_model_config(state_dict)
            name = guess.preset_name()
            hint = (
                f" The checkpoint looks like {'YOLOX-' + name if name else 'a custom YOLOX'} "
                f"(depth {guess.depth}, width {guess.width}, depthwise {guess.depthwise}, "
                f"{guess.num_classes} classes); build the model with that configuration "
                "(probyolox.build_from_checkpoint does it for you)."
            )
        except CheckpointError:
            pass
        raise CheckpointError(
            "checkpoint weights do not fit the model; " + "; ".join(parts) + "." + hint
        )
    model.load_state_dict(provided, strict=False)
    initialized = tuple(k for k in tolerated if k.startswith(NEW_HEAD_PREFIX))
    if initialized:
        logger.info(
            "checkpoint has no %s*: using the initial constant log-variance", NEW_HEAD_PREFIX
        )
    return LoadReport(initialized=initialized, dropped=tuple(dropped))


def build_from_checkpoint(
    checkpoint: Checkpoint | str | os.PathLike[str], *, num_classes: int | None = None
) -> YOLOX:
    """Build the checkpoint's architecture and load its weights (eval mode).

    Parameters
    ----------
    checkpoint : Checkpoint or path
        A loaded checkpoint or a path for :func:`load_checkpoint`.
    num_classes : int, optional
        Override the class count (``cls_preds`` are then re-initialised).
    """
    ckpt = checkpoint if isinstance(checkpoint, Checkpoint) else load_checkpoint(checkpoint)
    config = ckpt.model_config
    if num_classes is not None and num_classes != config.num_classes:
        config = config_from_mapping(ModelConfig, {**config.to_dict(), "num_classes": num_classes})
    model = build_model(config)
    load_weights(model, ckpt.state_dict)
    return model.eval()


def save_checkpoint(
    path: str | os.PathLike[str],
    state_dict: Mapping[str, Tensor],
    *,
    model_config: ModelConfig,
    class_names: tuple[str, ...] | list[str] | None = None,
    metadata: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``{"model": state_dict, "probyolox": {...}}`` atomically.

    The file loads with ``torch.load(weights_only=True)`` and, through its ``"model"``
    entry, wherever an official YOLOX checkpoint does.

    Parameters
    ----------
    path : str or PathLike
        Destination (replaced atomically).
    state_dict : mapping of str to Tensor
        Weights (official key names).
    model_config : ModelConfig
        Architecture, stored so that loading needs no inference.
    class_names : sequence of str, optional
        Class names in id order.
    metadata : mapping, optional
        Extra JSON-like entries (str, numbers, lists, dicts) for the ``"probyolox"`` block.

    Returns
    -------
    Path
    """
    path = Path(path)
    if class_names is not None and len(class_names) != model_config.num_classes:
        raise ValueError(
            f"got {len(class_names)} class names for {model_config.num_classes} classes"
        )
    meta: dict[str, Any] = dict(metadata or {})
    meta.update(
        format_version=CHECKPOINT_FORMAT_VERSION,
        model_config=model_config.to_dict(),
        class_names=None if class_names is None else list(class_names),
    )
    payload = {
        "model": {k: v.detach().cpu().contiguous() for k, v in state_dict.items()},
        _META_KEY: meta,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(payload, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
