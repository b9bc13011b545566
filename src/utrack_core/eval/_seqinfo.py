"""MOTChallenge ``seqinfo.ini`` files: read, check, write (private helpers).

A sequence folder of the MOTChallenge layout is ``<seq>/seqinfo.ini`` plus
``<seq>/gt/gt.txt``; ``seqinfo.ini`` has one ``[Sequence]`` section whose
``seqLength`` key is the number of frames.
"""

from __future__ import annotations

import configparser
from collections.abc import Sequence
from pathlib import Path

from ..errors import FormatError, UtrackError

__all__ = ["SEQINFO_NAME", "find_sequences", "read_seqinfo", "seqinfo_length", "write_seqinfo"]

#: File name of the per-sequence metadata file.
SEQINFO_NAME = "seqinfo.ini"
#: Section that holds the metadata.
_SECTION = "Sequence"


class _CaseSensitiveParser(configparser.ConfigParser):
    """``ConfigParser`` that keeps the case of keys (``seqLength``, ``imWidth``)."""

    def optionxform(self, optionstr: str) -> str:
        return optionstr


def read_seqinfo(path: Path) -> dict[str, str]:
    """Return the ``[Sequence]`` section of a ``seqinfo.ini``, keys in file order."""
    if not path.is_file():
        raise UtrackError(
            f"missing {SEQINFO_NAME}: {path} does not exist; every sequence folder needs "
            f"a {SEQINFO_NAME} with a [{_SECTION}] section that gives seqLength"
        )
    parser = _CaseSensitiveParser(interpolation=None)
    try:
        parser.read_string(path.read_text(encoding="utf-8"), source=str(path))
    except configparser.Error as exc:
        raise FormatError(path, None, f"not a valid ini file ({exc})") from None
    if not parser.has_section(_SECTION):
        raise FormatError(path, None, f"has no [{_SECTION}] section")
    return dict(parser.items(_SECTION))


def seqinfo_length(info: dict[str, str], path: Path) -> int:
    """Return the ``seqLength`` of a parsed ``seqinfo.ini`` (a positive int)."""
    raw = info.get("seqLength")
    if raw is None:
        raise FormatError(path, None, "has no seqLength key in its [Sequence] section")
    try:
        length = int(raw)
    except ValueError:
        raise FormatError(path, None, f"seqLength must be an integer, got {raw!r}") from None
    if length < 1:
        raise FormatError(path, None, f"seqLength must be >= 1, got {length}")
    return length


def write_seqinfo(path: Path, info: dict[str, str]) -> None:
    """Write ``info`` as a ``[Sequence]`` section, one ``key=value`` per line, LF endings.

    The file is written atomically.
    """
    from ..io.atomic import atomic_write

    with atomic_write(path) as fh:
        fh.write(f"[{_SECTION}]\n" + "".join(f"{key}={value}\n" for key, value in info.items()))


def find_sequences(root: Path, sequences: Sequence[str] | None) -> list[str]:
    """Sequence folders under ``root``: the given names, or every subfolder that looks like one.

    A subfolder looks like a sequence when it holds a ``seqinfo.ini`` or a ``gt/`` folder;
    other subfolders (``seqmaps/``) are ignored. The names are returned sorted when
    discovered, in the given order otherwise.
    """
    if not root.is_dir():
        raise UtrackError(f"ground-truth folder {root} does not exist or is not a folder")
    if sequences is None:
        found = sorted(
            p.name
            for p in root.iterdir()
            if p.is_dir() and ((p / SEQINFO_NAME).is_file() or (p / "gt").is_dir())
        )
        if not found:
            raise UtrackError(
                f"no sequences found in {root}: expected subfolders <seq>/ holding "
                f"{SEQINFO_NAME} and gt/gt.txt"
            )
        return found
    if isinstance(sequences, str):
        raise UtrackError(f"sequences must be a list of names, got the string {sequences!r}")
    names = list(sequences)
    if not names:
        raise UtrackError("sequences must name at least one sequence, got an empty list")
    if len(set(names)) != len(names):
        raise UtrackError(f"sequences contains duplicates: {names}")
    missing = [name for name in names if not (root / name).is_dir()]
    if missing:
        import difflib

        known = sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
        close = difflib.get_close_matches(missing[0], known, n=2, cutoff=0.6)
        hint = f"; did you mean {' or '.join(close)}?" if close else ""
        raise UtrackError(
            f"sequence folder(s) not found in {root}: {', '.join(missing)}{hint} "
            f"(sequences there: {', '.join(known[:10]) or 'none'})"
        )
    return names
