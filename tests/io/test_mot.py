"""MOTChallenge det.txt, gt.txt and result files, and seqinfo.ini."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from utrack_core.errors import FormatError, UtrackError
from utrack_core.io import (
    Annotations,
    read_detections,
    read_mot_detections,
    read_mot_ground_truth,
    read_mot_results,
    read_seqinfo,
    write_mot_results,
)
from utrack_core.tracks import Tracks


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- det.txt


def test_det_golden(tmp_path: Path) -> None:
    # x, y, w, h = 10, 20, 30, 40 -> x1, y1, x2, y2 = 10, 20, 40, 60
    path = _write(tmp_path / "det.txt", "1,-1,10,20,30,40,0.9,-1,-1,-1\n1,-1,0,0,0,0,0,-1,-1,-1\n")
    ((frame, dets),) = read_mot_detections(path)
    assert frame == 1
    np.testing.assert_array_equal(dets.boxes, [[10, 20, 40, 60], [0, 0, 0, 0]])
    assert dets.scores.tolist() == [0.9, 0.0]
    assert dets.labels.tolist() == [0, 0]
    assert dets.covariances is None


def test_det_unsorted_frames_are_sorted_stably(tmp_path: Path) -> None:
    path = _write(
        tmp_path / "det.txt",
        "3,-1,0,0,1,1,0.1\n1,-1,0,0,2,2,0.2\n3,-1,0,0,3,3,0.3\n1,-1,0,0,4,4,0.4\n",
    )
    got = list(read_detections(path))
    assert [f for f, _ in got] == [1, 3]
    assert got[0][1].scores.tolist() == [0.2, 0.4]  # file order within the frame
    assert got[1][1].scores.tolist() == [0.1, 0.3]


def test_det_seven_columns_and_frames_filter(tmp_path: Path) -> None:
    path = _write(tmp_path / "det.txt", "".join(f"{f},-1,0,0,1,1,0.5\n" for f in (5, 1, 9)))
    assert [f for f, _ in read_mot_detections(path, frames=range(2, 10))] == [5, 9]


def test_det_score_modes(tmp_path: Path) -> None:
    path = _write(tmp_path / "det.txt", "1,-1,0,0,1,1,-2\n1,-1,0,0,1,1,0.5\n2,-1,0,0,1,1,8\n")
    with pytest.raises(FormatError, match=r"det.txt:1: score must lie in \[0, 1\], got -2"):
        list(read_mot_detections(path))
    clipped = [d.scores.tolist() for _, d in read_mot_detections(path, scores="clip")]
    assert clipped == [[0.0, 0.5], [1.0]]
    # (s - min) / (max - min): -2 -> 0, 0.5 -> 0.25, 8 -> 1
    rescaled = [d.scores.tolist() for _, d in read_mot_detections(path, scores="rescale")]
    assert rescaled == [[0.0, 0.25], [1.0]]
    same = _write(tmp_path / "same.txt", "1,-1,0,0,1,1,7\n")
    assert [d.scores.tolist() for _, d in read_mot_detections(same, scores="rescale")] == [[1.0]]
    with pytest.raises(ValueError, match="scores must be one of"):
        read_mot_detections(path, scores="sigmoid")  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("1,-1,0,0,1,1\n", 1, "expected at least 7 comma-separated columns"),
        ("1,-1,0,0,1,1,0.5\n1,-1,0,0,1,1,0.5,3\n", 2, "expected 7 comma-separated columns"),
        ("1,-1,0,0,1,1,0.5\nx,-1,0,0,1,1,0.5\n", 2, "column 1: 'x' is not a number"),
        ("0,-1,0,0,1,1,0.5\n", 1, "frame must be an integer >= 1, got 0"),
        ("1,-1,0,0,-1,1,0.5\n", 1, "width and height must be >= 0, got w=-1"),
        ("1,-1,0,0,1,-3,0.5\n", 1, "width and height must be >= 0, got w=1, h=-3"),
        ("1,-1,0,inf,1,1,0.5\n", 1, "box x,y,w,h contains NaN or inf"),
        ("1,-1,1e308,0,1e308,1,0.5\n", 1, "x \\+ w or y \\+ h overflows"),
        ("1,-1,0,0,1,1,nan\n", 1, "score must be a finite number, got nan"),
        ("# a comment\n", 1, "unrecognised header"),
    ],
)
def test_det_malformed(tmp_path: Path, text: str, line: int, message: str) -> None:
    path = _write(tmp_path / "det.txt", text)
    with pytest.raises(FormatError, match=message) as info:
        list(read_detections(path))
    assert (info.value.path, info.value.line) == (str(path), line)


def test_det_empty_and_blank_file(tmp_path: Path) -> None:
    assert list(read_detections(_write(tmp_path / "a.txt", ""))) == []
    assert list(read_detections(_write(tmp_path / "b.txt", "\n\n  \n"))) == []


# --------------------------------------------------------------------------- gt.txt


def test_gt_mot17_golden(tmp_path: Path) -> None:
    # MOT17 gt is sorted by track id, not frame
    path = _write(
        tmp_path / "gt.txt",
        "1,1,912,484,97,109,0,7,1\n2,1,912,484,97,109,0,7,1\n1,2,10,20,30,40,1,1,0.25\n",
    )
    gt = read_mot_ground_truth(path)
    assert [f for f, _ in gt] == [1, 2]
    first = gt[0][1]
    assert first.ids.tolist() == [1, 2]
    np.testing.assert_array_equal(first.boxes, [[912, 484, 1009, 593], [10, 20, 40, 60]])
    assert first.scores.tolist() == [0.0, 1.0]
    assert first.ignore.tolist() == [True, False]  # conf 0 = "zero marked"
    assert first.labels.tolist() == [7, 1]
    assert first.visibility.tolist() == [1.0, 0.25]


def test_gt_mot15_has_no_class_or_visibility(tmp_path: Path) -> None:
    path = _write(tmp_path / "gt.txt", "1,3,1,2,3,4,1,-1,-1,-1\n1,4,1,2,3,4,0,12.5,-3,0\n")
    ((_, gt),) = read_mot_ground_truth(path)
    assert gt.labels.tolist() == [-1, -1]
    assert gt.visibility.tolist() == [-1.0, -1.0]
    assert gt.ignore.tolist() == [False, True]


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("1,1,0,0,1,1,1,1\n", 1, "expected at least 9 comma-separated columns"),
        ("1,1,0,0,1,1,1,1,1,1,1\n", 1, "expected 9 columns .* or 10 .* got 11"),
        ("1,1.5,0,0,1,1,1,1,1\n", 1, "track id must be an integer, got 1.5"),
        ("1,1,0,0,1,1,1,1.5,1\n", 1, "class must be an integer, got 1.5"),
        ("1,1,0,0,1,1,1,1,1.5\n", 1, r"visibility must lie in \[0, 1\], got 1.5"),
        ("1,1,0,0,1,1,nan,1,1\n", 1, "conf must be a finite number"),
        (
            "1,1,0,0,1,1,1,1,1\n2,1,0,0,1,1,1,1,1\n1,1,5,5,1,1,1,1,1\n",
            3,
            "track id 1 appears twice in frame 1 \\(also on line 1\\)",
        ),
    ],
)
def test_gt_malformed(tmp_path: Path, text: str, line: int, message: str) -> None:
    path = _write(tmp_path / "gt.txt", text)
    with pytest.raises(FormatError, match=message) as info:
        read_mot_ground_truth(path)
    assert info.value.line == line


def test_gt_empty(tmp_path: Path) -> None:
    assert read_mot_ground_truth(_write(tmp_path / "gt.txt", "")) == []


# --------------------------------------------------------------------------- results


def _tracks(ids: list[int], boxes: list[list[float]], scores: list[float]) -> Tracks:
    k = len(ids)
    return Tracks(
        ids=np.array(ids, dtype=np.int64),
        boxes=np.array(boxes, dtype=np.float64).reshape(k, 4),
        covariances=np.zeros((k, 4, 4)),
        scores=np.array(scores, dtype=np.float64),
        labels=np.zeros(k, dtype=np.int64),
        detection_index=np.full(k, -1, dtype=np.int64),
    )


def test_results_golden_and_round_trip(tmp_path: Path) -> None:
    # xyxy (10, 20, 40.5, 60.25) -> xywh (10, 20, 30.5, 40.25); numbers exact in binary
    pairs = [
        (1, _tracks([7, 3], [[10, 20, 40.5, 60.25], [0, 0, 1, 1]], [0.875, -1.0])),
        (2, Tracks.empty()),
        (4, _tracks([7], [[11, 21, 41.5, 61.25]], [0.5])),
    ]
    path = tmp_path / "MOT17-02.txt"
    write_mot_results(path, pairs)
    assert path.read_text().splitlines() == [
        "1,7,10.0,20.0,30.5,40.25,0.875,-1,-1,-1",
        "1,3,0.0,0.0,1.0,1.0,-1.0,-1,-1,-1",
        "4,7,11.0,21.0,30.5,40.25,0.5,-1,-1,-1",
    ]
    back = read_mot_results(path)
    assert [f for f, _ in back] == [1, 4]
    for (_, want), (_, got) in zip([pairs[0], pairs[2]], back, strict=True):
        assert got.ids.tolist() == want.ids.tolist()
        np.testing.assert_array_equal(got.boxes, want.boxes)
        np.testing.assert_array_equal(got.scores, want.scores)
        assert not got.ignore.any()


def test_results_decimals(tmp_path: Path) -> None:
    path = tmp_path / "r.txt"
    write_mot_results(path, [(1, _tracks([1], [[1 / 3, 0, 1, 2 / 3]], [0.123456]))], decimals=2)
    assert path.read_text() == "1,1,0.33,0.00,0.67,0.67,0.12,-1,-1,-1\n"
    with pytest.raises(ValueError, match="decimals must be an int"):
        write_mot_results(path, [], decimals=-1)


def test_results_from_rows_and_annotations(tmp_path: Path) -> None:
    rows = np.array([[2, 5, 1.5, 2.5, 3, 4, 0.25, -1, -1, -1], [1, 6, 0, 0, 1, 1, 1, 0, 0, 0]])
    path = tmp_path / "r.txt"
    write_mot_results(path, rows)
    assert path.read_text() == (
        "2,5,1.5,2.5,3.0,4.0,0.25,-1,-1,-1\n1,6,0.0,0.0,1.0,1.0,1.0,-1,-1,-1\n"
    )
    back = read_mot_results(path)
    assert [(f, r.ids.tolist()) for f, r in back] == [(1, [6]), (2, [5])]
    write_mot_results(path, back)  # Annotations are accepted as well
    assert read_mot_results(path)[1][1].equals(back[1][1])
    write_mot_results(path, np.zeros((0, 10)))
    assert path.read_text() == ""


@pytest.mark.parametrize(
    ("data", "error", "message"),
    [
        (np.zeros((2, 5)), UtrackError, r"shape \(R, C\) with C >= 7"),
        (np.array([[1.5, 1, 0, 0, 1, 1, 1]]), UtrackError, "frame must be an integer >= 1"),
        (np.array([[1, 1, 0, 0, -1, 1, 1]]), UtrackError, "width and height must be >= 0"),
        (np.array([[1, 1, np.nan, 0, 1, 1, 1]]), UtrackError, "box contains NaN"),
        ([(2, Tracks.empty()), (2, Tracks.empty())], UtrackError, "strictly increasing"),
        ([(0, Tracks.empty())], UtrackError, "strictly increasing and >= 1"),
        ([(1.0, Tracks.empty())], TypeError, "frame must be an int"),
        ([Tracks.empty()], TypeError, "data must hold"),
    ],
)
def test_results_writer_errors(
    tmp_path: Path, data: object, error: type[Exception], message: str
) -> None:
    with pytest.raises(error, match=message):
        write_mot_results(tmp_path / "r.txt", data)  # type: ignore[arg-type]
    assert not (tmp_path / "r.txt").exists()


def test_results_duplicate_ids(tmp_path: Path) -> None:
    path = _write(tmp_path / "r.txt", "1,1,0,0,1,1,1\n1,2,0,0,1,1,1\n1,1,0,0,1,1,1\n")
    with pytest.raises(FormatError, match=r"r.txt:3: track id 1 appears twice in frame 1"):
        read_mot_results(path)


def test_results_negative_ids_are_named(tmp_path: Path) -> None:
    # TrackEval indexes its id maps by id: a negative id crashed it deep inside NumPy
    path = tmp_path / "r.txt"
    path.write_text("1,3,0,0,5,5,1,-1,-1,-1\n2,-5,0,0,5,5,1,-1,-1,-1\n")
    with pytest.raises(FormatError, match=r"r.txt:2: track id must be an integer >= 0, got -5"):
        read_mot_results(path)
    path.write_text("1,0,0,0,5,5,1,-1,-1,-1\n")  # 0 is a valid id
    assert [r.ids.tolist() for _, r in read_mot_results(path)] == [[0]]


def test_results_minus_one_scores_do_not_make_detections(tmp_path: Path) -> None:
    path = _write(tmp_path / "r.txt", "1,1,0,0,1,1,-1,-1,-1,-1\n")
    ((_, res),) = read_mot_results(path)
    with pytest.raises(UtrackError, match=r"scores must lie in \[0, 1\]"):
        res.to_detections()


def test_annotations_validation() -> None:
    with pytest.raises(UtrackError, match="ids must be unique within a frame; 3 repeats"):
        Annotations(ids=[3, 3], boxes=[[0, 0, 1, 1]] * 2)
    with pytest.raises(UtrackError, match=r"visibility must lie in \[0, 1\] or be -1"):
        Annotations(ids=[1], boxes=[[0, 0, 1, 1]], visibility=[2.0])
    with pytest.raises(UtrackError, match="ignore must be a bool array"):
        Annotations(ids=[1], boxes=[[0, 0, 1, 1]], ignore=[1])
    with pytest.raises(UtrackError, match="scores contains NaN"):
        Annotations(ids=[1], boxes=[[0, 0, 1, 1]], scores=[np.nan])
    empty = Annotations.empty()
    assert len(empty) == 0 and empty.boxes.shape == (0, 4)
    gt = Annotations(ids=[1, 2], boxes=[[0, 0, 1, 1], [1, 1, 2, 2]], ignore=[True, False])
    assert gt[~gt.ignore].ids.tolist() == [2]
    assert gt[np.array([1, 0])].ids.tolist() == [2, 1]
    assert gt.to_detections().scores.tolist() == [1.0, 1.0]
    assert not gt.equals(empty)
    with pytest.raises(IndexError):
        gt[0]  # type: ignore[index]


# --------------------------------------------------------------------------- seqinfo.ini


SEQINFO = (
    "[Sequence]\nname=MOT17-02-FRCNN\nimDir=img1\nframeRate=30\nseqLength=600\n"
    "imWidth=1920\nimHeight=1080\nimExt=.jpg\n\n"
)


def test_seqinfo_golden(tmp_path: Path) -> None:
    info = read_seqinfo(_write(tmp_path / "seqinfo.ini", SEQINFO))
    assert (info.name, info.frame_rate, info.seq_length) == ("MOT17-02-FRCNN", 30.0, 600)
    assert (info.im_width, info.im_height, info.im_dir, info.im_ext) == (1920, 1080, "img1", ".jpg")
    assert info.fields["seqLength"] == "600"


def test_seqinfo_comments_other_sections_and_case(tmp_path: Path) -> None:
    text = (
        "; comment\n[Other]\nx=1\n[SEQUENCE]\n# c\nNAME = S \nframerate=7.5\n"
        "seqlength=3\nimwidth=2\nimheight=1\n"
    )
    info = read_seqinfo(_write(tmp_path / "s.ini", text))
    assert (info.name, info.frame_rate, info.seq_length, info.im_dir) == ("S", 7.5, 3, None)


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("", 1, r"no \[Sequence\] section"),
        ("[Other]\nname=x\n", 1, r"no \[Sequence\] section"),
        ("[Sequence]\nname=x\n", 1, "lacks the required key.*frameRate, seqLength, imWidth"),
        (
            SEQINFO.replace("seqLength=600", "seqLength=abc"),
            5,
            "seqLength must be a positive integer",
        ),
        (
            SEQINFO.replace("seqLength=600", "seqLength=0"),
            5,
            "seqLength must be a positive integer",
        ),
        (SEQINFO.replace("imWidth=1920", "imWidth=" + "9" * 5000), 6, "imWidth must be a positive"),
        (SEQINFO.replace("frameRate=30", "frameRate=-1"), 4, "frameRate must be a positive number"),
        (
            SEQINFO.replace("frameRate=30", "frameRate=nan"),
            4,
            "frameRate must be a positive number",
        ),
        (SEQINFO.replace("name=MOT17-02-FRCNN", "name="), 2, "name must not be empty"),
        (SEQINFO + "seqLength=7\n", 10, "key 'seqLength' repeated \\(first on line 5\\)"),
        (SEQINFO + "garbage\n", 10, "expected 'key=value'"),
        ("name=x\n", 1, "before any \\[section\\]"),
        ("[Sequence\n", 1, "malformed section header"),
        (SEQINFO + "[Sequence]\n", 10, "second \\[Sequence\\] section"),
    ],
)
def test_seqinfo_malformed(tmp_path: Path, text: str, line: int, message: str) -> None:
    path = _write(tmp_path / "seqinfo.ini", text)
    with pytest.raises(FormatError, match=message) as info:
        read_seqinfo(path)
    assert (info.value.path, info.value.line) == (str(path), line)


def test_seqinfo_binary(tmp_path: Path) -> None:
    path = tmp_path / "seqinfo.ini"
    path.write_bytes(b"[Sequence]\n\xc3\x28\n")
    with pytest.raises(FormatError, match=r"seqinfo.ini:2: not UTF-8"):
        read_seqinfo(path)
