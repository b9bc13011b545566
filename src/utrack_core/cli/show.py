"""``utrack show``: pictures of detections, ellipses, relaxed boxes, tracks and errors."""

from __future__ import annotations

import argparse
from typing import Any

from ._common import CommandError


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser("show", help="draw detections, uncertainty and tracks on frames")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``utrack show``."""
    raise CommandError("utrack show is not available yet")
