"""Tracker configurations as TOML files: write a config, read one back.

The file format is what ``utrack track --config FILE`` reads and ``utrack config show``
prints::

    tracker = "ocsort"            # optional: bytetrack, ocsort, ut-bytetrack, ut-ocsort
    max_age = 45                  # any field of the tracker's config
    [uncertainty]                 # the UncertaintyConfig fields
    relaxation = true
    mahalanobis_gate = "none"     # TOML has no null: "none" means None, as in --set

Every key is turned into the ``KEY=VALUE`` text of ``--set`` (tables give dotted keys:
``uncertainty.relaxation=true``) and applied by :func:`utrack_core.io.runner.tracker_config`,
so a file accepts exactly the keys and values ``--set`` accepts, checked by the same code;
options given on the command line are applied after the file's. Reading uses ``tomllib``
(Python 3.11+) or the ``tomli`` package on Python 3.10.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UtrackError, os_error_reason

__all__ = [
    "TRACKER_KEY",
    "ConfigFile",
    "apply_config_file",
    "config_from_toml",
    "config_to_toml",
    "read_config_toml",
    "write_config_toml",
]

#: The top-level key that names the tracker (not a config field).
TRACKER_KEY = "tracker"


@dataclass(frozen=True, slots=True)
class ConfigFile:
    """A parsed configuration file, before it is applied to a preset.

    Attributes
    ----------
    source : str
        The file name (``"<text>"`` for TOML given as a string), for error messages.
    tracker : str or None
        The file's ``tracker`` key, if any.
    overrides : tuple of str
        Every other key as ``--set`` text (``"uncertainty.tau1=0.6"``), in file order.
    lines : mapping of str to int
        1-based line of each dotted key, where it could be located (error messages).
    """

    source: str
    tracker: str | None
    overrides: tuple[str, ...]
    lines: Mapping[str, int]

    def where(self, key: str) -> str:
        """Return ``"file:line"`` (or ``"file"``) for a dotted key."""
        line = self.lines.get(key)
        return f"{self.source}:{line}" if line else self.source


# ---------------------------------------------------------------------------- writing
def _toml_value(value: Any, key: str) -> str:
    if value is None:
        return '"none"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    raise UtrackError(f"{key}: a {type(value).__name__} cannot be written to TOML")


def _emit(obj: Any, prefix: str, out: list[str]) -> None:
    tables = []
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            tables.append((f.name, value))
            continue
        out.append(f"{f.name} = {_toml_value(value, prefix + f.name)}")
    for name, value in tables:
        out += ["", f"[{prefix}{name}]"]
        _emit(value, f"{prefix}{name}.", out)


def config_to_toml(
    config: Any, *, tracker: str | None = None, comment: str | Iterable[str] | None = None
) -> str:
    """Write a configuration as TOML text that :func:`config_from_toml` reads back.

    Parameters
    ----------
    config : ByteTrackConfig or OCSORTConfig (any frozen config dataclass)
        Every field is written, nested configs as tables (``[uncertainty]``); None as
        the string ``"none"`` (what ``--set key=none`` reads as None).
    tracker : str, optional, keyword-only
        Written first as ``tracker = "..."``, so the file alone selects the tracker.
    comment : str or iterable of str, optional, keyword-only
        Lines written as ``#`` comments at the top (provenance, the command that made it).

    Returns
    -------
    str
        The TOML document, ending with a newline.

    Raises
    ------
    UtrackError
        If `config` is not a dataclass instance or holds a value TOML cannot express.

    Examples
    --------
    >>> from utrack_core.config import OCSORTConfig
    >>> text = config_to_toml(OCSORTConfig(max_age=45), tracker="ocsort")
    >>> text.splitlines()[0], "max_age = 45" in text, "[uncertainty]" in text
    ('tracker = "ocsort"', True, True)
    """
    if not dataclasses.is_dataclass(config) or isinstance(config, type):
        raise UtrackError(f"config_to_toml needs a config instance, got {config!r}")
    out: list[str] = []
    if comment is not None:
        lines = comment.splitlines() if isinstance(comment, str) else list(comment)
        out += [f"# {line}".rstrip() for line in lines]
    if tracker is not None:
        out.append(f"{TRACKER_KEY} = {_toml_value(tracker, TRACKER_KEY)}")
    if out:
        out.append("")
    _emit(config, "", out)
    return "\n".join(out) + "\n"


def write_config_toml(
    path: str | os.PathLike[str],
    config: Any,
    *,
    tracker: str | None = None,
    comment: str | Iterable[str] | None = None,
) -> None:
    """Write :func:`config_to_toml`'s text to `path` atomically.

    Parameters
    ----------
    path : str or PathLike
        Target file; its folder must exist. Replaced only once fully written.
    config, tracker, comment
        As for :func:`config_to_toml`.
    """
    from .atomic import atomic_write

    text = config_to_toml(config, tracker=tracker, comment=comment)
    with atomic_write(path) as fh:
        fh.write(text)


# ---------------------------------------------------------------------------- reading
def _load_toml(text: str, source: str) -> dict[str, Any]:
    try:
        import tomllib as toml
    except ImportError:  # Python 3.10
        try:
            import tomli as toml  # type: ignore[no-redef,import-not-found,unused-ignore]
        except ImportError:
            raise UtrackError(
                f"{source}: reading TOML on Python 3.10 needs the 'tomli' package "
                "(pip install tomli); or give the keys as --set KEY=VALUE"
            ) from None
    try:
        data: dict[str, Any] = toml.loads(text)
    except toml.TOMLDecodeError as exc:
        raise UtrackError(f"{source}: not valid TOML: {exc}") from None
    return data


_TABLE = re.compile(r"^\s*\[\s*([A-Za-z0-9_.\s\"-]+?)\s*\]\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_.\"-]+?)\s*=")


def _key_lines(text: str) -> dict[str, int]:
    """Locate ``key =`` lines under their ``[table]`` (plain keys only; for messages)."""
    lines: dict[str, int] = {}
    table = ""
    for number, line in enumerate(text.splitlines(), start=1):
        if m := _TABLE.match(line):
            table = m.group(1).replace('"', "").replace(" ", "") + "."
        elif m := _KEY.match(line):
            key = table + m.group(1).replace('"', "")
            lines.setdefault(key.lstrip("."), number)
    return lines


def _set_text(value: Any, key: str, where: str) -> str:
    """Return the ``--set`` text of one TOML value (what ``KEY=VALUE`` would carry)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, str)):
        return str(value) if not isinstance(value, float) else repr(value)
    raise UtrackError(
        f"{where}: {key} = {value!r}: a {type(value).__name__} is not a config value "
        "(use a number, true/false or a string)"
    )


def _flatten(
    data: Mapping[str, Any], prefix: str, lines: Mapping[str, int], source: str
) -> list[str]:
    items = []
    for key, value in data.items():
        dotted = prefix + key
        if isinstance(value, Mapping):
            items += _flatten(value, dotted + ".", lines, source)
            continue
        line = lines.get(dotted)
        where = f"{source}:{line}" if line else source
        items.append(f"{dotted}={_set_text(value, dotted, where)}")
    return items


def read_config_toml(source: str | os.PathLike[str]) -> ConfigFile:
    """Parse a configuration file into the tracker name and ``--set`` items.

    Parameters
    ----------
    source : PathLike or str
        A file path (``pathlib.Path`` or any ``os.PathLike``), or the TOML document
        itself as a ``str``. A one-line ``str`` without ``=`` is taken for a file name
        given by mistake and rejected.

    Returns
    -------
    ConfigFile
        Nothing is validated against a config yet (:func:`config_from_toml` does that).

    Raises
    ------
    UtrackError
        If the file cannot be read, is not TOML, ``tracker`` is not a string, or a value
        is an array or a date (the message names the file, line and key).

    Examples
    --------
    >>> cf = read_config_toml('''
    ... tracker = "ocsort"
    ... max_age = 45
    ... [uncertainty]
    ... relaxation = true
    ... ''')
    >>> cf.tracker, cf.overrides, cf.where("uncertainty.relaxation")
    ('ocsort', ('max_age=45', 'uncertainty.relaxation=true'), '<text>:5')
    """
    if isinstance(source, os.PathLike):
        name = os.fspath(source)
        try:
            text = Path(source).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise UtrackError(
                f"{name}: cannot read the config file: no such file; check the path, or "
                f"write one with `utrack config show --tracker NAME > {name}`"
            ) from None
        except OSError as exc:
            raise UtrackError(
                f"{name}: cannot read the config file: {os_error_reason(exc)}"
            ) from None
        except UnicodeDecodeError:
            raise UtrackError(
                f"{name}: cannot read the config file: not UTF-8 text (a TOML file is)"
            ) from None
    elif isinstance(source, str):
        if "=" not in source and "\n" not in source.strip():
            raise UtrackError(
                f"{source!r} is not TOML text; to read a file pass pathlib.Path({source!r})"
            )
        name, text = "<text>", source
    else:
        raise UtrackError(f"source must be a path or TOML text, got {type(source).__name__}")
    data = _load_toml(text, name)
    lines = _key_lines(text)
    tracker = data.pop(TRACKER_KEY, None)
    if tracker is not None and not isinstance(tracker, str):
        where = f"{name}:{lines[TRACKER_KEY]}" if TRACKER_KEY in lines else name
        raise UtrackError(f'{where}: tracker must be a string such as "ut-bytetrack"')
    return ConfigFile(name, tracker, tuple(_flatten(data, "", lines, name)), lines)


def apply_config_file(
    config_file: ConfigFile,
    *,
    tracker: str | None = None,
    overrides: Sequence[str] = (),
    **preset: Any,
) -> tuple[str, Any]:
    """Resolve the tracker and build its configuration from a parsed file.

    The file's items are first applied alone, so that an error names the file, the line
    and the key; then the file's items followed by `overrides` are applied in one
    :func:`~utrack_core.io.runner.tracker_config` call (`overrides` win).

    Parameters
    ----------
    config_file : ConfigFile
        From :func:`read_config_toml`.
    tracker : str, optional, keyword-only
        Overrides the file's ``tracker`` key.
    overrides : sequence of str, keyword-only
        ``--set`` items applied after the file's.
    **preset
        Passed to :func:`~utrack_core.io.runner.tracker_config` (``dataset``, ``released``,
        ``variant``).

    Returns
    -------
    (str, ByteTrackConfig or OCSORTConfig)
        The tracker name and its configuration.

    Raises
    ------
    UtrackError
        If no tracker is named, or a key or value is invalid.
    """
    from .runner import TRACKER_NAMES, tracker_config

    name = tracker if tracker is not None else config_file.tracker
    if name is None:
        raise UtrackError(
            f'{config_file.source}: no tracker: add tracker = "..." (one of '
            f"{', '.join(TRACKER_NAMES)}) or name it on the command line"
        )
    if name not in TRACKER_NAMES:
        where = config_file.where(TRACKER_KEY) if tracker is None else "tracker"
        raise UtrackError(f"{where}: unknown tracker {name!r}; choose one of {list(TRACKER_NAMES)}")
    items = config_file.overrides
    try:
        tracker_config(name, overrides=items, **preset)
    except UtrackError as exc:
        bad = _first_failing(name, items, preset)
        where = config_file.source if bad is None else config_file.where(bad)
        raise UtrackError(f"{where}: {exc}") from None
    return name, tracker_config(name, overrides=[*items, *overrides], **preset)


def _first_failing(name: str, items: Sequence[str], preset: Mapping[str, Any]) -> str | None:
    """Return the key of the first item whose application fails (items apply in order)."""
    from .runner import tracker_config

    try:
        tracker_config(name, **preset)
    except UtrackError:
        return None  # the preset options themselves are wrong, not a key of the file
    for k in range(len(items)):
        try:
            tracker_config(name, overrides=items[: k + 1], **preset)
        except UtrackError:
            return items[k].split("=", 1)[0]
    return None


def config_from_toml(
    source: str | os.PathLike[str],
    *,
    tracker: str | None = None,
    overrides: Sequence[str] = (),
    **preset: Any,
) -> Any:
    """Read a TOML configuration onto its tracker's preset.

    Parameters
    ----------
    source : PathLike or str
        A file path, or TOML text (see :func:`read_config_toml`).
    tracker : str, optional, keyword-only
        Tracker name; overrides the file's ``tracker`` key (one of them must be given).
    overrides : sequence of str, keyword-only
        ``key=value`` items applied after the file's.
    **preset
        Passed to :func:`~utrack_core.io.runner.tracker_config`: ``dataset``, ``released``,
        ``variant``.

    Returns
    -------
    ByteTrackConfig or OCSORTConfig
        The preset of the named tracker with the file's keys, then `overrides`, applied.

    Raises
    ------
    UtrackError
        On unreadable or invalid TOML, a missing tracker, or any key or value that
        ``--set`` would reject (the message names the file, line and key).

    Examples
    --------
    >>> cfg = config_from_toml('''
    ... tracker = "ocsort"
    ... max_age = 45
    ... [uncertainty]
    ... relaxation = true
    ... ''')
    >>> cfg.max_age, cfg.uncertainty.relaxation
    (45, True)
    >>> config_from_toml(config_to_toml(cfg, tracker="ocsort")) == cfg
    True
    """
    return apply_config_file(
        read_config_toml(source), tracker=tracker, overrides=overrides, **preset
    )[1]
