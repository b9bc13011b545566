"""Detection over a folder of sources: one detection file per video or image folder.

``probyolox detect --source DIR`` lands here when ``DIR`` holds videos and/or image folders
(a folder that holds images itself is one sequence, handled by
:func:`~probyolox.runner.run_detection` as before). Every source is one task of
:func:`utrack_core.parallel.run_tasks`, so the folder runs serially, on local worker
processes or on Ray; each worker loads the detector once (a Ray actor per worker) and runs
:func:`~probyolox.runner.run_detection` on the sources it is given, so every file is
written atomically, resumable from its ``.partial`` file, and identical to the file a
run on that source alone writes with the same settings (thread count included: torch's
CPU kernels round differently with other thread counts; ``probyolox detect --workers N``
gives each worker ``max(1, cores // N)`` threads unless ``--threads`` says otherwise).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from utrack_core.parallel import ParallelConfig, Task, TaskResult, run_tasks
from utrack_core.viz.media import IMAGE_EXTENSIONS, VIDEO_EXTENSIONS

from .config import PostprocessConfig
from .detector import Detector
from .errors import SourceError
from .runner import PARTIAL_SUFFIX, run_detection

__all__ = [
    "VIDEO_EXTENSIONS",
    "DetectorRecipe",
    "FolderSources",
    "detect_folder",
    "find_sources",
    "holds_images",
    "is_finished",
]


def holds_images(folder: str | os.PathLike[str]) -> bool:
    """Whether `folder` directly holds image files (then it is one sequence)."""
    return any(p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS for p in Path(folder).iterdir())


@dataclass(frozen=True)
class FolderSources:
    """The sources found in a folder.

    Attributes
    ----------
    sources : list of (str, Path)
        ``(name, path)`` in name order; the detection file is ``<name>.txt``
        (a video's stem, an image folder's name).
    ignored : list of Path
        Entries that are neither videos nor folders of images (reported, not read).
    """

    sources: list[tuple[str, Path]]
    ignored: list[Path]


def find_sources(folder: str | os.PathLike[str]) -> FolderSources:
    """List the videos and image folders directly inside `folder`.

    Raises
    ------
    SourceError
        If there is no source, or two sources would write the same ``<name>.txt``.
    """
    root = Path(folder)
    found: dict[str, Path] = {}
    ignored: list[Path] = []
    for entry in sorted(root.iterdir()):
        if entry.name.startswith("."):
            continue
        if entry.is_dir() and holds_images(entry):
            name = entry.name
        elif entry.is_file() and entry.suffix.lower() in VIDEO_EXTENSIONS:
            name = entry.stem
        else:
            ignored.append(entry)
            continue
        if name in found:
            raise SourceError(f"{found[name]} and {entry} would both write {name}.txt; rename one")
        found[name] = entry
    if not found:
        raise SourceError(
            f"{root} holds no images, no videos ({', '.join(VIDEO_EXTENSIONS)}) and no "
            "folders of images"
        )
    return FolderSources(sources=sorted(found.items()), ignored=ignored)


def is_finished(output: str | os.PathLike[str]) -> bool:
    """Whether `output` is a complete detection file (written, no pending ``.partial``)."""
    path = Path(output)
    return path.is_file() and not path.with_name(path.name + PARTIAL_SUFFIX).exists()


@dataclass(frozen=True, kw_only=True)
class DetectorRecipe:
    """What a worker needs to build the detector (pickles; the model is loaded there).

    Attributes
    ----------
    checkpoint : str
        Checkpoint path (as the workers see it) or a bundled name.
    classes : tuple of str or None
        Class restriction.
    input_size : int or None
        Network input side.
    postprocess : PostprocessConfig
        Post-processing settings.
    device : str
        ``cpu``, ``cuda``, ``cuda:N`` or ``auto`` (resolved in the worker: under Ray,
        ``auto`` is the GPU Ray gave the worker, if any).
    threads : int
        torch CPU threads in the worker (part of the result; see the module notes).
    """

    checkpoint: str
    classes: tuple[str, ...] | None
    input_size: int | None
    postprocess: PostprocessConfig
    device: str
    threads: int

    def build(self) -> Detector:
        """Load the detector with these settings (in the calling process)."""
        import torch

        from .detector import resolve_device

        torch.set_num_threads(self.threads)
        device = resolve_device(self.device)
        if device.type == "cuda":
            torch.backends.cudnn.benchmark = False
            torch.backends.cudnn.deterministic = True
        return Detector.from_checkpoint(
            self.checkpoint,
            classes=list(self.classes) if self.classes else None,
            input_size=self.input_size,
            postprocess=self.postprocess,
            device=device,
        )


def detect_folder(
    recipe: DetectorRecipe,
    sources: Sequence[tuple[str, Path]],
    output_dir: str | os.PathLike[str],
    *,
    frames: tuple[int, int | None] | None = None,
    batch_size: int = 1,
    restart: bool = False,
    overwrite: bool = False,
    parallel: ParallelConfig | None = None,
    detector: Detector | None = None,
    on_result: Callable[[TaskResult], None] | None = None,
) -> list[TaskResult]:
    """Detect over every source and write ``<output_dir>/<name>.txt`` for each.

    Parameters
    ----------
    recipe : DetectorRecipe
        How each worker builds the detector.
    sources : sequence of (str, Path)
        ``(name, path)`` pairs, e.g. :attr:`FolderSources.sources`; finished outputs
        (:func:`is_finished`) are skipped unless `overwrite`.
    output_dir : str or PathLike
        Folder of the detection files (created; on a cluster, a path every worker sees).
    frames, batch_size, restart, overwrite
        As for :func:`~probyolox.runner.run_detection`, per source.
    parallel : ParallelConfig, optional
        Where to run (default: serially in this process).
    detector : Detector, optional
        An already built detector for the serial case (saves loading it twice).
    on_result : callable, optional
        Called with each :class:`~utrack_core.parallel.TaskResult` as a source finishes.

    Returns
    -------
    list of TaskResult
        One per source run (skipped sources are not in it); ``value`` is the
        :class:`~probyolox.runner.RunSummary`.
    """
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    options = {"frames": frames, "batch_size": batch_size, "restart": restart,
               "overwrite": overwrite}  # fmt: skip
    tasks = [
        Task(name, (path, out / f"{name}.txt"), options)
        for name, path in sources
        if overwrite or not is_finished(out / f"{name}.txt")
    ]
    config = ParallelConfig() if parallel is None else parallel
    setup: Callable[[], Detector] = recipe.build
    if detector is not None and config.backend == "serial":
        prebuilt = detector
        setup = lambda: prebuilt  # noqa: E731 - serial only: never pickled
    return run_tasks(run_detection, tasks, config=config, setup=setup, on_result=on_result)
