"""Scalabel (BDD100K) box-tracking JSON -> the files TrackEval's ``BDD100K`` dataset reads.

TrackEval's ``BDD100K`` class reads one JSON list per video, ``<seq>.json``, whose frames
carry ``"index"`` and whose gt labels carry ``attributes["Crowd"]`` (the BDD100K format
of 2020). Current BDD100K releases are Scalabel JSON: a list of frames (or an object with
a ``"frames"`` list) with ``"videoName"``, ``"frameIndex"``, and labels with ``"id"``,
``"category"``, ``"box2d": {x1, y1, x2, y2}`` and ``attributes["crowd"]``, all videos in
one file or one file per video. This module converts the second into the first:

* frames are grouped by ``videoName`` and ordered by ``frameIndex`` (``"index"`` is
  accepted too); the prediction frames are aligned to the gt frames, a gt frame without
  predictions gets an empty list;
* label ids (strings in Scalabel) become small integers, per video and per side, in order
  of first appearance; TrackEval only needs them to be consistent;
* ``Crowd`` is taken from ``attributes["crowd"]`` (or ``"Crowd"``), default False.

This is private; :func:`utrack_core.eval.evaluate_bdd100k` is the public entry point.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import FormatError, UtrackError

__all__ = ["BDD100K_CATEGORIES", "load_videos", "write_trackeval_files"]

#: Category names TrackEval's BDD100K dataset knows (its ``class_name_to_class_id``);
#: "other person", "trailer" and "other vehicle" are its distractor classes.
BDD100K_CATEGORIES: frozenset[str] = frozenset(
    {
        "pedestrian",
        "rider",
        "other person",
        "car",
        "bus",
        "truck",
        "train",
        "trailer",
        "other vehicle",
        "motorcycle",
        "bicycle",
    }
)

# Frames of one video: {frame index: (file, record number, labels)}.
_Video = dict[int, tuple[Path, int, list[dict[str, Any]]]]


def _json_files(path: Path, what: str) -> list[Path]:
    if path.is_dir():
        files = sorted(path.glob("*.json"))
        if not files:
            raise UtrackError(f"{what} folder {path} holds no *.json files")
        return files
    if not path.is_file():
        raise UtrackError(f"{what} {path} does not exist")
    return [path]


def _frame_index(frame: Mapping[str, Any], file: Path, record: int) -> int:
    for key in ("frameIndex", "index"):
        value = frame.get(key)
        if value is not None:
            if isinstance(value, bool) or not isinstance(value, int):
                raise FormatError(file, record, f"{key} must be an integer, got {value!r}")
            return value
    raise FormatError(file, record, "frame has neither 'frameIndex' nor 'index'")


def load_videos(path: Path, what: str) -> dict[str, _Video]:
    """Read Scalabel frames from a file or a folder of ``*.json``, grouped by video."""
    videos: dict[str, _Video] = {}
    for file in _json_files(path, what):
        try:
            data = json.loads(file.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise FormatError(file, exc.lineno, f"not valid JSON ({exc.msg})") from None
        if isinstance(data, dict) and "frames" in data:
            data = data["frames"]
        if not isinstance(data, list):
            raise FormatError(
                file, None, "expected a JSON list of frames (Scalabel) or an object with 'frames'"
            )
        for record, frame in enumerate(data, start=1):
            if not isinstance(frame, dict):
                raise FormatError(file, record, "a frame must be a JSON object")
            video = frame.get("videoName")
            if not isinstance(video, str) or not video:
                raise FormatError(file, record, "frame has no 'videoName' string")
            index = _frame_index(frame, file, record)
            labels = frame.get("labels") or []
            if not isinstance(labels, list):
                raise FormatError(file, record, "'labels' must be a list")
            frames = videos.setdefault(video, {})
            if index in frames:
                raise FormatError(file, record, f"video {video!r} has frame index {index} twice")
            frames[index] = (file, record, labels)
    return videos


def _box(label: Mapping[str, Any], file: Path, record: int) -> dict[str, float]:
    box = label.get("box2d")
    if not isinstance(box, dict):
        raise FormatError(file, record, f"label {label.get('id')!r} has no 'box2d'")
    out: dict[str, float] = {}
    for key in ("x1", "y1", "x2", "y2"):
        value = box.get(key)
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise FormatError(file, record, f"box2d.{key} must be a finite number, got {value!r}")
        out[key] = float(value)
    if out["x2"] < out["x1"] or out["y2"] < out["y1"]:
        raise FormatError(file, record, f"box2d must have x1 <= x2 and y1 <= y2, got {out}")
    return out


def _convert(video: _Video, order: Sequence[int], *, is_gt: bool) -> list[dict[str, Any]]:
    ids: dict[str, int] = {}
    frames: list[dict[str, Any]] = []
    for position, index in enumerate(order):
        labels_out: list[dict[str, Any]] = []
        if index in video:
            file, record, labels = video[index]
            for label in labels:
                if not isinstance(label, dict):
                    raise FormatError(file, record, "a label must be a JSON object")
                category = label.get("category")
                if category not in BDD100K_CATEGORIES:
                    raise FormatError(
                        file,
                        record,
                        f"unknown category {category!r}; TrackEval's BDD100K evaluation knows "
                        f"{sorted(BDD100K_CATEGORIES)}",
                    )
                raw_id = label.get("id")
                if raw_id is None:
                    raise FormatError(file, record, f"a {category} label has no 'id'")
                track = ids.setdefault(str(raw_id), len(ids))
                out: dict[str, Any] = {
                    "category": category,
                    "id": track,
                    "box2d": _box(label, file, record),
                }
                if is_gt:
                    attributes = label.get("attributes") or {}
                    crowd = attributes.get("crowd", attributes.get("Crowd", False))
                    out["attributes"] = {"Crowd": bool(crowd)}
                labels_out.append(out)
        frames.append({"index": position, "labels": labels_out})
    return frames


def write_trackeval_files(
    gt: Mapping[str, _Video], predictions: Mapping[str, _Video], gt_dir: Path, tracker_dir: Path
) -> dict[str, str]:
    """Write ``gt_dir/<seq>.json`` and ``tracker_dir/<seq>.json`` for every gt video.

    Returns ``{seq: videoName}``; ``seq`` is a zero-padded counter in sorted video order,
    so that video names never have to be valid file names.
    """
    missing = sorted(set(gt) - set(predictions))
    if missing:
        raise UtrackError(
            f"no predictions for {len(missing)} ground-truth video(s): {', '.join(missing[:10])}"
            + (" ..." if len(missing) > 10 else "")
        )
    names: dict[str, str] = {}
    width = max(5, len(str(len(gt))))
    for k, video in enumerate(sorted(gt)):
        order = sorted(gt[video])
        extra = sorted(set(predictions[video]) - set(order))
        if extra:
            file, record, _ = predictions[video][extra[0]]
            raise FormatError(
                file,
                record,
                f"video {video!r}: predicted frame index {extra[0]} has no ground-truth frame",
            )
        seq = f"{k:0{width}d}"
        names[seq] = video
        for folder, frames in (
            (gt_dir, _convert(gt[video], order, is_gt=True)),
            (tracker_dir, _convert(predictions[video], order, is_gt=False)),
        ):
            (folder / f"{seq}.json").write_text(json.dumps(frames), encoding="utf-8")
    return names
