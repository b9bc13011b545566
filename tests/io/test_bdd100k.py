"""BDD100K box-tracking files (Scalabel JSON)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from utrack_core.errors import FormatError, UtrackError
from utrack_core.io import (
    BDD100K_CLASS_IDS,
    BDD100K_DISTRACTOR_CLASSES,
    BDD100K_TRACKING_CLASSES,
    Annotations,
    read_bdd100k,
    write_bdd100k,
)
from utrack_core.tracks import Tracks


def _label(i: object = "1", cat: str = "car", **extra: Any) -> dict[str, Any]:
    out: dict[str, Any] = {"id": i, "category": cat, "box2d": {"x1": 1, "y1": 2, "x2": 3, "y2": 4}}
    out.update(extra)
    return out


def _frame(index: int = 0, labels: list[Any] | None = None, video: str = "v") -> dict[str, Any]:
    return {
        "videoName": video,
        "name": f"{video}-{index + 1:07d}.jpg",
        "frameIndex": index,
        "labels": labels if labels is not None else [],
    }


def _dump(path: Path, data: object, *, indent: int | None = None) -> Path:
    path.write_text(json.dumps(data, indent=indent), encoding="utf-8")
    return path


def test_class_map_is_trackevals() -> None:
    assert set(BDD100K_TRACKING_CLASSES) | set(BDD100K_DISTRACTOR_CLASSES) == set(BDD100K_CLASS_IDS)
    assert [BDD100K_CLASS_IDS[c] for c in BDD100K_TRACKING_CLASSES] == [1, 2, 4, 6, 5, 7, 10, 11]


def test_read_golden(tmp_path: Path) -> None:
    frames = [
        _frame(1, [_label("00122062", "car", score=0.5), _label(7, "pedestrian")]),
        _frame(0, [_label("3", "rider", attributes={"crowd": True}), _label("4", "trailer")]),
        _frame(0, [], video="w"),
    ]
    got = read_bdd100k(_dump(tmp_path / "a.json", frames))
    assert list(got) == ["v", "w"]
    assert [f for f, _ in got["v"]] == [1, 2]  # frame = frameIndex + 1, sorted
    first, second = got["v"][0][1], got["v"][1][1]
    assert first.ids.tolist() == [3, 4]
    assert first.labels.tolist() == [2, 8]
    assert first.ignore.tolist() == [True, True]  # crowd; distractor category
    assert second.ids.tolist() == [122062, 7]
    assert second.scores.tolist() == [0.5, 1.0]  # ground truth without score -> 1
    np.testing.assert_array_equal(second.boxes, [[1, 2, 3, 4]] * 2)
    assert second.visibility.tolist() == [-1.0, -1.0]
    assert len(got["w"][0][1]) == 0


def test_legacy_trackeval_keys(tmp_path: Path) -> None:
    frames = [{"videoName": "v", "index": 4, "labels": [_label(attributes={"Crowd": True})]}]
    ((frame, ann),) = read_bdd100k(_dump(tmp_path / "a.json", frames))["v"]
    assert frame == 5 and ann.ignore.tolist() == [True]


def test_scalabel_dataset_object(tmp_path: Path) -> None:
    data = {"config": {"attributes": [{"name": "frames"}]}, "frames": [_frame(0, [_label()])]}
    got = read_bdd100k(_dump(tmp_path / "a.json", data, indent=2))
    assert [f for f, _ in got["v"]] == [1]
    with pytest.raises(FormatError, match=r"a.json:1: JSON object has no 'frames' list"):
        read_bdd100k(_dump(tmp_path / "a.json", {"config": {}}))


def test_custom_class_map(tmp_path: Path) -> None:
    path = _dump(tmp_path / "a.json", [_frame(0, [_label(cat="traffic light")])])
    with pytest.raises(FormatError, match="unknown category 'traffic light'"):
        read_bdd100k(path)
    ((_, ann),) = read_bdd100k(path, class_map={"traffic light": 12})["v"]
    assert ann.labels.tolist() == [12]
    with pytest.raises(UtrackError, match="one class id to several"):
        read_bdd100k(path, class_map={"a": 1, "b": 1})


def test_empty_file_and_empty_list(tmp_path: Path) -> None:
    assert read_bdd100k(_dump(tmp_path / "a.json", [])) == {}
    (tmp_path / "b.json").write_text("  \n")
    assert read_bdd100k(tmp_path / "b.json") == {}


def test_round_trip_annotations(tmp_path: Path) -> None:
    gt = Annotations(
        ids=[5, 9, 2],
        boxes=[[0.5, 1.25, 3.0, 4.0], [1 / 3, 0.1, 2 / 3, 0.7], [0, 0, 0, 0]],
        scores=[0.25, 1.0, 0.75],
        labels=[4, 1, 9],
        ignore=[True, False, True],  # crowd car; a distractor ("other vehicle") is ignored anyway
    )
    path = tmp_path / "out.json"
    write_bdd100k(path, {"v1": [(1, gt), (3, Annotations.empty())], "v2": [(2, gt)]})
    back = read_bdd100k(path)
    assert list(back) == ["v1", "v2"]
    assert [f for f, _ in back["v1"]] == [1, 3]
    assert back["v1"][0][1].equals(gt)
    assert back["v2"][0][1].equals(gt)
    record = json.loads(path.read_text())[0]
    assert record["name"] == "v1-0000001.jpg" and record["frameIndex"] == 0
    assert record["labels"][0] == {
        "id": "5",
        "category": "car",
        "score": 0.25,
        "box2d": {"x1": 0.5, "y1": 1.25, "x2": 3.0, "y2": 4.0},
        "attributes": {"crowd": True},
    }
    assert "attributes" not in record["labels"][2]


def test_write_tracks_and_legacy_index(tmp_path: Path) -> None:
    tracks = Tracks(
        ids=np.array([1, 2]),
        boxes=np.array([[0.0, 0, 1, 1], [2, 2, 3, 3]]),
        covariances=np.zeros((2, 4, 4)),
        scores=np.array([0.9, 0.4]),
        labels=np.array([0, 0]),
        detection_index=np.array([0, -1]),
    )
    path = tmp_path / "out.json"
    with pytest.raises(UtrackError, match="label 0 has no category in the class map"):
        write_bdd100k(path, {"v": [(1, tracks)]})
    assert not path.exists()
    write_bdd100k(path, {"v": [(1, tracks)]}, class_map={"pedestrian": 0}, legacy_index=True)
    ((frame, ann),) = read_bdd100k(path, class_map={"pedestrian": 0})["v"]
    assert frame == 1 and ann.ids.tolist() == [1, 2] and ann.scores.tolist() == [0.9, 0.4]
    assert json.loads(path.read_text())[0]["index"] == 0


@pytest.mark.parametrize(
    ("videos", "error", "message"),
    [
        ([("v", [])], TypeError, "videos must map video names"),
        ({"": []}, UtrackError, "video names must be non-empty strings"),
        (
            {"v": [(2, Annotations.empty()), (1, Annotations.empty())]},
            UtrackError,
            "strictly increasing",
        ),
        ({"v": [(True, Annotations.empty())]}, TypeError, "frame must be an int"),
        ({"v": [Annotations.empty()]}, TypeError, "pairs must hold"),
    ],
)
def test_writer_errors(
    tmp_path: Path, videos: object, error: type[Exception], message: str
) -> None:
    with pytest.raises(error, match=message):
        write_bdd100k(tmp_path / "o.json", videos)  # type: ignore[arg-type]
    assert not (tmp_path / "o.json").exists()


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"frames": 3}, "expected a list of frames after 'frames'"),
        ("[1, 2]", "frame record 0: must be a JSON object, got number"),
        ([{"frameIndex": 0}], "missing 'videoName'"),
        ([{"videoName": 1, "frameIndex": 0}], "'videoName' must be a string, got number"),
        ([{"videoName": "v"}], "missing 'frameIndex'"),
        ([{"videoName": "v", "frameIndex": -1}], "'frameIndex' must be an integer >= 0"),
        ([{"videoName": "v", "frameIndex": 1.5}], "'frameIndex' must be an integer >= 0"),
        ([{"videoName": "v", "frameIndex": True}], "'frameIndex' must be an integer >= 0"),
        ([_frame(0, {"a": 1})], "'labels' must be a list, got object"),  # type: ignore[arg-type]
        ([_frame(0, [[1]])], r"labels\[0\] must be a JSON object, got array"),
        (
            [_frame(0, [_label("x1")])],
            r"labels\[0\]: 'id' must be an integer or a string of digits",
        ),
        ([_frame(0, [_label(None)])], r"'id' must be an integer"),
        ([_frame(0, [_label(2**60)])], r"'id' must be an integer"),
        ([_frame(0, [_label("1"), _label(1)])], r"labels\[1\]: track id 1 repeats labels\[0\]"),
        ([_frame(0, [_label(cat=3)])], "unknown category 3;"),  # type: ignore[arg-type]
        ([_frame(0, [{"id": "1", "category": "car"}])], "'box2d' must be an object"),
        ([_frame(0, [_label(box2d={"x1": 0, "y1": 0, "x2": 1})])], "must be finite numbers"),
        ([_frame(0, [_label(box2d={"x1": 0, "y1": 0, "x2": 1, "y2": True})])], "finite numbers"),
        ([_frame(0, [_label(box2d={"x1": 0, "y1": 0, "x2": 1, "y2": 10**400})])], "finite"),
        ([_frame(0, [_label(box2d={"x1": 5, "y1": 0, "x2": 1, "y2": 1})])], "x1 <= x2"),
        ([_frame(0, [_label(score="high")])], "'score' must be a finite number"),
        ([_frame(0, [_label(attributes=[1])])], "'attributes' must be an object, got array"),
        ([_frame(0), _frame(0)], "frameIndex 0 appears twice \\(first on line 1\\)"),
    ],
)
def test_malformed(tmp_path: Path, data: object, message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    with pytest.raises(FormatError, match=message) as info:
        read_bdd100k(path)
    assert info.value.path == str(path)
    assert info.value.line == 1


def test_error_names_the_line_of_the_frame_record(tmp_path: Path) -> None:
    frames = [_frame(i, [_label()]) for i in range(3)]
    frames[2]["labels"][0]["box2d"]["x2"] = -5
    path = _dump(tmp_path / "a.json", frames, indent=2)
    starts = [i + 1 for i, s in enumerate(path.read_text().splitlines()) if s == "  {"]
    assert len(starts) == 3  # the 1-based lines where the frame records start
    with pytest.raises(
        FormatError,
        match=rf"a.json:{starts[2]}: frame record 2 \(videoName 'v', "
        r"frameIndex 2\): labels\[0\]: box2d must have",
    ):
        read_bdd100k(path)


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ('[{"videoName": "v",\n "frameIndex": 0,\n "labels": [}]', 3, "invalid JSON"),
        ('[{"videoName": "v", "frameIndex": 0}', 1, "expected ',' or ']'"),
        ('[{"videoName": "v", "frameIndex": 0}\n]\n[]', 3, "unexpected data after the end"),
        ("[" * 100_000, 1, "nested too deeply|invalid JSON"),
        ("[1" + "0" * 5000 + "]", 1, "invalid JSON value"),
        ("true", 1, "expected a JSON list of frames"),
        ('{"frames": [], "frames": []}', 1, "'frames' key appears twice"),
        ('{"frames" []}', 1, "expected ':'"),
        ("{3: []}", 1, "expected a key string"),
    ],
)
def test_invalid_json(tmp_path: Path, text: str, line: int, message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(FormatError, match=message) as info:
        read_bdd100k(path)
    assert info.value.line == line


def test_binary(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_bytes(b'[\n{"videoName": "\xff"}]')
    with pytest.raises(FormatError, match=r"bad.json:2: not UTF-8"):
        read_bdd100k(path)
