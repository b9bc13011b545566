"""The Python API: a Prob-YOLOX detector that returns ``utrack_core.Detections``.

>>> detector = Detector.from_checkpoint("yolox_nano.pth", classes=["person"])  # doctest: +SKIP
>>> detections = detector.detect([frame_bgr])[0]                              # doctest: +SKIP
>>> for frame, dets in detector.detect_source("vtest.avi", frames=(0, 100)):   # doctest: +SKIP
...     ...
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator, Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
import torch

from .adapter import to_detections
from .calibration import CALIBRATION_KEY, CovarianceCalibration
from .checkpoint import Checkpoint, build_from_checkpoint, load_checkpoint
from .classes import resolve_classes
from .config import ModelConfig, PostprocessConfig, config_from_mapping
from .errors import ConfigError
from .letterbox import letterbox_batch
from .models.yolox import MAX_STRIDE, YOLOX
from .postprocess import ImageResult, postprocess

if TYPE_CHECKING:
    from utrack_core import Detections

__all__ = ["Detector", "resolve_device"]

logger = logging.getLogger(__name__)

Image = npt.NDArray[np.uint8]


def resolve_device(device: str | torch.device | None) -> torch.device:
    """``None`` or ``"auto"``: CUDA when available, else CPU."""
    if device is None or device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        resolved = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ConfigError(f"invalid device {device!r}: {exc}") from None
    if resolved.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device {device!r} requested but CUDA is not available")
    return resolved


def _input_size(size: int | tuple[int, int]) -> tuple[int, int]:
    values = [size, size] if isinstance(size, int) else [int(v) for v in size]
    if len(values) != 2 or any(v <= 0 or v % MAX_STRIDE for v in values):
        raise ConfigError(
            f"input_size must be a positive multiple of {MAX_STRIDE} (or a (height, width) "
            f"pair of them), got {size!r}"
        )
    return values[0], values[1]


class Detector:
    """Letterbox, network, post-processing and the ``Detections`` adapter, on one device.

    Parameters
    ----------
    model : YOLOX
        Network with loaded weights (put in eval mode and moved to `device`).
    input_size : int or (int, int), optional
        Network input (height, width), multiples of 32; default the model's test size.
    postprocess : PostprocessConfig, optional
        Thresholds and methods.
    class_names : sequence of str, optional
        Names in id order (for ``classes`` given by name).
    device : str or torch.device, optional
        ``"cpu"``, ``"cuda"``, ``"cuda:1"``; default CUDA when available.
    model_config : ModelConfig, optional
        Recorded for provenance (the default input size comes from it).
    """

    def __init__(
        self,
        model: YOLOX,
        *,
        input_size: int | tuple[int, int] | None = None,
        postprocess: PostprocessConfig | None = None,
        class_names: Sequence[str] | None = None,
        device: str | torch.device | None = None,
        model_config: ModelConfig | None = None,
    ) -> None:
        self.device = resolve_device(device)
        self.model = model.eval().to(self.device)
        self.model_config = model_config
        default = model_config.test_size if model_config is not None else (640, 640)
        self.input_size = _input_size(default if input_size is None else input_size)
        self.postprocess_config = PostprocessConfig() if postprocess is None else postprocess
        self.class_names = None if class_names is None else tuple(class_names)
        classes = self.postprocess_config.classes
        if classes is not None and max(classes) >= model.head.num_classes:
            raise ConfigError(
                f"classes {list(classes)} out of range for a {model.head.num_classes}-class model"
            )

    @classmethod
    def from_checkpoint(
        cls,
        checkpoint: Checkpoint | str | os.PathLike[str],
        *,
        classes: Sequence[str | int] | None = None,
        input_size: int | tuple[int, int] | None = None,
        postprocess: PostprocessConfig | None = None,
        device: str | torch.device | None = None,
        fuse: bool = True,
    ) -> Detector:
        """Build a detector from a checkpoint file (loaded with :func:`load_checkpoint`).

        Parameters
        ----------
        checkpoint : Checkpoint or path
            Official YOLOX ``.pth`` or a probyolox checkpoint.
        classes : sequence of str or int, optional
            Restrict to these classes (names need class names in the checkpoint); this
            overrides ``postprocess.classes``.
        input_size, postprocess, device
            As for :class:`Detector`.
        fuse : bool
            Fold batch norms into convolutions (faster; same outputs up to float rounding).

        Notes
        -----
        A checkpoint with a stored covariance calibration
        (``metadata["covariance_calibration"]``, :mod:`probyolox.calibration`) has it
        applied to every output covariance unless ``postprocess.calibration == "none"`` or
        ``postprocess.covariance_scale`` is set explicitly.
        """
        ckpt = checkpoint if isinstance(checkpoint, Checkpoint) else load_checkpoint(checkpoint)
        model = build_from_checkpoint(ckpt)
        if fuse:
            model.fuse()
        config = PostprocessConfig() if postprocess is None else postprocess
        stored = ckpt.metadata.get(CALIBRATION_KEY)
        if config.calibration == "checkpoint" and config.covariance_scale is None and stored:
            where = str(ckpt.path) if ckpt.path is not None else "checkpoint"
            scale = CovarianceCalibration.from_mapping(stored, where).scale
            config = config_from_mapping(
                PostprocessConfig, {**config.to_dict(), "covariance_scale": list(scale)}
            )
        if classes is not None:
            ids = resolve_classes(classes, ckpt.class_names, ckpt.model_config.num_classes)
            config = config_from_mapping(PostprocessConfig, {**config.to_dict(), "classes": ids})
        return cls(
            model,
            input_size=input_size,
            postprocess=config,
            class_names=ckpt.class_names,
            device=device,
            model_config=ckpt.model_config,
        )

    @torch.inference_mode()
    def predict(self, images: Sequence[Image], *, color_order: str = "bgr") -> list[ImageResult]:
        """Run on a batch and return torch-side results (original-image pixels).

        Parameters
        ----------
        images : sequence of ndarray of uint8, shape (h, w, 3)
            Images (sizes may differ), BGR unless `color_order` says ``"rgb"``.
        """
        if len(images) == 0:
            return []
        batch, geometries = letterbox_batch(
            images, self.input_size, color_order=color_order, device=self.device
        )
        output = self.model(batch)
        return postprocess(output, geometries, self.postprocess_config)

    def detect(
        self, images: Sequence[Image] | Image, *, color_order: str = "bgr"
    ) -> list[Detections]:
        """Detect objects in one image or a batch.

        Parameters
        ----------
        images : ndarray of uint8, shape (h, w, 3), or a sequence of them
            BGR (OpenCV order) unless ``color_order="rgb"``.

        Returns
        -------
        list of Detections
            One per image: boxes xyxy in continuous pixel coordinates of that image
            (origin at the top-left corner), covariances (N, 4, 4) in pixels squared,
            scores descending.
        """
        if isinstance(images, np.ndarray) and images.ndim == 3:
            images = [images]
        return [to_detections(r) for r in self.predict(list(images), color_order=color_order)]

    def detect_frames(
        self, frames: Iterable[tuple[int, Image]], *, batch_size: int = 1
    ) -> Iterator[tuple[int, Detections]]:
        """Detect over a stream of ``(frame_index, image)`` pairs, `batch_size` at a time."""
        if batch_size < 1:
            raise ConfigError(f"batch_size must be >= 1, got {batch_size}")
        pending: list[tuple[int, Image]] = []
        for item in frames:
            pending.append(item)
            if len(pending) == batch_size:
                yield from zip(
                    (i for i, _ in pending), self.detect([im for _, im in pending]), strict=True
                )
                pending = []
        if pending:
            yield from zip(
                (i for i, _ in pending), self.detect([im for _, im in pending]), strict=True
            )

    def detect_source(
        self,
        source: str | os.PathLike[str],
        *,
        frames: tuple[int | None, int | None] | None = None,
        batch_size: int = 1,
    ) -> Iterator[tuple[int, Detections]]:
        """Detect over a video file or an image folder.

        Parameters
        ----------
        source : str or PathLike
            A video (read with OpenCV) or a folder of images (sorted by name).
        frames : (start, stop), optional
            0-based frame positions, ``stop`` exclusive (``None`` = open end).
        batch_size : int
            Frames per network call.

        Yields
        ------
        frame : int
            1-based frame number (MOTChallenge convention: position + 1).
        detections : Detections
        """
        from .sources import open_source

        start, stop = frames if frames is not None else (None, None)
        with open_source(source) as src:
            stream = ((i + 1, image) for i, image in src.frames(start, stop))
            yield from self.detect_frames(stream, batch_size=batch_size)
