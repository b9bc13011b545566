"""BDD100K box-tracking files in the Scalabel JSON format.

A file is a JSON list of frames (or a Scalabel dataset object ``{"frames": [...]}``)::

    [{"videoName": "b1c66a42-6f7d68ca", "name": "b1c66a42-6f7d68ca-0000001.jpg",
      "frameIndex": 0,
      "labels": [{"id": "00122062", "category": "car", "score": 0.98,
                  "attributes": {"occluded": false, "truncated": true, "crowd": false},
                  "box2d": {"x1": 0.0, "y1": 346.5, "x2": 75.4, "y2": 407.4}}]}, ...]

Class ids, distractor categories and crowd handling follow TrackEval
``trackeval/datasets/bdd100k.py`` (MIT, (c) 2020 Jonathon Luiten); changes: the
``frameIndex`` key of the current BDD100K toolkit is read (TrackEval's legacy ``index``
too), the ``crowd`` attribute is read in either case, and one file may hold several
videos.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Generator, Iterable, Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

from .._typing import BoolArray
from ..errors import FormatError, UtrackError
from . import _lines
from ._lines import MAX_INTEGER
from .annotations import UNKNOWN, Annotations, LabelledRows
from .atomic import atomic_write

__all__ = [
    "BDD100K_CLASS_IDS",
    "BDD100K_DISTRACTOR_CLASSES",
    "BDD100K_TRACKING_CLASSES",
    "read_bdd100k",
    "write_bdd100k",
]

#: Category name -> class id, as ``class_name_to_class_id`` in TrackEval's BDD100K dataset.
BDD100K_CLASS_IDS: Mapping[str, int] = MappingProxyType(
    {
        "pedestrian": 1,
        "rider": 2,
        "other person": 3,
        "car": 4,
        "bus": 5,
        "truck": 6,
        "train": 7,
        "trailer": 8,
        "other vehicle": 9,
        "motorcycle": 10,
        "bicycle": 11,
    }
)
#: The eight evaluated BDD100K MOT classes (super-categories: human = pedestrian, rider;
#: vehicle = car, truck, bus, train; bike = motorcycle, bicycle).
BDD100K_TRACKING_CLASSES = (
    "pedestrian",
    "rider",
    "car",
    "truck",
    "bus",
    "train",
    "motorcycle",
    "bicycle",
)
#: Categories that are never targets; TrackEval turns such ground truth into ignore
#: regions, like crowd boxes.
BDD100K_DISTRACTOR_CLASSES = ("other person", "trailer", "other vehicle")

_WS = re.compile(r"[ \t\n\r]*")
_INT_TEXT = re.compile(r"[+-]?[0-9]{1,18}\Z")
#: Larger JSON files are refused rather than loaded (BDD100K val is ~60 MB per split
#: when stored as one file; one video is ~1 MB).
_MAX_BYTES = 1 << 31


def _json_type(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    return "object"


class _Cursor:
    """JSON text with an incremental offset -> line number map."""

    def __init__(self, text: str, path: str) -> None:
        self.text = text
        self.path = path
        self.decoder = json.JSONDecoder()
        self._pos = 0
        self._line = 1

    def line(self, pos: int) -> int:
        if pos < self._pos:
            self._pos, self._line = 0, 1
        self._line += self.text.count("\n", self._pos, pos)
        self._pos = pos
        return self._line

    def skip(self, pos: int) -> int:
        match = _WS.match(self.text, pos)
        return pos if match is None else match.end()

    def error(self, pos: int, message: str) -> FormatError:
        return FormatError(self.path, self.line(min(pos, len(self.text))), message)

    def decode(self, pos: int) -> tuple[Any, int]:
        try:
            return self.decoder.raw_decode(self.text, pos)
        except json.JSONDecodeError as exc:
            return_line = exc.lineno
            raise FormatError(
                self.path, return_line, f"invalid JSON: {exc.msg} (column {exc.colno})"
            ) from None
        except RecursionError:
            raise self.error(pos, "invalid JSON: nested too deeply") from None
        except ValueError as exc:  # e.g. an integer with more than 4300 digits
            raise self.error(pos, f"invalid JSON value: {exc}") from None

    def expect(self, pos: int, char: str, what: str) -> None:
        if not self.text.startswith(char, pos):
            found = "end of file (truncated?)" if pos >= len(self.text) else repr(self.text[pos])
            raise self.error(pos, f"invalid JSON: expected {what}, found {found}")


def _iter_array(cur: _Cursor, pos: int) -> Generator[tuple[int, Any], None, int]:
    """Yield ``(line, element)`` of the JSON array at `pos`; return the end offset."""
    pos = cur.skip(pos + 1)
    if cur.text.startswith("]", pos):
        return pos + 1
    while True:
        value, end = cur.decode(pos)
        yield cur.line(pos), value
        pos = cur.skip(end)
        if cur.text.startswith(",", pos):
            pos = cur.skip(pos + 1)
            continue
        cur.expect(pos, "]", "',' or ']' after a frame")
        return pos + 1


def _iter_dataset(cur: _Cursor, pos: int) -> Generator[tuple[int, Any], None, int]:
    """Yield the frames of a Scalabel dataset object ``{"frames": [...], ...}``."""
    start = pos
    found = False
    pos = cur.skip(pos + 1)
    if not cur.text.startswith("}", pos):
        while True:
            cur.expect(pos, '"', "a key string")
            key, end = cur.decode(pos)
            pos = cur.skip(end)
            cur.expect(pos, ":", "':'")
            pos = cur.skip(pos + 1)
            if key == "frames":
                if found:
                    raise cur.error(pos, "the 'frames' key appears twice")
                cur.expect(pos, "[", "a list of frames after 'frames'")
                found = True
                end = yield from _iter_array(cur, pos)
            else:
                _, end = cur.decode(pos)
            pos = cur.skip(end)
            if cur.text.startswith(",", pos):
                pos = cur.skip(pos + 1)
                continue
            cur.expect(pos, "}", "',' or '}'")
            break
    if not found:
        raise cur.error(start, "JSON object has no 'frames' list (not a Scalabel file?)")
    return pos + 1


def _iter_records(cur: _Cursor) -> Generator[tuple[int, Any], None, None]:
    pos = cur.skip(0)
    if pos >= len(cur.text):
        return
    if cur.text.startswith("[", pos):
        end = yield from _iter_array(cur, pos)
    elif cur.text.startswith("{", pos):
        end = yield from _iter_dataset(cur, pos)
    else:
        raise cur.error(pos, "expected a JSON list of frames (or an object with a 'frames' list)")
    end = cur.skip(end)
    if end < len(cur.text):
        raise cur.error(end, "unexpected data after the end of the JSON value")


def _quote(value: object) -> str:
    """Format a JSON value for an error message (strings quoted, others as repr)."""
    if isinstance(value, str):
        return _lines.show(value)
    text = repr(value)
    return text if len(text) <= 40 else text[:40] + "..."


def _number(value: object) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        out = float(value)
    except OverflowError:
        return None
    return out if math.isfinite(out) else None


def _track_id(value: object) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value if abs(value) <= MAX_INTEGER else None
    if isinstance(value, str):
        text = value.strip()
        if text.isascii() and _INT_TEXT.match(text):
            return int(text)
    return None


def _parse_frame(
    record: object, line: int, index: int, path: str, class_map: Mapping[str, int]
) -> tuple[str, int, Annotations]:
    where = f"frame record {index}"

    def fail(message: str) -> FormatError:
        return FormatError(path, line, f"{where}: {message}")

    if not isinstance(record, dict):
        raise fail(f"must be a JSON object, got {_json_type(record)}")
    video = record.get("videoName")
    if not isinstance(video, str):
        raise fail(
            "missing 'videoName'"
            if video is None
            else f"'videoName' must be a string, got {_json_type(video)}"
        )
    key = "frameIndex" if "frameIndex" in record else "index"
    frame_index = record.get(key)
    if (
        isinstance(frame_index, bool)
        or not isinstance(frame_index, int)
        or not (0 <= frame_index < MAX_INTEGER)
    ):
        raise fail(
            "missing 'frameIndex'"
            if frame_index is None
            else f"'{key}' must be an integer >= 0, got {_quote(frame_index)}"
        )
    where = f"frame record {index} (videoName {_lines.show(video)}, frameIndex {frame_index})"
    labels = record.get("labels")
    if labels is None:
        labels = []
    if not isinstance(labels, list):
        raise fail(f"'labels' must be a list, got {_json_type(labels)}")
    n = len(labels)
    ids = np.empty(n, dtype=np.int64)
    boxes = np.empty((n, 4))
    scores = np.ones(n)
    classes = np.empty(n, dtype=np.int64)
    ignore = np.zeros(n, dtype=np.bool_)
    seen: dict[int, int] = {}
    for j, label in enumerate(labels):
        at = f"labels[{j}]"
        if not isinstance(label, dict):
            raise fail(f"{at} must be a JSON object, got {_json_type(label)}")
        track = _track_id(label.get("id"))
        if track is None:
            raise fail(
                f"{at}: 'id' must be an integer or a string of digits, got "
                f"{_quote(label.get('id'))}"
            )
        if track in seen:
            raise fail(f"{at}: track id {track} repeats labels[{seen[track]}]")
        seen[track] = j
        category = label.get("category")
        if not isinstance(category, str) or category not in class_map:
            raise fail(
                f"{at}: unknown category {_quote(category)}; known: "
                f"{sorted(class_map)} (pass class_map= to read other categories)"
            )
        box = label.get("box2d")
        if not isinstance(box, dict):
            raise fail(f"{at}: 'box2d' must be an object with x1, y1, x2, y2")
        coords = [_number(box.get(k)) for k in ("x1", "y1", "x2", "y2")]
        if any(c is None for c in coords):
            raise fail(f"{at}: box2d x1, y1, x2, y2 must be finite numbers, got {box!r:.120}")
        x1, y1, x2, y2 = (float(c) for c in coords)  # type: ignore[arg-type]
        if x2 < x1 or y2 < y1:
            raise fail(f"{at}: box2d must have x1 <= x2 and y1 <= y2, got {[x1, y1, x2, y2]}")
        if "score" in label:
            score = _number(label["score"])
            if score is None:
                raise fail(f"{at}: 'score' must be a finite number, got {label['score']!r:.40}")
            scores[j] = score
        attributes = label.get("attributes")
        if attributes is None:
            attributes = {}
        if not isinstance(attributes, dict):
            raise fail(f"{at}: 'attributes' must be an object, got {_json_type(attributes)}")
        crowd = attributes.get("crowd", attributes.get("Crowd", False)) is True
        ids[j] = track
        boxes[j] = (x1, y1, x2, y2)
        classes[j] = class_map[category]
        ignore[j] = crowd or category in BDD100K_DISTRACTOR_CLASSES
    ann = Annotations._trusted(ids, boxes, scores, classes, np.full(n, float(UNKNOWN)), ignore)
    return video, frame_index, ann


def _check_class_map(class_map: Mapping[str, int] | None) -> Mapping[str, int]:
    if class_map is None:
        return BDD100K_CLASS_IDS
    out = dict(class_map)
    for name, value in out.items():
        if (
            not isinstance(name, str)
            or isinstance(value, bool)
            or not isinstance(value, (int, np.integer))
        ):
            raise UtrackError(f"class_map must map str to int, got {name!r}: {value!r}")
    if len(set(out.values())) != len(out):
        raise UtrackError(f"class_map assigns one class id to several categories: {out}")
    return out


def read_bdd100k(
    path: str | os.PathLike[str], *, class_map: Mapping[str, int] | None = None
) -> dict[str, list[tuple[int, Annotations]]]:
    """Read BDD100K box-tracking labels or predictions (Scalabel JSON).

    Parameters
    ----------
    path : str or PathLike
        A JSON list of frame objects (``videoName``, ``frameIndex``, ``labels``), or a
        Scalabel dataset object with a ``frames`` list. Each label has ``id`` (an
        integer, or a string of digits such as ``"00122062"``), ``category``, ``box2d``
        (``x1, y1, x2, y2`` pixels) and optionally ``score`` and ``attributes``.
    class_map : mapping of str to int, optional
        Category name -> class id. Default :data:`BDD100K_CLASS_IDS` (TrackEval's ids,
        including the distractor categories).

    Returns
    -------
    dict of str to list of (int, Annotations)
        Per video name (in order of first appearance), its frames in increasing order.
        The frame number is ``frameIndex + 1``, so that frames count from 1 as in
        MOTChallenge and the image ``<video>-0000001.jpg`` is frame 1. ``boxes`` are
        ``box2d`` as written (xyxy pixels, no +1 pixel convention); ``scores`` the
        ``score`` field or 1 when absent (ground truth); ``labels`` from `class_map`;
        ``visibility`` -1; ``ignore`` True for crowd boxes (attribute ``crowd`` or
        ``Crowd`` true) and for the categories in :data:`BDD100K_DISTRACTOR_CLASSES`
        (TrackEval uses those ground-truth boxes as ignore regions, whatever the file
        role). Frames listed with no labels are kept (empty Annotations).

    Raises
    ------
    FormatError
        Naming the file and the line where the offending frame record starts: invalid
        UTF-8 or JSON (also truncated files), a frame record or label of the wrong shape,
        a missing or non-integer ``videoName``/``frameIndex``/``id``, an unknown
        category, a non-finite or inverted box, a track id repeated within a frame, or
        a frame listed twice.
    OSError
        When the file cannot be read.

    Notes
    -----
    An empty file gives ``{}``. The whole file is loaded (JSON cannot be streamed by
    the standard library); one BDD100K video is about 1 MB.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> path = os.path.join(tempfile.mkdtemp(), "video.json")
    >>> _ = Path(path).write_text(
    ...     '[{"videoName": "v", "frameIndex": 0, "labels": [{"id": "0042", '
    ...     '"category": "car", "box2d": {"x1": 1, "y1": 2, "x2": 3, "y2": 4}}]}]')
    >>> frame, gt = read_bdd100k(path)["v"][0]
    >>> frame, gt.ids.tolist(), gt.labels.tolist(), gt.boxes.tolist()
    (1, [42], [4], [[1.0, 2.0, 3.0, 4.0]])
    """
    name = os.fspath(path)
    mapping = _check_class_map(class_map)
    with open(name, "rb") as stream:
        data = stream.read(_MAX_BYTES + 1)
    if len(data) > _MAX_BYTES:
        raise FormatError(name, 1, f"file is larger than {_MAX_BYTES} bytes")
    text = _lines.decode_text(data, name, 1)
    if text.startswith("\ufeff"):
        text = text[1:]
    cursor = _Cursor(text, name)
    videos: dict[str, dict[int, tuple[int, Annotations]]] = {}
    for index, (line, record) in enumerate(_iter_records(cursor)):
        video, frame_index, ann = _parse_frame(record, line, index, name, mapping)
        frames = videos.setdefault(video, {})
        if frame_index in frames:
            raise FormatError(
                name,
                line,
                f"frame record {index}: videoName {_lines.show(video)} frameIndex "
                f"{frame_index} appears twice (first on line {frames[frame_index][0]})",
            )
        frames[frame_index] = (line, ann)
    return {
        video: [(fi + 1, frames[fi][1]) for fi in sorted(frames)]
        for video, frames in videos.items()
    }


def _labels_json(rows: LabelledRows, names: Mapping[int, str], where: str) -> list[dict[str, Any]]:
    boxes = np.asarray(rows.boxes, dtype=np.float64)
    scores = np.asarray(rows.scores, dtype=np.float64)
    if not (np.isfinite(boxes).all() and np.isfinite(scores).all()):
        raise UtrackError(f"{where}: boxes and scores must be finite")
    ignore: BoolArray | None = getattr(rows, "ignore", None)
    out = []
    for k, (track, label) in enumerate(
        zip(np.asarray(rows.ids).tolist(), np.asarray(rows.labels).tolist(), strict=True)
    ):
        category = names.get(label)
        if category is None:
            raise UtrackError(
                f"{where}: label {label} has no category in the class map "
                f"{dict(sorted((v, n) for v, n in names.items()))}; pass class_map="
            )
        x1, y1, x2, y2 = boxes[k].tolist()
        item: dict[str, Any] = {
            "id": str(track),
            "category": category,
            "score": float(scores[k]),
            "box2d": {"x1": x1, "y1": y1, "x2": x2, "y2": y2},
        }
        if ignore is not None and bool(ignore[k]) and category not in BDD100K_DISTRACTOR_CLASSES:
            item["attributes"] = {"crowd": True}
        out.append(item)
    return out


def write_bdd100k(
    path: str | os.PathLike[str],
    videos: Mapping[str, Iterable[tuple[int, LabelledRows]]],
    *,
    class_map: Mapping[str, int] | None = None,
    legacy_index: bool = False,
) -> None:
    """Write tracker results (or annotations) as BDD100K Scalabel JSON, atomically.

    Parameters
    ----------
    path : str or PathLike
        Target file (replaced only when everything was written).
    videos : mapping of str to iterable of (int, Tracks)
        Per video name, ``(frame, tracks)`` pairs in strictly increasing frame order
        (frame = ``frameIndex + 1``); ``tracks`` is a :class:`~utrack_core.tracks.Tracks`
        or :class:`Annotations` (ids, xyxy pixel boxes, scores, class ids). Every pair
        becomes a frame record, empty ones included.
    class_map : mapping of str to int, optional
        Category name -> class id used to name ``labels``; default
        :data:`BDD100K_CLASS_IDS`. Tracks of a class-agnostic tracker (label 0) need
        e.g. ``class_map={"pedestrian": 0}``.
    legacy_index : bool
        Also write the ``index`` key that TrackEval's BDD100K reader sorts by (the
        current toolkit uses ``frameIndex``, always written).

    Raises
    ------
    UtrackError
        For a label without category, non-finite boxes or scores, frames out of order,
        or an invalid class map. Nothing is written then.
    TypeError
        If `videos` is not a mapping of video names.

    Notes
    -----
    Each frame record is ``{"videoName", "name": "<video>-<frame:07d>.jpg",
    "frameIndex", "labels": [{"id", "category", "score", "box2d"}]}``; ids are written
    as strings, floats exactly (shortest ``repr``). Rows of an :class:`Annotations`
    marked ``ignore`` get the attribute ``crowd: true`` (unless their category is a
    distractor), so that ground truth survives a round trip.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> gt = Annotations(ids=[42], boxes=[[1.0, 2.0, 3.0, 4.5]], labels=[4])
    >>> path = os.path.join(tempfile.mkdtemp(), "video.json")
    >>> write_bdd100k(path, {"v": [(1, gt)]})
    >>> read_bdd100k(path)["v"][0][1].equals(gt.__class__(ids=[42], boxes=[[1, 2, 3, 4.5]],
    ...     labels=[4], scores=[1.0]))
    True
    """
    if not isinstance(videos, Mapping):
        raise TypeError(f"videos must map video names to (frame, tracks) pairs, got {type(videos)}")
    mapping = _check_class_map(class_map)
    names = {int(v): k for k, v in mapping.items()}
    with atomic_write(path) as handle:
        handle.write("[")
        separator = "\n"
        for video, pairs in videos.items():
            if not isinstance(video, str) or not video:
                raise UtrackError(f"video names must be non-empty strings, got {video!r}")
            previous = 0
            for item in pairs:
                if not isinstance(item, tuple) or len(item) != 2:
                    raise TypeError(f"pairs must hold (frame, tracks) tuples, got {item!r:.80}")
                frame, rows = item
                if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)):
                    raise TypeError(f"frame must be an int, got {type(frame).__name__}")
                if frame <= previous:
                    raise UtrackError(
                        f"video {video!r}: frames must be strictly increasing and >= 1, "
                        f"got frame {frame} after {previous}"
                    )
                previous = int(frame)
                record: dict[str, Any] = {
                    "videoName": video,
                    "name": f"{video}-{previous:07d}.jpg",
                    "frameIndex": previous - 1,
                }
                if legacy_index:
                    record["index"] = previous - 1
                record["labels"] = _labels_json(rows, names, f"video {video!r} frame {previous}")
                handle.write(separator + json.dumps(record, allow_nan=False))
                separator = ",\n"
        handle.write("\n]\n")
