"""The ``probyolox`` command line: ``convert-onnx``, ``detect`` and ``train``.

Thin layer over the library (STYLE rule 23): ``main(argv) -> int``; post-processing
settings come from ``--config FILE.toml`` (keys of :class:`~probyolox.config.PostprocessConfig`,
top level or under ``[postprocess]``) and repeated ``--set key=value``, unknown keys fail.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from utrack_core.cli.parallel_args import add_parallel_arguments

if TYPE_CHECKING:
    from utrack_core.parallel import ParallelConfig

__all__ = ["main"]

EXIT_OK = 0
EXIT_ERROR = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class _Progress:
    """A dependency-free progress bar on stderr (a line per ~10 % when not a terminal)."""

    def __init__(self, stream: TextIO, enabled: bool) -> None:
        self.stream = stream
        self.enabled = enabled
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.first: int | None = None
        self.last_decile = -1

    def __call__(self, done: int, total: int | None) -> None:
        if not self.enabled:
            return
        if self.first is None:
            self.first = done
            self.t0 = time.perf_counter()
        elapsed = time.perf_counter() - self.t0
        rate = (done - self.first) / elapsed if elapsed > 0 else 0.0
        if total:
            frac = min(done / total, 1.0)
            bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
            eta = (total - done) / rate if rate > 0 else float("nan")
            text = f"[{bar}] {done}/{total} frames  {rate:5.1f} fps  eta {eta:5.0f} s"
            decile = int(10 * frac)
        else:
            text = f"{done} frames  {rate:5.1f} fps"
            decile = done // 100
        if self.tty:
            self.stream.write("\r" + text)
            if total and done >= total:
                self.stream.write("\n")
        elif decile != self.last_decile:
            self.stream.write(text + "\n")
        self.last_decile = decile
        self.stream.flush()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="probyolox", description="Prob-YOLOX: YOLOX detections with box covariances."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", required=True)

    conv = sub.add_parser(
        "convert-onnx",
        help="rebuild an official YOLOX checkpoint from an ONNX export",
        description="Rebuild the official YOLOX state dict from an ONNX export whose batch "
        "norms are folded (needs the 'onnx' package; 'onnxruntime' for --verify).",
    )
    conv.add_argument("onnx", type=Path, metavar="ONNX")
    conv.add_argument("--output", "-o", type=Path, required=True, metavar="CKPT")
    conv.add_argument(
        "--model", default=None, help="official size (nano, tiny, s, m, l, x); default: inferred"
    )
    conv.add_argument(
        "--verify",
        action="store_true",
        help="compare with onnxruntime on a seeded random input and report the difference",
    )

    det = sub.add_parser(
        "detect",
        help="detect over a video or an image folder and write a detection file",
        description="Detect over a video or an image folder; writes the project's detection "
        "file with covariances. Interrupted runs resume when rerun with the same settings. "
        "A --source folder of videos and/or image folders writes one <name>.txt per source "
        "into the --output folder (finished ones are skipped), in parallel with --workers "
        "or --ray.",
    )
    det.add_argument("--checkpoint", "-c", type=Path, required=True, metavar="CKPT")
    det.add_argument(
        "--source",
        "-s",
        type=Path,
        required=True,
        metavar="VIDEO_OR_DIR",
        help="a video or an image (by its ending, e.g. .avi, .mp4, .png; a text file is "
        "refused), a folder of images (one sequence), or a folder of videos and/or image "
        "folders (one detection file each)",
    )
    det.add_argument("--output", "-o", type=Path, required=True, metavar="PATH")
    det.add_argument(
        "--classes",
        action="append",
        default=[],
        metavar="NAMES",
        help="restrict to these classes (names or ids, comma-separated or repeated)",
    )
    det.add_argument(
        "--frames",
        default=None,
        metavar="A:B",
        help="frames to detect, numbered from 1 as in the output and in MOT files: A, A:B "
        "(inclusive), A: or :B (the first video frame is 1)",
    )
    det.add_argument("--input-size", type=int, default=None, help="network input side (px)")
    det.add_argument("--batch-size", type=int, default=1, help="frames per network call")
    det.add_argument("--device", default="auto", help="cpu, cuda, cuda:N or auto (default)")
    det.add_argument(
        "--threads",
        type=int,
        default=None,
        help="torch CPU threads (per worker with --workers/--ray; default: torch's own "
        "count, or with --workers N the cores shared out, max(1, cores // N), so the "
        "workers do not compete for the same cores)",
    )
    det.add_argument("--config", type=Path, default=None, help="TOML with post-processing keys")
    det.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="post-processing setting"
    )
    det.add_argument("--restart", action="store_true", help="discard an interrupted run")
    det.add_argument("--overwrite", action="store_true", help="replace an existing output")
    det.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_parallel_arguments(det, what="source (of a --source folder of videos/image folders)",
                           gpus=True)  # fmt: skip

    from .train.cli import TRAIN_EXAMPLES, add_train_arguments

    train = sub.add_parser(
        "train",
        help="train or fine-tune Prob-YOLOX (Energy Score + Sample-IoU; see docs/training.md)",
        description="Train or fine-tune Prob-YOLOX on MOTChallenge or COCO-format data; "
        "under torchrun use `python -m probyolox.train` with the same options.",
        epilog=TRAIN_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_train_arguments(train, verbose_flag=False)
    return parser


def _postprocess_config(args: argparse.Namespace) -> Any:
    from .config import PostprocessConfig, config_from_mapping, load_toml, parse_assignment

    values: dict[str, Any] = {}
    if args.config is not None:
        data = load_toml(args.config)
        values.update(data.get("postprocess", data))
    for item in args.set:
        key, value = parse_assignment(item)
        values[key] = value
    return config_from_mapping(PostprocessConfig, values)


def _convert(args: argparse.Namespace) -> int:
    from .checkpoint import save_checkpoint
    from .config import ModelConfig
    from .onnx_convert import convert_onnx

    config = ModelConfig.preset(args.model) if args.model else None
    result = convert_onnx(args.onnx, model_config=config)
    save_checkpoint(
        args.output,
        result.state_dict,
        model_config=result.model_config,
        class_names=result.class_names,
        metadata=result.metadata,
    )
    name = result.model_config.preset_name() or "custom"
    print(
        f"wrote {args.output}: YOLOX-{name}, {result.model_config.num_classes} classes, "
        f"input {result.model_config.test_size[0]}x{result.model_config.test_size[1]}, "
        f"{len(result.state_dict)} tensors"
    )
    if args.verify:
        import torch

        from .checkpoint import build_from_checkpoint, load_checkpoint
        from .onnx_convert import verify_onnx

        model = build_from_checkpoint(load_checkpoint(args.output))
        generator = torch.Generator().manual_seed(0)
        h, w = result.model_config.test_size
        images = torch.rand((1, 3, h, w), generator=generator) * 255.0
        diff = verify_onnx(model, args.onnx, images)
        print(f"max |ours - onnxruntime| on a seeded random input: {diff:.3g}")
    return EXIT_OK


def _detect(args: argparse.Namespace) -> int:
    import torch

    from utrack_core.cli.conventions import parse_frames_as_positions, prepare_output_file

    from .batch import holds_images
    from .detector import Detector, resolve_device
    from .runner import run_detection
    from .sources import open_source

    for option, value in (("--threads", args.threads), ("--batch-size", args.batch_size)):
        if value is not None and value < 1:
            raise ValueError(f"{option} must be >= 1, got {value}")
    frames = parse_frames_as_positions(args.frames) if args.frames is not None else None
    classes = [c.strip() for item in args.classes for c in item.split(",") if c.strip()]
    if args.source.is_dir() and not holds_images(args.source):
        return _detect_folder(args, frames, classes)
    if args.workers not in (None, 1) or args.ray is not None:
        raise ValueError(
            f"--workers and --ray run the sources of a folder in parallel; {args.source} is "
            "one sequence (give the folder that holds the videos or image folders)"
        )
    with open_source(args.source):  # not a video (a det.txt...): refused before the model loads
        pass
    # a folder or a blocked parent is refused now; an existing output is refused by
    # run_detection unless --overwrite, or resumed from its .partial file
    prepare_output_file(args.output, overwrite=True)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    device = resolve_device(args.device)
    if device.type == "cuda":
        torch.backends.cudnn.benchmark = False
        torch.backends.cudnn.deterministic = True
    detector = Detector.from_checkpoint(
        args.checkpoint,
        classes=classes or None,
        input_size=args.input_size,
        postprocess=_postprocess_config(args),
        device=device,
    )
    progress = _Progress(sys.stderr, enabled=not args.no_progress)
    summary = run_detection(
        detector,
        args.source,
        args.output,
        frames=frames,
        batch_size=args.batch_size,
        restart=args.restart,
        overwrite=args.overwrite,
        progress=progress,
    )
    resumed = f" ({summary.resumed_frames} resumed)" if summary.resumed_frames else ""
    print(
        f"wrote {summary.output}: {summary.frames} frames{resumed}, {summary.detections} detections"
    )
    return EXIT_OK


def _available_cores() -> int:
    """CPU cores this process may run on (its affinity mask, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _worker_threads(threads: int | None, parallel: ParallelConfig, sources: int) -> int:
    """Return the torch threads of each worker: `threads` (--threads), else a core share.

    Local workers each get ``max(1, cores // workers)``: with the caller's count in every
    worker, ``--workers 2`` on 2 cores ran 2.1x slower than serially (docs/probyolox.md).
    Serial runs keep torch's default, Ray workers the caller's count (their cores are the
    cluster's, and Ray reserves that many CPUs per worker).
    """
    import torch

    if threads is not None:
        return threads
    if parallel.backend != "processes" or parallel.workers is None:
        return int(torch.get_num_threads())
    return max(1, _available_cores() // min(parallel.workers, max(sources, 1)))


def _detect_folder(
    args: argparse.Namespace, frames: tuple[int, int | None] | None, classes: list[str]
) -> int:
    """``detect`` over a folder of videos and/or image folders (one file per source)."""
    import dataclasses

    from utrack_core.cli.parallel_args import failure_lines, parallel_config
    from utrack_core.parallel import TaskResult

    from .batch import DetectorRecipe, detect_folder, find_sources

    parallel = parallel_config(args)
    if args.output.exists() and not args.output.is_dir():
        raise ValueError(f"{args.output}: --output must be a folder for a folder of sources")
    found = find_sources(args.source)
    for path in found.ignored:
        print(f"ignored {path}: not a video or a folder of images", file=sys.stderr)
    recipe = DetectorRecipe(
        checkpoint=str(args.checkpoint),
        classes=tuple(classes) or None,
        input_size=args.input_size,
        postprocess=_postprocess_config(args),
        device=args.device,
        # pinned in every worker: the last bits of the results depend on it (batch.py)
        threads=_worker_threads(args.threads, parallel, len(found.sources)),
    )
    # Build the detector here first, so a bad checkpoint, class or input size fails once,
    # before any worker starts (workers build their own; a Ray driver may have no GPU).
    serial = parallel.backend == "serial"
    detector = (recipe if serial else dataclasses.replace(recipe, device="cpu")).build()
    if parallel.backend == "ray" and not parallel.gpus_per_worker:
        parallel = dataclasses.replace(parallel, cpus_per_worker=float(recipe.threads))
    total = len(found.sources)

    def finished(result: TaskResult) -> None:
        if not args.no_progress:
            if result.ok:
                summary = result.value
                resumed = f" ({summary.resumed_frames} resumed)" if summary.resumed_frames else ""
                line = f"wrote {summary.output}: {summary.frames} frames{resumed}"
                print(f"{line}, {summary.detections} detections", file=sys.stderr)
            else:
                print(f"{result.name}: failed: {result.error}", file=sys.stderr)

    results = detect_folder(
        recipe,
        found.sources,
        args.output,
        frames=frames,
        batch_size=args.batch_size,
        restart=args.restart,
        overwrite=args.overwrite,
        parallel=parallel,
        detector=detector if serial else None,
        on_result=finished,
    )
    failed = failure_lines(results)
    done = sum(r.ok for r in results)
    print(
        f"{args.output}: {done} of {total} source(s) detected, "
        f"{total - len(results)} already finished, {len(failed)} failed"
    )
    if failed:
        print(
            "probyolox: error: failed source(s) (rerun the same command to redo only these):\n  "
            + "\n  ".join(failed),
            file=sys.stderr,
        )
        return EXIT_ERROR
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``probyolox`` command; returns the exit status."""
    try:
        import torch  # noqa: F401  - every subcommand needs it; without it, the hint alone
    except ImportError:
        from .errors import TORCH_MISSING

        print(f"probyolox: error: {TORCH_MISSING}", file=sys.stderr)
        return EXIT_ERROR
    args = _parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        if args.command == "convert-onnx":
            return _convert(args)
        if args.command == "train":
            from .train.cli import run_train

            return run_train(args)
        return _detect(args)
    except KeyboardInterrupt:
        print(
            "\ninterrupted; rerun the same command to resume where it stopped",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except (ValueError, ImportError) as exc:
        print(f"probyolox: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except OSError as exc:
        from utrack_core.cli.conventions import describe_os_error

        print(f"probyolox: error: {describe_os_error(exc)}", file=sys.stderr)
        return EXIT_ERROR
    except Exception as exc:  # a bug: still one line, the traceback on request
        from utrack_core.cli.conventions import unexpected_error

        if os.environ.get("UTRACK_TRACEBACK"):
            raise
        print(f"probyolox: error: {unexpected_error(exc)}", file=sys.stderr)
        return EXIT_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
