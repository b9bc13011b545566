"""The ``utrack`` command line: track, eval, gt, calibrate, tune, show, demo and config.

A thin layer over the library: every subcommand parses its arguments, calls library
functions and prints. ``main(argv) -> int`` never calls ``sys.exit`` itself, so it can be
tested in-process; the console script wraps it.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Sequence

from .. import __version__
from ..errors import UtrackError
from ._common import CommandError
from .conventions import describe_os_error, unexpected_error, without_errno

__all__ = ["main"]

EPILOG = """Run `utrack <command> --help` for the options and examples of each command.
The first thing to try: `utrack demo` (bundled sample, no download)."""


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every subcommand."""
    from . import calibrate, camera_motion, config, demo, evaluate, gt, refine, show, track, tune

    parser = argparse.ArgumentParser(
        prog="utrack",
        description="UncertaintyTrack: multi-object tracking with detection box covariances.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"utrack {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in (track, refine, evaluate, gt, calibrate, tune, show, camera_motion, demo, config):
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 ok, 1 failure, 2 usage error)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse exits on --help and on usage errors
        return int(exc.code) if isinstance(exc.code, int) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    # The words of this invocation, for the records a command writes (sys.argv is someone
    # else's when main(argv) is called in-process).
    args.invocation = "utrack " + shlex.join(sys.argv[1:] if argv is None else list(argv))
    try:
        return int(args.func(args))
    except CommandError as exc:
        print(f"utrack {args.command}: error: {without_errno(str(exc))}", file=sys.stderr)
        return exc.status
    except UtrackError as exc:
        print(f"utrack {args.command}: error: {without_errno(str(exc))}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"utrack {args.command}: error: {describe_os_error(exc)}", file=sys.stderr)
        return 1
    except ImportError as exc:
        print(f"utrack {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            f"utrack {args.command}: interrupted (finished files are complete; re-run to resume)",
            file=sys.stderr,
        )
        return 130
    except Exception as exc:  # a bug: still one line, the traceback on request
        if os.environ.get("UTRACK_TRACEBACK"):
            raise
        print(f"utrack {args.command}: error: {unexpected_error(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
