"""``utrack warmup``: compile the numba kernels into numba's cache now (optional)."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_parser", "run"]


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "warmup",
        help="compile the numba kernels ahead of use (needs numba)",
        description="Compile the optional numba kernels into numba's on-disk cache and mark "
        "it warm, so that backend='auto' uses them from the next tracker on. Without this, "
        "the first process that builds a tracker starts the same step in the background "
        "and uses the NumPy kernels until it has finished (docs/speed.md).",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``utrack warmup``."""
    import importlib.util

    if importlib.util.find_spec("numba") is None:
        raise ImportError("utrack warmup needs the optional package 'numba' "
                          "(pip install utrack-core[fast])")
    from ..warmup import main

    return main([])
