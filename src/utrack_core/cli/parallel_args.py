"""Command-line options for running over many sequences: ``--workers``, ``--ray`` (shared).

Used by ``utrack track``, ``utrack eval`` and ``probyolox detect``; the machinery is
:mod:`utrack_core.parallel`.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import Any

from ..parallel import ParallelConfig, TaskResult

__all__ = ["add_parallel_arguments", "failure_lines", "parallel_config"]


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _non_negative_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}") from None
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def add_parallel_arguments(parser: Any, *, what: str, gpus: bool = False) -> None:
    """Add ``--workers`` and ``--ray`` (and ``--gpus-per-worker`` when `gpus`).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    what : str
        What one task handles, for the help (``"sequence"``, ``"source"``).
    gpus : bool, keyword-only
        Offer ``--gpus-per-worker``.
    """
    group = parser.add_argument_group("parallel runs (docs/parallel.md)")
    group.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        metavar="N",
        help=f"{what}s at a time: N local worker processes (default 1: in this process); "
        "with --ray, N Ray workers (default: as many as the cluster holds)",
    )
    group.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="run on Ray: 'local' starts a Ray instance on this machine, 'auto' joins the "
        "cluster of this machine, HOST:PORT or ray://HOST:PORT joins that cluster "
        "(needs: pip install 'utrack-core[ray]')",
    )
    if gpus:
        group.add_argument(
            "--gpus-per-worker",
            type=_non_negative_float,
            default=0.0,
            metavar="G",
            help="GPUs Ray reserves for each worker (fractions share a GPU; needs --ray)",
        )


def parallel_config(args: argparse.Namespace) -> ParallelConfig:
    """Build the :class:`~utrack_core.parallel.ParallelConfig` of parsed arguments.

    Raises
    ------
    ValueError
        If ``--gpus-per-worker`` is given without ``--ray``.
    """
    gpus = float(getattr(args, "gpus_per_worker", 0.0) or 0.0)
    if gpus and args.ray is None:
        raise ValueError(
            "--gpus-per-worker needs --ray (local workers use --device; see docs/parallel.md)"
        )
    workers = args.workers if args.workers is not None else (None if args.ray else 1)
    return ParallelConfig(workers=workers, ray_address=args.ray, gpus_per_worker=gpus)


def failure_lines(results: Sequence[TaskResult]) -> list[str]:
    """One ``name: error`` line per failed task."""
    return [f"{r.name}: {r.error}" for r in results if not r.ok]
