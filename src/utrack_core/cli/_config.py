"""One path from ``--tracker``, ``--config FILE`` and ``--set`` to a tracker configuration.

``utrack track`` and ``utrack config show`` both resolve their configuration here: the
preset of the named tracker, then the file's keys, then the ``--set`` items, all applied
by :func:`utrack_core.io.runner.tracker_config` (so the file and ``--set`` accept exactly the
same keys and values).

Nothing the user asks for is dropped in silence: the UncertaintyTrack preset options
(``--variant``, ``--released``) with a baseline tracker, and a value for an ``uncertainty``
key that no code path reads under the resolved configuration (``tau1`` without the
ellipse filter, ``ocsort_motion_noise`` in ByteTrack) are one-line errors naming the fix.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from ..errors import UtrackError
from ..io.config_toml import ConfigFile, apply_config_file, read_config_toml
from ..io.runner import tracker_config
from ._common import CommandError

#: ``--variant`` when not given (what the ``ut-`` trackers use).
DEFAULT_VARIANT = "paper"


def preset_options(args: argparse.Namespace) -> dict[str, Any]:
    """Return the preset-selecting options of `args` as ``tracker_config`` keywords."""
    options: dict[str, Any] = {"dataset": args.dataset, "released": args.released}
    if getattr(args, "variant", None) is not None:  # commands that offer --variant
        options["variant"] = args.variant
    return options


def resolve_config(args: argparse.Namespace) -> tuple[str, Any]:
    """Return ``(tracker name, config)`` from ``args.tracker``, ``args.config``, ``args.set``.

    Also sets ``args.variant`` to :data:`DEFAULT_VARIANT` where the command offers
    ``--variant`` and it was not given (records and comments show the variant used).

    Raises
    ------
    CommandError
        Status 2, one line naming the file, line, option or key at fault.
    """
    preset = preset_options(args)
    config_path = getattr(args, "config", None)
    try:
        if config_path is None:
            if args.tracker is None:
                raise CommandError("--tracker is required (or --config FILE with a tracker key)", 2)
            config_file = None
            name = args.tracker
            config = tracker_config(name, overrides=args.set, **preset)
        else:
            config_file = read_config_toml(config_path)
            name, config = apply_config_file(
                config_file, tracker=args.tracker, overrides=args.set, **preset
            )
    except UtrackError as exc:
        raise CommandError(str(exc), 2) from None
    _check_preset_options(name, args)
    _check_inactive_keys(name, config, config_file, args.set)
    if hasattr(args, "variant") and args.variant is None:
        args.variant = DEFAULT_VARIANT
    return name, config


def _ut_name(name: str) -> str:
    return name if name.startswith("ut-") else f"ut-{name}"


def _check_preset_options(name: str, args: argparse.Namespace) -> None:
    """Refuse the UncertaintyTrack preset options with a baseline (it would ignore them)."""
    if name.startswith("ut-"):
        return
    given = []
    if getattr(args, "variant", None) is not None:
        given.append(f"--variant {args.variant}")
    if args.released:
        given.append("--released")
    if given:
        options = " ".join(given)
        raise CommandError(
            f"{options}: selects an UncertaintyTrack preset, and {name} is the plain "
            f"baseline (it would run unchanged); use --tracker {_ut_name(name)} {options}, "
            f"or drop {options}",
            2,
        )


def _check_inactive_keys(
    name: str, config: Any, config_file: ConfigFile | None, items: list[str]
) -> None:
    """Refuse a user's value for an ``uncertainty`` key that no code path reads.

    Every ``--set`` of such a key is refused, and so is a file's. One exception keeps the
    files of ``utrack config show`` reading back as they were written: they list every
    key, the unread ones included, so in a file whose ``[uncertainty]`` table lists every
    field a value that one of the tracker's presets has is accepted.
    """
    base = "bytetrack" if name.endswith("bytetrack") else "ocsort"
    unc = config.uncertainty
    inactive = unc.inactive_fields(base)
    from_set = {_item_key(item) for item in items}
    from_file = set() if config_file is None else {_item_key(i) for i in config_file.overrides}
    fields = [f.name for f in dataclasses.fields(unc)]
    full_dump = all(f"uncertainty.{key}" in from_file for key in fields)
    for key in fields:
        value, dotted = getattr(unc, key), f"uncertainty.{key}"
        if key not in inactive:
            continue
        if dotted not in from_set and (
            dotted not in from_file or (full_dump and value in _preset_values(base, key))
        ):
            continue
        need = inactive[key]
        if "OC-SORT" in need:
            fix = "use --tracker ocsort or ut-ocsort, or drop the key"
        else:
            need = f"uncertainty.{need}"
            fix = f"set {need} as well, or drop the key"
            if not name.startswith("ut-"):
                fix += f", or use --tracker {_ut_name(name)}"
        raise CommandError(
            f"{_where(dotted, value, config_file, items)}{name} does not read {dotted} "
            f"unless {need}, so this value would change nothing; {fix}",
            2,
        )


def _item_key(item: str) -> str:
    """Return the canonical dotted key of a ``KEY=VALUE`` item (already validated)."""
    from ..config import ByteTrackConfig, resolve_key

    key = item.split("=", 1)[0].strip()
    try:
        return resolve_key(ByteTrackConfig, key)  # both trackers share the uncertainty keys
    except UtrackError:
        return key


def _preset_values(base: str, key: str) -> list[Any]:
    """Values of ``uncertainty.<key>`` in every preset of the base tracker."""
    from ..presets import baseline, uncertaintytrack

    configs = []
    for dataset in ("mot17", "bdd100k"):
        configs.append(baseline(base, dataset))  # type: ignore[call-overload]
        for released, variant in ((False, "paper"), (True, "paper"), (False, "calibrated")):
            configs.append(uncertaintytrack(  # type: ignore[call-overload]
                base, dataset, released=released, variant=variant
            ))
    return [getattr(c.uncertainty, key) for c in configs]


def _where(key: str, value: Any, config_file: ConfigFile | None, items: list[str]) -> str:
    """``"--set KEY=VALUE: "`` or ``"file:line: KEY = VALUE: "``: the last place giving `key`."""
    for item in reversed(items):
        if item.split("=", 1)[0].strip() == key:
            return f"--set {item}: "
    where = "" if config_file is None else f"{config_file.where(key)}: "
    return f"{where}{key} = {value!r}: "
