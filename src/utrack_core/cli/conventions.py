"""Conventions every ``utrack`` and ``probyolox`` command follows (docs/conventions.md).

* **Frames** (:func:`parse_frames`): command-line frame arguments are MOT frame numbers as
  in the files, from 1, with an inclusive range: ``A``, ``A:B``, ``A:`` or ``:B``.
* **Outputs** (:func:`prepare_output_file`, :class:`RunRecord`): missing parent folders
  are created; an existing output file is replaced only with ``--overwrite``, checked
  before any work; a folder output holds a settings record (``utrack-run.json``) and a
  rerun resumes only when the settings match, skipping finished sequences whose inputs
  did not change.
* **Messages** (:func:`describe_os_error`, :func:`warn`): errors are one line naming the
  file, frame range or key and what to do; fallbacks print a ``warning:`` line.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import describe_os_error
from ._common import CommandError

__all__ = [
    "RUN_RECORD",
    "RunRecord",
    "check_frames_available",
    "describe_os_error",
    "file_digest",
    "parse_frames",
    "parse_frames_as_positions",
    "prepare_output_dir",
    "prepare_output_file",
    "unexpected_error",
    "warn",
    "without_errno",
]

#: Name of the settings record written into folder outputs.
RUN_RECORD = "utrack-run.json"

FRAMES_HELP = "MOT frame numbers as in the files (from 1): A, A:B (inclusive), A: or :B"

#: ``[Errno N] Reason: 'path'`` as ``str(OSError)`` writes it (a message that embedded one).
_RAW_ERRNO = re.compile(r"\[Errno (\d+)\] ([^:\[\]]+?)(?:: '([^']*)')?(?=$|[;,)\n])")


def without_errno(message: str) -> str:
    """Rewrite any raw ``[Errno N] ...`` inside `message` in words (the last line of defence).

    Every message the command line prints passes through this, so an ``OSError`` text that
    some code path embedded (``f"...: {exc}"``) still reads as the other messages do.

    Examples
    --------
    >>> without_errno("a.toml: cannot read: [Errno 2] No such file or directory: 'a.toml'")
    'a.toml: cannot read: a.toml: no such file or folder'
    """

    def words(m: re.Match[str]) -> str:
        exc = OSError(int(m.group(1)), m.group(2), m.group(3))
        return describe_os_error(exc)

    return _RAW_ERRNO.sub(words, message)


def unexpected_error(exc: BaseException) -> str:
    """One line for an error no check anticipated (a bug), with how to get the traceback."""
    return (
        f"unexpected {type(exc).__name__}: {exc} (a bug: please report it with the command "
        "line; UTRACK_TRACEBACK=1 shows the traceback)"
    )


def warn(message: str) -> None:
    """Print ``warning: <message>`` on stderr (also under ``--quiet``: it is not progress)."""
    print(f"warning: {message}", file=sys.stderr)


# --------------------------------------------------------------------------- frames
def parse_frames(text: str, option: str = "--frames") -> tuple[int | None, int | None]:
    """Parse a frame argument: ``A``, ``A:B`` (inclusive), ``A:`` or ``:B``, frames from 1.

    Parameters
    ----------
    text : str
        The argument's value.
    option : str
        Option name for the messages.

    Returns
    -------
    (int or None, int or None)
        First and last frame (MOT frame numbers, inclusive); None where open.

    Raises
    ------
    CommandError
        On malformed text, a frame below 1 (with the translation of the former 0-based
        ``START:STOP`` form of ``probyolox``), or ``B < A`` (exit status 2).

    Examples
    --------
    >>> parse_frames("5"), parse_frames("2:9"), parse_frames(":4"), parse_frames("3:")
    ((5, 5), (2, 9), (None, 4), (3, None))
    """
    parts = text.split(":")
    if len(parts) > 2:
        raise CommandError(f"{option} takes {FRAMES_HELP}; got {text!r}", 2)
    values: list[int | None] = []
    for part in parts:
        s = part.strip()
        if not s:
            values.append(None)
            continue
        try:
            values.append(int(s))
        except ValueError:
            raise CommandError(f"{option} takes {FRAMES_HELP}; got {text!r}", 2) from None
    if any(v is not None and v < 1 for v in values):
        hint = ""
        if len(values) == 2 and values[0] == 0 and (values[1] or 1) >= 1:
            stop = values[1]
            hint = (
                f"; the former 0-based START:STOP form {text!r} is now "
                f"'1:{stop if stop is not None else ''}'"
            )
        raise CommandError(f"{option} {text}: frames count from 1 ({FRAMES_HELP}){hint}", 2)
    if len(values) == 1:
        if values[0] is None:
            raise CommandError(f"{option} is empty ({FRAMES_HELP})", 2)
        return values[0], values[0]
    first, last = values
    if first is not None and last is not None and last < first:
        raise CommandError(f"{option} {text}: the last frame is before the first", 2)
    return first, last


def parse_frames_as_positions(text: str, option: str = "--frames") -> tuple[int, int | None]:
    """Parse a frame argument into 0-based ``(start, stop)`` positions, stop exclusive.

    Frame ``f`` of a video or image folder is position ``f - 1``; the result feeds APIs
    such as ``probyolox.runner.run_detection(frames=...)``.

    Examples
    --------
    >>> parse_frames_as_positions("399:795"), parse_frames_as_positions("10")
    ((398, 795), (9, 10))
    """
    first, last = parse_frames(text, option)
    return (0 if first is None else first - 1), last


def check_frames_available(
    requested: tuple[int | None, int | None],
    available: tuple[int, int] | None,
    where: str,
    option: str = "--frames",
) -> tuple[int, int | None]:
    """Check a requested frame range against the frames an input has.

    Parameters
    ----------
    requested : (int or None, int or None)
        From :func:`parse_frames`.
    available : (int, int) or None
        First and last frame of the input; None when unknown (nothing is checked).
    where : str
        The input, for the message (e.g. ``"vtest.avi"``).
    option : str
        Option name for the message.

    Returns
    -------
    (int, int or None)
        The first and last frame, open ends filled from `available` where known.

    Raises
    ------
    CommandError
        When the range reaches outside `available`.
    """
    first, last = requested
    if available is None:
        return (1 if first is None else first), last
    lo, hi = available
    first_ = lo if first is None else first
    last_ = hi if last is None else last
    if first_ < lo or last_ > hi or first_ > last_:
        shown = f"{first_}-{last_}" if first_ != last_ else f"{first_}"
        raise CommandError(
            f"{option}: frames {shown} are not all in {where}, which has frames {lo}-{hi}; "
            "choose frames inside that range"
        )
    return first_, last_


# --------------------------------------------------------------------------- outputs
def _make_parent(path: Path, option: str) -> None:
    parent = path.parent
    if parent.is_dir():
        return
    for above in (parent, *parent.parents):
        if above.exists():
            if not above.is_dir():
                raise CommandError(f"{option} {path}: {above} is a file, not a folder")
            break
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CommandError(
            f"{option} {path}: cannot create the folder {parent} ({describe_os_error(exc)})"
        ) from None


def prepare_output_file(path: Path, *, overwrite: bool, option: str = "--output") -> None:
    """Apply the output policy to a file output, before any work is done.

    Creates missing parent folders. Refuses a folder, and an existing file unless
    `overwrite`.

    Raises
    ------
    CommandError
        Naming the path and what to do.
    """
    if path.is_dir():
        raise CommandError(f"{option} {path}: is a folder; give a file name")
    if path.exists() and not overwrite:
        raise CommandError(
            f"{option} {path}: exists; pass --overwrite to replace it, or choose another path"
        )
    _make_parent(path, option)
    if not os.access(path.parent, os.W_OK):
        raise CommandError(f"{option} {path}: the folder {path.parent} is not writable")


#: Endings that name a file: a folder output with one of them is almost surely a mistake.
_FILE_ENDINGS = (".txt", ".json", ".csv", ".png", ".mp4", ".avi")


def prepare_output_dir(
    path: Path, *, option: str = "--output", why: str = "a folder input writes a file per sequence"
) -> None:
    """Create a folder output (and its parents), refusing an existing file or a file name."""
    if path.exists() and not path.is_dir():
        raise CommandError(f"{option} {path}: is a file, but {why} into a folder")
    _make_parent(path, option)
    if not path.exists() and path.suffix.lower() in _FILE_ENDINGS:
        raise CommandError(
            f"{option} {path}: {why}; give a folder name (without the {path.suffix} ending)"
        )
    try:
        path.mkdir(exist_ok=True)
    except OSError as exc:
        raise CommandError(f"{option} {path}: {describe_os_error(exc)}") from None
    if not os.access(path, os.W_OK):
        raise CommandError(f"{option} {path}: the folder is not writable; choose another {option}")


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes, hex (identifies an input in :class:`RunRecord`)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


class RunRecord:
    """The settings record of a folder output, and what each finished sequence came from.

    ``<folder>/utrack-run.json`` holds ``{"command", "settings", "sequences": {name:
    {"input", "sha256", "output", ...}}}``. A rerun with equal settings skips every
    sequence whose output exists and whose input (by SHA-256) and per-sequence facts are
    unchanged, and re-runs the others; a rerun with other settings is refused unless
    `overwrite`, which starts a new record.

    Parameters
    ----------
    folder : Path
        The output folder (created by the caller).
    command : str
        E.g. ``"utrack track"``; part of the settings.
    settings : mapping
        JSON-serialisable settings that change the results.
    overwrite : bool
        Replace a record of other settings instead of refusing.
    existing_outputs : list of Path
        Outputs this run would write that exist already; with no record they came from an
        unknown run and are refused unless `overwrite`.

    Raises
    ------
    CommandError
        On a record of other settings, a damaged record, or unrecorded existing outputs.
    """

    def __init__(
        self,
        folder: Path,
        *,
        command: str,
        settings: Mapping[str, Any],
        overwrite: bool,
        existing_outputs: list[Path],
    ) -> None:
        self.path = folder / RUN_RECORD
        self.data: dict[str, Any] = json.loads(
            json.dumps({"command": command, "settings": dict(settings)}, default=str)
        )
        self.sequences: dict[str, Any] = {}
        self.resumed = False
        if overwrite:
            return
        if not self.path.is_file():
            if existing_outputs:
                raise CommandError(
                    f"{folder}: already holds {existing_outputs[0].name} but no {RUN_RECORD} "
                    "settings record (written by another tool or an older utrack); pass "
                    "--overwrite to replace the results, or choose another --output"
                )
            return
        try:
            stored = json.loads(self.path.read_text(encoding="utf-8"))
            stored_settings = {"command": stored["command"], "settings": stored["settings"]}
            sequences = dict(stored.get("sequences", {}))
        except (ValueError, KeyError, TypeError, AttributeError):
            raise CommandError(
                f"{self.path}: damaged settings record; pass --overwrite to start again"
            ) from None
        if stored_settings != self.data:
            a, b = _flatten(stored_settings), _flatten(self.data)
            keys = sorted(
                (k.removeprefix("settings.") for k in set(a) | set(b) if a.get(k) != b.get(k)),
                key=lambda k: (k.count("."), k),
            )
            shown = ", ".join(keys[:6]) + (", ..." if len(keys) > 6 else "")
            raise CommandError(
                f"{folder}: holds results of other settings (differ in: {shown}); rerun with "
                "the same settings to resume, pass --overwrite to replace them, or choose "
                "another --output"
            )
        self.sequences = sequences
        self.resumed = True

    def is_done(self, name: str, facts: Mapping[str, Any], output: Path) -> bool:
        """Whether `name` finished with these per-sequence `facts` and its output exists."""
        entry = self.sequences.get(name)
        return bool(
            entry is not None
            and output.is_file()
            and entry.get("facts") == json.loads(json.dumps(dict(facts), default=str))
        )

    def mark_done(self, name: str, facts: Mapping[str, Any]) -> None:
        """Record that `name` finished (the record is rewritten atomically)."""
        self.sequences[name] = {"facts": json.loads(json.dumps(dict(facts), default=str))}
        self.save()

    def save(self) -> None:
        """Write the record atomically."""
        from ._common import write_json

        write_json(self.path, {**self.data, "sequences": self.sequences})


# --------------------------------------------------------------------------- inputs agree
def check_split_frames(
    detections: Path,
    span: tuple[int | None, int | None],
    seqinfo: Path,
    seq_length: int,
    split: str,
    frames: tuple[int, int],
) -> None:
    """Check that a detection file, its ``seqinfo.ini`` and the requested split agree.

    Parameters
    ----------
    detections : Path
        The detection file (for the message).
    span : (int or None, int or None)
        Its first and last frame (None, None: no rows; nothing to check).
    seqinfo : Path
        The ``seqinfo.ini`` the frame range comes from.
    seq_length : int
        Its ``seqLength``.
    split : str
        ``"all"``, ``"first-half"`` or ``"second-half"``.
    frames : (int, int)
        The split's first and last frame (inclusive).

    Raises
    ------
    CommandError
        When the detections reach beyond ``seqLength`` (typically: ground truth that is
        already cut to a half, such as ``gt_val_half``, used with ``--split``), or none of
        them lies in the split.
    """
    lo, hi = span
    if lo is None or hi is None:
        return
    if hi > seq_length:
        if split != "all":
            hint = (
                "this ground truth looks already cut to a half (like gt_val_half): use it "
                f"with --split all, or give the full sequences (e.g. MOT17/train) with "
                f"--split {split}"
            )
        else:
            hint = "the detections belong to a longer sequence; check --gt / --seqinfo"
        raise CommandError(
            f"{detections}: detections run to frame {hi}, but {seqinfo} says "
            f"seqLength={seq_length}; {hint}"
        )
    first, last = frames
    if hi < first or lo > last:
        raise CommandError(
            f"{detections}: detections cover frames {lo}-{hi}, none of the {split} frames "
            f"{first}-{last} of {seqinfo} (seqLength={seq_length}); detections already cut "
            "to a half need --split all with the ground truth of that half"
        )
