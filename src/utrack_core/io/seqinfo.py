"""MOTChallenge ``seqinfo.ini``: the per-sequence metadata file.

A small line-based parser rather than :mod:`configparser`, so that every error names
its line::

    [Sequence]
    name=MOT17-02-FRCNN
    imDir=img1
    frameRate=30
    seqLength=600
    imWidth=1920
    imHeight=1080
    imExt=.jpg
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from types import MappingProxyType

from ..errors import FormatError
from . import _lines

__all__ = ["SeqInfo", "read_seqinfo"]

_SECTION = "sequence"
_REQUIRED = ("name", "frameRate", "seqLength", "imWidth", "imHeight")
#: Larger files are not metadata (seqinfo.ini files are about 100 bytes).
_MAX_BYTES = 1 << 20


@dataclass(frozen=True, slots=True, kw_only=True)
class SeqInfo:
    """The ``[Sequence]`` section of a ``seqinfo.ini``.

    Attributes
    ----------
    name : str
        Sequence name (``MOT17-02-FRCNN``).
    frame_rate : float
        Frames per second (``frameRate``).
    seq_length : int
        Number of frames (``seqLength``); frames are numbered 1 to `seq_length`.
    im_width, im_height : int
        Image size in pixels (``imWidth``, ``imHeight``).
    im_dir : str or None
        Image folder (``imDir``), if given.
    im_ext : str or None
        Image file extension (``imExt``), if given.
    fields : mapping of str to str
        Every key of the section as written (case kept), values stripped.
    """

    name: str
    frame_rate: float
    seq_length: int
    im_width: int
    im_height: int
    im_dir: str | None = None
    im_ext: str | None = None
    fields: MappingProxyType[str, str] = field(default_factory=lambda: MappingProxyType({}))


def read_seqinfo(path: str | os.PathLike[str]) -> SeqInfo:
    r"""Read a MOTChallenge ``seqinfo.ini``.

    Parameters
    ----------
    path : str or PathLike
        An ini file with a ``[Sequence]`` section holding ``name``, ``frameRate``,
        ``seqLength``, ``imWidth`` and ``imHeight`` (keys match case-insensitively;
        ``imDir``, ``imExt`` and other keys are optional). Lines starting with ``;`` or
        ``#`` are comments; other sections are ignored.

    Returns
    -------
    SeqInfo

    Raises
    ------
    FormatError
        Naming the file and line: a line that is neither a section, a comment nor
        ``key=value``; a key repeated in the section; a missing ``[Sequence]`` section
        or required key (reported at the section header, or line 1); a value that is not
        a positive integer (``seqLength``, ``imWidth``, ``imHeight``) or a positive
        number (``frameRate``); a file that is not UTF-8 text.
    OSError
        When the file cannot be read.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = os.path.join(tempfile.mkdtemp(), "seqinfo.ini")
    >>> _ = Path(path).write_text("[Sequence]\nname=S\nframeRate=30\nseqLength=600\n"
    ...                           "imWidth=1920\nimHeight=1080\n")
    >>> info = read_seqinfo(path)
    >>> info.name, info.seq_length, info.frame_rate, (info.im_width, info.im_height)
    ('S', 600, 30.0, (1920, 1080))
    """
    name = os.fspath(path)
    with open(name, "rb") as stream:
        data = stream.read(_MAX_BYTES + 1)
    if len(data) > _MAX_BYTES:
        raise FormatError(name, 1, f"file is larger than {_MAX_BYTES} bytes; not a seqinfo.ini")
    text = _lines.decode_text(data, name, 1)
    if text.startswith("\ufeff"):
        text = text[1:]
    section: str | None = None
    section_line = 0
    values: dict[str, tuple[str, str, int]] = {}  # lower key -> (key, value, line)
    lines = text.split("\n")
    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line[0] in ";#":
            continue
        if line.startswith("["):
            if not line.endswith("]") or len(line) < 3:
                raise FormatError(name, number, f"malformed section header {_lines.show(line)}")
            section = line[1:-1].strip().lower()
            if section == _SECTION:
                if section_line:
                    raise FormatError(
                        name,
                        number,
                        f"second [Sequence] section (the first is on line {section_line})",
                    )
                section_line = number
            continue
        key, sep, value = line.partition("=")
        key = key.strip()
        if not sep or not key:
            raise FormatError(name, number, f"expected 'key=value', got {_lines.show(line)}")
        if section is None:
            raise FormatError(name, number, "key=value before any [section] header")
        if section != _SECTION:
            continue
        lower = key.lower()
        if lower in values:
            raise FormatError(
                name, number, f"key {key!r} repeated (first on line {values[lower][2]})"
            )
        values[lower] = (key, value.strip(), number)
    if not section_line:
        raise FormatError(name, 1, "no [Sequence] section")
    missing = [k for k in _REQUIRED if k.lower() not in values]
    if missing:
        raise FormatError(
            name, section_line, f"[Sequence] lacks the required key(s) {', '.join(missing)}"
        )

    def positive_int(key: str) -> int:
        _, raw, number = values[key.lower()]
        if not raw.isascii() or not raw.isdigit() or len(raw) > 18 or int(raw) < 1:
            raise FormatError(
                name, number, f"{key} must be a positive integer, got {_lines.show(raw)}"
            )
        return int(raw)

    _, rate_text, rate_line = values["framerate"]
    try:
        rate = float(rate_text) if rate_text.isascii() and "_" not in rate_text else math.nan
    except ValueError:
        rate = math.nan
    if not (math.isfinite(rate) and rate > 0):
        raise FormatError(
            name, rate_line, f"frameRate must be a positive number, got {_lines.show(rate_text)}"
        )
    seq_name = values["name"][1]
    if not seq_name:
        raise FormatError(name, values["name"][2], "name must not be empty")
    return SeqInfo(
        name=seq_name,
        frame_rate=rate,
        seq_length=positive_int("seqLength"),
        im_width=positive_int("imWidth"),
        im_height=positive_int("imHeight"),
        im_dir=values["imdir"][1] if "imdir" in values else None,
        im_ext=values["imext"][1] if "imext" in values else None,
        fields=MappingProxyType({k: v for k, v, _ in values.values()}),
    )
