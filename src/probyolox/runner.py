"""Streaming, resumable, deterministic detection over a video or an image folder.

:func:`run_detection` is what ``probyolox detect`` runs. Memory stays bounded: frames are
decoded, detected and appended to ``OUTPUT.partial`` one batch at a time, and the final file
is streamed from there through ``utrack_core.io.write_detections`` (an atomic write).

Determinism and resuming: batches are aligned to the first requested frame
(``start + k * batch_size``), so a resumed run feeds the network exactly the batches an
uninterrupted run would, and Monte-Carlo draws are seeded per image. On the same machine,
torch version, device and thread count the output is byte-identical whether or not the run
was interrupted. Settings that change the result (checkpoint weights, configs, input size,
batch size, device, source, frame range, versions) are recorded in the ``.partial`` header;
resuming with different settings is refused. The CPU thread count is not among them: it may
change the last bits of float results, never which boxes are found, so a resume with another
``--threads`` is allowed (before #19 it was refused).
"""

from __future__ import annotations

import hashlib
import itertools
import logging
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from . import __version__
from .detector import Detector
from .errors import SourceError
from .partial import PartialFile
from .sources import open_source

__all__ = ["PARTIAL_SUFFIX", "RunSummary", "run_detection", "weights_digest"]

logger = logging.getLogger(__name__)

#: Suffix of the resume file written next to the output.
PARTIAL_SUFFIX = ".partial"

ProgressCallback = Callable[[int, "int | None"], None]


@dataclass(frozen=True)
class RunSummary:
    """What a run did.

    Attributes
    ----------
    output : Path
        The detection file.
    frames : int
        Frames in the output.
    resumed_frames : int
        Frames taken from an earlier, interrupted run.
    detections : int
        Detections written.
    """

    output: Path
    frames: int
    resumed_frames: int
    detections: int


def weights_digest(model: torch.nn.Module) -> str:
    """SHA-256 over the model's state dict (names, dtypes, shapes, bytes), hex."""
    digest = hashlib.sha256()
    for name, tensor in model.state_dict().items():
        t = tensor.detach().cpu().contiguous()
        digest.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        digest.update(
            t.numpy().tobytes() if t.dtype != torch.bfloat16 else t.float().numpy().tobytes()
        )
    return digest.hexdigest()


def _fingerprint(
    detector: Detector,
    source_identity: Mapping[str, Any],
    start: int,
    stop: int | None,
    batch_size: int,
) -> dict[str, Any]:
    return {
        "probyolox": __version__,
        "torch": torch.__version__,
        "weights_sha256": weights_digest(detector.model),
        "model_config": None if detector.model_config is None else detector.model_config.to_dict(),
        "postprocess": detector.postprocess_config.to_dict(),
        "input_size": list(detector.input_size),
        "device": str(detector.device),
        "batch_size": batch_size,
        "source": dict(source_identity),
        "frames": [start, stop],
    }


def run_detection(
    detector: Detector,
    source: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    frames: tuple[int, int | None] | None = None,
    batch_size: int = 1,
    restart: bool = False,
    overwrite: bool = False,
    progress: ProgressCallback | None = None,
) -> RunSummary:
    """Detect over `source` and write a detection file (with covariances) to `output`.

    Parameters
    ----------
    detector : Detector
        The detector.
    source : str or PathLike
        Video file or image folder.
    output : str or PathLike
        Detection file in the project's format (``utrack_core.io.write_detections``).
    frames : (int, int or None), optional
        0-based ``(start, stop)`` positions, stop exclusive; default all frames. Output
        frames are numbered ``position + 1``.
    batch_size : int
        Frames per network call (part of the resume fingerprint).
    restart : bool
        Ignore and replace an existing ``OUTPUT.partial``.
    overwrite : bool
        Replace an existing complete `output`.
    progress : callable, optional
        Called as ``progress(done, total)`` after each batch (``total`` may be ``None``).

    Returns
    -------
    RunSummary

    Raises
    ------
    FileExistsError
        If `output` exists, no partial run is pending and `overwrite` is false.
    PartialMismatchError
        If ``OUTPUT.partial`` was written with other settings (and `restart` is false).
    """
    from utrack_core.io import write_detections

    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    output = Path(output)
    partial_path = output.with_name(output.name + PARTIAL_SUFFIX)
    if output.exists() and not partial_path.exists() and not overwrite:
        raise FileExistsError(f"{output} exists; pass --overwrite to replace it")
    start, stop = frames if frames is not None else (0, None)
    with open_source(source) as src:
        known = len(src)  # 0 when the container does not say
        if known and (start >= known or (stop is not None and stop > known)):
            last = known if stop is None else stop
            raise SourceError(
                f"frames {start + 1}-{last} are not all in {source}, which has frames "
                f"1-{known}; choose frames inside that range"
            )
        end = (known or None) if stop is None else (min(stop, known) if known else stop)
        total = None if end is None else max(end - start, 0)
        partial = PartialFile(
            partial_path,
            _fingerprint(detector, src.identity(), start, stop, batch_size),
            restart=restart,
        )
        done = len(partial.frames)
        resumed = done - done % batch_size  # realign on a batch boundary
        if resumed != done:
            partial.truncate_to(resumed)
        if resumed:
            logger.info("resuming %s after %d completed frame(s)", output, resumed)
        if progress is not None:
            progress(resumed, total)
        written = resumed
        stream = src.frames(start + resumed, stop)
        while chunk := list(itertools.islice(stream, batch_size)):
            detections = detector.detect([image for _, image in chunk])
            partial.append(
                [(position + 1, d) for (position, _), d in zip(chunk, detections, strict=True)]
            )
            written += len(chunk)
            if progress is not None:
                progress(written, total)
    count = 0

    def pairs() -> Any:
        nonlocal count
        for frame, dets in partial.records():
            count += len(dets)
            yield frame, dets

    write_detections(output, pairs())
    partial.remove()
    return RunSummary(output=output, frames=written, resumed_frames=resumed, detections=count)
