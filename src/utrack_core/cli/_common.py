"""Shared pieces of the command line: errors, progress, output."""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Iterable, Iterator
from typing import Any, TextIO, TypeVar

from ..errors import UtrackError

T = TypeVar("T")


class CommandError(UtrackError):
    """A user-facing error: printed as one line, exit status 1 (2 for usage errors)."""

    def __init__(self, message: str, status: int = 1) -> None:
        super().__init__(message)
        self.status = status


class Progress:
    """A minimal progress bar on stderr (no dependency); silent when quiet or not a TTY.

    Parameters
    ----------
    total : int or None
        Expected number of steps (None: unknown).
    label : str
        Printed before the bar.
    quiet : bool
        Print nothing.
    """

    def __init__(self, total: int | None, label: str, *, quiet: bool = False) -> None:
        self.total = total
        self.label = label
        self.count = 0
        self.enabled = not quiet and sys.stderr.isatty()
        self._last = 0.0
        self._start = time.perf_counter()

    def step(self, n: int = 1) -> None:
        """Advance by `n` steps."""
        self.count += n
        now = time.perf_counter()
        if self.enabled and (now - self._last > 0.1 or self.count == self.total):
            self._last = now
            rate = self.count / max(now - self._start, 1e-9)
            if self.total:
                frac = min(self.count / self.total, 1.0)
                bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
                text = f"\r{self.label} [{bar}] {self.count}/{self.total} ({rate:.0f}/s)"
            else:
                text = f"\r{self.label} {self.count} ({rate:.0f}/s)"
            sys.stderr.write(text)
            sys.stderr.flush()

    def wrap(self, items: Iterable[T]) -> Iterator[T]:
        """Iterate over `items`, advancing once per item."""
        for item in items:
            yield item
            self.step()

    def close(self) -> None:
        """End the bar's line."""
        if self.enabled and self.count:
            sys.stderr.write("\n")
            sys.stderr.flush()


def emit_json(data: Any, stream: TextIO | None = None) -> None:
    """Print `data` as indented JSON on stdout (for ``--json``)."""
    out = stream or sys.stdout
    json.dump(data, out, indent=2, sort_keys=False, default=_default)
    out.write("\n")


def write_json(path: str | os.PathLike[str], data: Any) -> None:
    """Write `data` as JSON atomically."""
    from ..io.atomic import atomic_write

    with atomic_write(path) as fh:
        json.dump(data, fh, indent=2, default=_default)
        fh.write("\n")


def _default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def say(message: str, *, quiet: bool = False) -> None:
    """Print a progress message on stderr unless quiet."""
    if not quiet:
        print(message, file=sys.stderr)
