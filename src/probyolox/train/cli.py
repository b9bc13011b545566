"""``probyolox train`` and ``python -m probyolox.train`` (the entry point for ``torchrun``).

Thin layer over :class:`~probyolox.train.engine.Trainer` (STYLE rule 23). Settings come from
``--config FILE.toml`` (sections ``[train]``, ``[loss]``, ``[augment]`` with the keys of
:class:`TrainConfig`, :class:`LossConfig`, :class:`AugmentConfig`) and repeated
``--set section.key=value`` (a key without a section is a ``[train]`` key); unknown keys
fail. Data come from flags::

    probyolox train --init yolox_nano_coco.pth --classes person \\
        --mot-source vtest.avi --mot-gt PETS09-S2L1/gt/gt.txt --frames 1:398 \\
        --output runs/pets09 --set epochs=10 --set batch_size=8 --set trainable=head

    torchrun --nproc_per_node 4 -m probyolox.train --init yolox_s.pth --classes person \\
        --coco-annotations mot17/annotations/train_half.json --coco-images mot17/train \\
        --output runs/mot17 --set epochs=80 --set batch_size=48
"""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

__all__ = ["TRAIN_EXAMPLES", "add_train_arguments", "build_train_parser", "main", "run_train"]

_SECTIONS = ("train", "loss", "augment")


TRAIN_EXAMPLES = """examples:
  # fine-tune the variance head of the COCO YOLOX-nano on the first half of PETS09-S2L1
  probyolox convert-onnx ../shared/models/yolox_nano_coco/yolox_nano.onnx -o yolox_nano_coco.pth
  probyolox train --init yolox_nano_coco.pth --classes person \\
      --mot-source ../shared/data/opencv-samples/vtest.avi \\
      --mot-gt ../shared/data/MOT15/train/PETS09-S2L1/gt/gt.txt --frames 1:398 \\
      --output runs/pets09 --set epochs=8 --set batch_size=8 --set trainable=head
  # continue an interrupted run
  probyolox train ... --output runs/pets09 --resume
  # COCO-format data on 4 GPUs
  torchrun --nproc_per_node 4 -m probyolox.train --init yolox_s.pth --classes person \\
      --coco-annotations mot17/annotations/train_half.json --coco-images mot17/train \\
      --output runs/mot17 --set epochs=80 --set batch_size=48

settings: --config FILE.toml with [train], [loss] and [augment] tables, and --set
[SECTION.]KEY=VALUE (no section: [train]); the keys are documented in docs/training.md.
--frames uses MOT frame numbers (from 1, inclusive), as every probyolox and utrack command.
"""


def add_train_arguments(
    parser: argparse.ArgumentParser, *, verbose_flag: bool = True
) -> argparse.ArgumentParser:
    """Add the ``train`` options to `parser` (a sub-command parser or a top-level one).

    `verbose_flag` adds ``-v/--verbose`` (leave it out where the parent parser has it).
    """
    model = parser.add_argument_group("model")
    model.add_argument(
        "--init",
        default=None,
        metavar="CKPT",
        help="initial weights: a probyolox checkpoint, an official YOLOX .pth, or a bundled "
        "name (pets09-person)",
    )
    model.add_argument(
        "--model",
        default=None,
        help="official YOLOX size (nano, tiny, s, m, l, x) to train from scratch, without "
        "--init",
    )
    model.add_argument(
        "--classes",
        action="append",
        default=[],
        metavar="NAMES",
        help="keep only these classes of --init (e.g. person), comma-separated or repeated",
    )
    model.add_argument(
        "--num-classes",
        type=int,
        default=None,
        help="number of classes of a new classification head (default: those of --init or "
        "the data)",
    )
    model.add_argument(
        "--class-names",
        default=None,
        help="comma-separated names of the trained classes (default: from the data)",
    )
    data = parser.add_argument_group("data (one of MOTChallenge or COCO)")
    data.add_argument(
        "--mot-source",
        type=Path,
        default=None,
        metavar="VIDEO_OR_DIR",
        help="MOTChallenge data: a video or a folder of frames (e.g. <seq>/img1)",
    )
    data.add_argument(
        "--mot-gt",
        type=Path,
        default=None,
        metavar="GT_TXT",
        help="MOTChallenge data: the gt.txt of --mot-source (frame 1 = its first frame)",
    )
    data.add_argument(
        "--frames",
        default=None,
        metavar="A:B",
        help="MOT frames to train on: A, A:B (inclusive), A: or :B, from 1 (default: all)",
    )
    data.add_argument(
        "--mot-classes",
        default="1",
        help="MOTChallenge class ids to train on, comma-separated (default 1, pedestrian; "
        "MOT15 rows have no class and count as the first); 'all' for every row",
    )
    data.add_argument(
        "--min-visibility",
        type=float,
        default=0.0,
        help="skip gt boxes less visible than this (MOT17 visibility column; default 0)",
    )
    data.add_argument(
        "--coco-annotations",
        type=Path,
        default=None,
        metavar="JSON",
        help="COCO data: the instances JSON",
    )
    data.add_argument(
        "--coco-images",
        type=Path,
        default=None,
        metavar="DIR",
        help="COCO data: the folder the JSON's file_name entries are relative to",
    )
    data.add_argument(
        "--categories",
        default=None,
        help="COCO categories to train on, names or ids, comma-separated (default: all)",
    )
    run = parser.add_argument_group("run")
    run.add_argument(
        "--output",
        "-o",
        type=Path,
        required=True,
        metavar="DIR",
        help="run folder: model.pth (EMA weights), last.pt (resumable), the log",
    )
    run.add_argument(
        "--config",
        type=Path,
        default=None,
        help="TOML file with [train], [loss] and [augment] tables (docs/training.md)",
    )
    run.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="[SECTION.]KEY=VALUE",
        help="one setting, e.g. epochs=8 or loss.num_samples=100; repeatable, overrides "
        "--config",
    )
    run.add_argument(
        "--resume", action="store_true", help="continue from OUTPUT/last.pt (same settings)"
    )
    run.add_argument(
        "--device", default="auto", help="cpu, cuda or auto (cuda:LOCAL_RANK under torchrun)"
    )
    run.add_argument("--threads", type=int, default=None, help="torch CPU threads per process")
    run.add_argument(
        "--max-iterations",
        type=int,
        default=None,
        help="stop after N iterations (a quick check of a setup)",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    if verbose_flag:
        run.add_argument("-v", "--verbose", action="store_true", help="log every loss record")
    return parser


def build_train_parser() -> argparse.ArgumentParser:
    """The parser of ``python -m probyolox.train``."""
    parser = argparse.ArgumentParser(
        prog="python -m probyolox.train",
        description="Train or fine-tune Prob-YOLOX (works under torchrun).",
        epilog=TRAIN_EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    return add_train_arguments(parser)


class _Bar:
    """A dependency-free progress line on stderr (every ~2 % when not a terminal)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.last = -1

    def __call__(self, p: Any) -> None:
        frac = p.iteration / max(p.total_iterations, 1)
        step = int(frac * 50)
        if not self.tty and step == self.last and p.iteration != p.total_iterations:
            return
        self.last = step
        rate = p.elapsed / max(p.iteration, 1)
        eta = rate * (p.total_iterations - p.iteration)
        bar = "#" * step + "." * (50 - step)
        text = (
            f"[{bar}] ep {p.epoch + 1}/{p.epochs} it {p.iteration}/{p.total_iterations} "
            f"loss {p.terms['total']:.3f} lr {p.lr:.2e} eta {eta / 60:5.1f} min"
        )
        self.stream.write(("\r" + text) if self.tty else (text + "\n"))
        if self.tty and p.iteration >= p.total_iterations:
            self.stream.write("\n")
        self.stream.flush()


def _settings(args: argparse.Namespace) -> dict[str, dict[str, Any]]:
    from ..config import load_toml, parse_assignment
    from ..errors import ConfigError

    values: dict[str, dict[str, Any]] = {s: {} for s in _SECTIONS}
    if args.config is not None:
        data = load_toml(args.config)
        unknown = set(data) - set(_SECTIONS)
        if unknown:
            raise ConfigError(
                f"{args.config}: unknown sections {sorted(unknown)} (known: {list(_SECTIONS)})"
            )
        for section in _SECTIONS:
            values[section].update(data.get(section, {}))
    for item in args.set:
        key, value = parse_assignment(item)
        section, _, name = key.rpartition(".")
        section = section or "train"
        if section not in _SECTIONS:
            raise ConfigError(
                f"--set {item!r}: unknown section {section!r} (known: {list(_SECTIONS)})"
            )
        values[section][name] = value
    return values


def _dataset(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    from utrack_core.cli.conventions import parse_frames_as_positions

    from ..errors import ConfigError
    from .data import COCODataset, MOTChallengeDataset

    mot = args.mot_source is not None or args.mot_gt is not None
    coco = args.coco_annotations is not None or args.coco_images is not None
    if mot == coco:
        raise ConfigError(
            "give training data: --mot-source and --mot-gt, or --coco-annotations and --coco-images"
        )
    if mot:
        if args.mot_source is None or args.mot_gt is None:
            raise ConfigError("MOTChallenge data needs both --mot-source and --mot-gt")
        frames = parse_frames_as_positions(args.frames) if args.frames else None
        classes = (
            None
            if args.mot_classes.strip() == "all"
            else [int(c) for c in args.mot_classes.split(",") if c.strip()]
        )
        ds = MOTChallengeDataset(
            args.mot_source,
            args.mot_gt,
            frames=frames,
            classes=classes,
            min_visibility=args.min_visibility,
        )
        info = {
            "format": "motchallenge",
            "source": args.mot_source.name,
            "gt": str(args.mot_gt),
            "frames": args.frames,
            "classes": classes,
            "min_visibility": args.min_visibility,
            "images": len(ds),
        }
        return ds, info
    if args.coco_annotations is None or args.coco_images is None:
        raise ConfigError("COCO data needs both --coco-annotations and --coco-images")
    cats = None if args.categories is None else [c.strip() for c in args.categories.split(",")]
    ds_coco = COCODataset(args.coco_annotations, args.coco_images, categories=cats)
    info = {
        "format": "coco",
        "annotations": str(args.coco_annotations),
        "categories": list(ds_coco.class_names),
        "images": len(ds_coco),
    }
    return ds_coco, info


def run_train(args: argparse.Namespace) -> int:
    """Run training from parsed arguments; returns the exit status."""
    import torch

    from ..config import ModelConfig, config_from_mapping
    from ..detector import resolve_device
    from .config import AugmentConfig, LossConfig, TrainConfig
    from .distributed import cleanup_distributed, init_distributed
    from .engine import Trainer, prepare_model

    if args.threads is not None:
        if args.threads < 1:
            raise ValueError(f"--threads must be >= 1, got {args.threads}")
        torch.set_num_threads(args.threads)
    use_cuda = args.device != "cpu" and torch.cuda.is_available()
    dist_info = init_distributed("nccl" if use_cuda else "gloo")
    if not dist_info.is_main:
        logging.getLogger().setLevel(logging.WARNING)
    try:
        settings = _settings(args)
        train_cfg = config_from_mapping(TrainConfig, settings["train"])
        loss_cfg = config_from_mapping(LossConfig, settings["loss"])
        aug_cfg = config_from_mapping(AugmentConfig, settings["augment"])
        if dist_info.distributed and use_cuda:
            device = torch.device("cuda", dist_info.local_rank)
        else:
            device = resolve_device(args.device)
        dataset, data_info = _dataset(args)
        classes = [c.strip() for item in args.classes for c in item.split(",") if c.strip()]
        names = (
            None if args.class_names is None else [n.strip() for n in args.class_names.split(",")]
        )
        model_config = None if args.model is None else ModelConfig.preset(args.model)
        model, config, class_names, provenance = prepare_model(
            args.init,
            model_config=model_config,
            classes=classes or None,
            num_classes=args.num_classes,
            class_names=names or getattr(dataset, "class_names", None),
        )
        command = "probyolox train " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        trainer = Trainer(
            model,
            config,
            dataset,
            args.output,
            config=train_cfg,
            loss=loss_cfg,
            augment=aug_cfg,
            class_names=class_names,
            device=device,
            dist_info=dist_info,
            metadata={"data": data_info, "provenance": provenance, "command": command},
        )
        progress = None if args.no_progress or not dist_info.is_main else _Bar(sys.stderr)
        t0 = time.perf_counter()
        result = trainer.fit(
            resume=args.resume, progress=progress, max_iterations=args.max_iterations
        )
        if dist_info.is_main:
            print(
                f"wrote {result.model_path} (EMA weights) and {result.last_checkpoint} "
                f"(resumable): {result.iterations} iterations, {time.perf_counter() - t0:.0f} s"
            )
    finally:
        cleanup_distributed()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m probyolox.train``; returns the exit status."""
    args = build_train_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return run_train(args)
    except KeyboardInterrupt:
        print("\ninterrupted; rerun with --resume to continue from the last epoch", file=sys.stderr)
        return 130
    except (ValueError, ImportError) as exc:
        print(f"probyolox train: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        from utrack_core.cli.conventions import describe_os_error

        print(f"probyolox train: error: {describe_os_error(exc)}", file=sys.stderr)
        return 1
