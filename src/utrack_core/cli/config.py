"""``utrack config show``: print a tracker preset as TOML, to edit and pass to ``--config``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..io.config_toml import config_to_toml
from ..io.runner import TRACKER_NAMES
from ..presets import VARIANTS
from ._config import resolve_config

EXAMPLES = """examples:
  utrack config show --tracker ut-bytetrack > tracker.toml
  utrack config show --tracker ut-ocsort --dataset bdd100k --released
  utrack config show --tracker ut-bytetrack --variant calibrated
  utrack track --config tracker.toml --detections dets.txt --output tracks.txt

The output lists every field of the preset; `utrack track --config FILE` reads it back
(keys as for --set, tables give dotted keys; "none" stands for an unset value).
"""


def add_parser(sub: Any) -> None:
    """Register the subcommand."""
    p = sub.add_parser(
        "config",
        help="print tracker presets as TOML",
        description="Work with tracker configuration files.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    show = actions.add_parser(
        "show",
        help="print a preset (with --config/--set applied) as TOML",
        description="Print the configuration `utrack track` would use, as a TOML file "
        "that `utrack track --config` reads back.",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    show.add_argument("--tracker", choices=TRACKER_NAMES,
                      help="the preset (or the `tracker` key of --config)")
    show.add_argument("--config", type=Path, metavar="FILE",
                      help="a TOML config to start from instead of the bare preset")
    show.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                      help="override a field (dotted keys for uncertainty.*); repeatable")
    show.add_argument("--dataset", choices=["mot17", "bdd100k"], default="mot17",
                      help="selects the paper's thresholds of the UncertaintyTrack variants")
    show.add_argument("--released", action="store_true",
                      help="the authors' released behaviour where it differs from the paper")
    show.add_argument("--variant", choices=VARIANTS, default=None,
                      help="UncertaintyTrack variant of ut-bytetrack / ut-ocsort (as for "
                      "`utrack track --variant`; default paper)")
    show.set_defaults(func=run_show)


def run_show(args: argparse.Namespace) -> int:
    """Execute ``utrack config show``."""
    name, config = resolve_config(args)
    command = ["utrack config show --tracker", name, "--dataset", args.dataset]
    command += ["--released"] * args.released + ["--variant", args.variant]
    command += [] if args.config is None else ["--config", str(args.config)]
    command += [f"--set {item}" for item in args.set]
    comment = [
        " ".join(command),
        "Every field is listed, so this file fixes the whole configuration (the preset options",
        "of `utrack track` change nothing it lists). Use: utrack track --config FILE; --set",
        "KEY=VALUE overrides a key.",
    ]
    sys.stdout.write(config_to_toml(config, tracker=name, comment=comment))
    return 0
