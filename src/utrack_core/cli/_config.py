"""One path from ``--tracker``, ``--config FILE`` and ``--set`` to a tracker configuration.

``utrack track`` and ``utrack config show`` both resolve their configuration here: the
preset of the named tracker, then the file's keys, then the ``--set`` items, all applied
by :func:`utrack_core.runner.tracker_config` (so the file and ``--set`` accept exactly the
same keys and values).
"""

from __future__ import annotations

import argparse
from typing import Any

from ..config_io import apply_config_file, read_config_toml
from ..errors import UtrackError
from ..runner import tracker_config
from ._common import CommandError


def preset_options(args: argparse.Namespace) -> dict[str, Any]:
    """Return the preset-selecting options of `args` as ``tracker_config`` keywords."""
    options: dict[str, Any] = {"dataset": args.dataset, "released": args.released}
    if getattr(args, "variant", None) is not None:  # commands that offer --variant
        options["variant"] = args.variant
    return options


def resolve_config(args: argparse.Namespace) -> tuple[str, Any]:
    """Return ``(tracker name, config)`` from ``args.tracker``, ``args.config``, ``args.set``.

    Raises
    ------
    CommandError
        Status 2, one line naming the file, line and key at fault.
    """
    preset = preset_options(args)
    config_path = getattr(args, "config", None)
    try:
        if config_path is None:
            if args.tracker is None:
                raise CommandError("--tracker is required (or --config FILE with a tracker key)", 2)
            return args.tracker, tracker_config(args.tracker, overrides=args.set, **preset)
        return apply_config_file(
            read_config_toml(config_path), tracker=args.tracker, overrides=args.set, **preset
        )
    except UtrackError as exc:
        raise CommandError(str(exc), 2) from None
