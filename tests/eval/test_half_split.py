"""MOT17 half split: frame ranges, slicing, and the gt_val_half folder."""

from __future__ import annotations

import filecmp
from pathlib import Path

import numpy as np
import pytest

from utrack_core.errors import FormatError, UtrackError
from utrack_core.eval import (
    half_split_range,
    sequence_length,
    slice_frames,
    slice_mot_file,
    write_half_split_gt,
)

# --- half_split_range -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("n", "first_half", "second_half"),
    [
        # MOT17-02: 600 frames -> val frames 302..600 (299), README table
        (600, (1, 301), (302, 600)),
        (1050, (1, 526), (527, 1050)),  # MOT17-04: 524 val frames
        (837, (1, 419), (420, 837)),  # MOT17-05: odd length, 418 val frames
        (525, (1, 263), (264, 525)),  # MOT17-09
        (1, (1, 1), (2, 1)),  # second half empty
        (3, (1, 2), (3, 3)),
    ],
)
def test_half_split_range_golden(
    n: int, first_half: tuple[int, int], second_half: tuple[int, int]
) -> None:
    assert half_split_range(n, "first_half") == first_half
    assert half_split_range(n, "second_half") == second_half
    assert half_split_range(n, "all") == (1, n)


@pytest.mark.parametrize("n", range(1, 40))
def test_halves_partition_the_sequence(n: int) -> None:
    a1, b1 = half_split_range(n, "first_half")
    a2, b2 = half_split_range(n, "second_half")
    assert a1 == 1
    assert b1 + 1 == a2
    assert b2 == n
    assert b2 - a2 + 1 == n - n // 2 - 1


@pytest.mark.parametrize(
    ("n", "split", "match"), [(0, "all", ">= 1"), (5, "val", "split must be one of")]
)
def test_half_split_range_errors(n: int, split: str, match: str) -> None:
    with pytest.raises(UtrackError, match=match):
        half_split_range(n, split)  # type: ignore[arg-type]


def test_half_split_range_rejects_float() -> None:
    with pytest.raises(UtrackError, match="num_frames must be an int"):
        half_split_range(10.0, "all")  # type: ignore[arg-type]


# --- slice_frames ---------------------------------------------------------------------


def test_slice_frames_golden() -> None:
    rows = np.array([[1, 1, 0.5], [3, 2, 0.6], [4, 1, 0.7], [6, 3, 0.8], [4, 9, 0.1]])
    # n = 6: first half 1..4, second half 5..6
    np.testing.assert_array_equal(
        slice_frames(rows, num_frames=6, split="first_half"), rows[[0, 1, 2, 4]]
    )
    np.testing.assert_array_equal(
        slice_frames(rows, num_frames=6, split="second_half"), [[2, 3, 0.8]]
    )
    np.testing.assert_array_equal(
        slice_frames(rows, num_frames=6, split="second_half", renumber=False), [[6, 3, 0.8]]
    )
    np.testing.assert_array_equal(slice_frames(rows, num_frames=6, split="all"), rows)


def test_slice_frames_empty() -> None:
    out = slice_frames(np.zeros((0, 10)), num_frames=5, split="second_half")
    assert out.shape == (0, 10)
    assert out.dtype == np.float64


def test_slice_frames_halves_recombine() -> None:
    rng = np.random.default_rng(1)
    rows = np.column_stack([rng.integers(1, 101, size=200), rng.normal(size=(200, 3))])
    a = slice_frames(rows, num_frames=100, split="first_half", renumber=False)
    b = slice_frames(rows, num_frames=100, split="second_half", renumber=False)
    assert len(a) + len(b) == len(rows)
    assert a[:, 0].max() < b[:, 0].min()


@pytest.mark.parametrize(
    ("rows", "match"),
    [
        (np.array([[1.5, 0.0]]), "must be integers"),
        (np.array([[0.0, 0.0]]), "outside 1..5"),
        (np.array([[6.0, 0.0]]), "outside 1..5"),
        (np.array([1.0, 2.0]), r"shape \(N, C\)"),
    ],
)
def test_slice_frames_errors(rows: np.ndarray, match: str) -> None:
    with pytest.raises(UtrackError, match=match):
        slice_frames(rows, num_frames=5, split="all")


# --- slice_mot_file -------------------------------------------------------------------


def test_slice_mot_file_keeps_text(tmp_path: Path) -> None:
    src = tmp_path / "det.txt"
    src.write_text(
        "1,1,889.700,422.600,137.700,520.400,0.94,-1,-1,-1\n\n3,-1,1.000,2.0,3,4,0.10,-1,-1,-1\n"
    )
    dst = tmp_path / "out" / "det.txt"
    # n = 4: second half is frame 4 only... use n = 3: halves 1..2 and 3..3
    assert slice_mot_file(src, dst, num_frames=3, split="second_half") == 1
    assert dst.read_text() == "1,-1,1.000,2.0,3,4,0.10,-1,-1,-1\n"
    assert slice_mot_file(src, dst, num_frames=3, split="first_half") == 1
    assert dst.read_text() == "1,1,889.700,422.600,137.700,520.400,0.94,-1,-1,-1\n"
    assert slice_mot_file(src, dst, num_frames=3, split="all", renumber=False) == 2


def test_slice_mot_file_errors(tmp_path: Path) -> None:
    src = tmp_path / "det.txt"
    src.write_text("1,1,0,0,1,1\nx,1,0,0,1,1\n")
    with pytest.raises(FormatError, match=r"det.txt:2: frame 'x' is not a number"):
        slice_mot_file(src, tmp_path / "o.txt", num_frames=3, split="all")
    src.write_text("9,1,0,0,1,1\n")
    with pytest.raises(FormatError, match=r"det.txt:1: .*integer in 1..3"):
        slice_mot_file(src, tmp_path / "o.txt", num_frames=3, split="all")
    with pytest.raises(UtrackError, match="dst must differ"):
        slice_mot_file(src, src, num_frames=9, split="all")
    with pytest.raises(UtrackError, match="does not exist"):
        slice_mot_file(tmp_path / "nope.txt", tmp_path / "o.txt", num_frames=3, split="all")


def test_slice_reference_detections_match_val_frames(mot17_train: Path) -> None:
    dets = mot17_train.parents[0] / "detections" / "yolox_x_ablation" / "MOT17-09-SDP.txt"
    if not dets.is_file():
        pytest.skip(f"{dets} not found")
    n = sequence_length(mot17_train / "MOT17-09-FRCNN")
    rows = np.loadtxt(dets, delimiter=",", ndmin=2)
    val = slice_frames(rows, num_frames=n, split="second_half")
    # reference README: 262 val frames, 2,630 boxes fed with score >= 0.1
    assert val[:, 0].min() == 1
    assert val[:, 0].max() == 262
    assert int((val[:, 6] >= 0.1).sum()) == 2630


# --- write_half_split_gt --------------------------------------------------------------


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_val_half_matches_reference_byte_for_byte(
    mot17_train: Path, reference_dir: Path, tmp_path: Path
) -> None:
    ref = reference_dir / "gt_val_half"
    names = write_half_split_gt(mot17_train, tmp_path)
    assert names == sorted(p.name for p in ref.iterdir() if p.is_dir())
    assert _tree(tmp_path) == _tree(ref)
    for rel in _tree(ref):
        if (ref / rel).is_file():
            assert filecmp.cmp(tmp_path / rel, ref / rel, shallow=False), rel


def test_first_half_complements_val_half(mot17_train: Path, tmp_path: Path) -> None:
    seq = "MOT17-09-FRCNN"
    write_half_split_gt(mot17_train, tmp_path / "train", split="first_half", sequences=[seq])
    write_half_split_gt(mot17_train, tmp_path / "val", split="second_half", sequences=[seq])
    n = sequence_length(mot17_train / seq)
    n_train = sequence_length(tmp_path / "train" / seq)
    n_val = sequence_length(tmp_path / "val" / seq)
    assert (n, n_train, n_val) == (525, 263, 262)
    full = np.loadtxt(mot17_train / seq / "gt" / "gt.txt", delimiter=",")
    train = np.loadtxt(tmp_path / "train" / seq / "gt" / "gt.txt", delimiter=",")
    val = np.loadtxt(tmp_path / "val" / seq / "gt" / "gt.txt", delimiter=",")
    assert len(train) + len(val) == len(full)
    assert train[:, 0].max() == n_train
    assert val[:, 0].max() == n_val
    assert (tmp_path / "train" / "seqmap.txt").read_text() == f"name\n{seq}\n"


def _make_seq(root: Path, name: str, n: int, gt: str | None = "1,1,0,0,5,5,1,1,1\n") -> Path:
    seq = root / name
    seq.mkdir(parents=True)
    (seq / "seqinfo.ini").write_text(f"[Sequence]\nname={name}\nseqLength={n}\n")
    if gt is not None:
        (seq / "gt").mkdir()
        (seq / "gt" / "gt.txt").write_text(gt)
    return seq


def test_write_half_split_gt_small(tmp_path: Path) -> None:
    gt = "".join(f"{f},7,{f},2,10,20,1,1,0.5\n" for f in range(1, 6)) + "5,8,0,0,3,3,0,7,0.25\n"
    _make_seq(tmp_path / "in", "S", 5, gt)
    assert write_half_split_gt(tmp_path / "in", tmp_path / "out") == ["S"]
    # n = 5: val frames 4..5 -> 1..2
    assert (tmp_path / "out" / "S" / "gt" / "gt.txt").read_text() == (
        "1,7,4,2,10,20,1,1,0.500000\n2,7,5,2,10,20,1,1,0.500000\n2,8,0,0,3,3,0,7,0.250000\n"
    )
    assert (
        tmp_path / "out" / "S" / "seqinfo.ini"
    ).read_text() == "[Sequence]\nname=S\nseqLength=2\n"


def test_write_half_split_gt_errors(tmp_path: Path) -> None:
    _make_seq(tmp_path / "a", "S", 5, gt=None)
    with pytest.raises(UtrackError, match="missing ground truth"):
        write_half_split_gt(tmp_path / "a", tmp_path / "o")
    (tmp_path / "b" / "S" / "gt").mkdir(parents=True)
    (tmp_path / "b" / "S" / "gt" / "gt.txt").write_text("1,1,0,0,5,5,1,1,1\n")
    with pytest.raises(UtrackError, match=r"missing seqinfo\.ini"):
        write_half_split_gt(tmp_path / "b", tmp_path / "o")
    _make_seq(tmp_path / "c", "S", 1)
    with pytest.raises(UtrackError, match="split of its frames is empty"):
        write_half_split_gt(tmp_path / "c", tmp_path / "o")
    _make_seq(tmp_path / "d", "S", 4, gt="1,1,0,0\n")
    with pytest.raises(FormatError, match=r"gt\.txt:1: expected at least 9 comma-separated"):
        write_half_split_gt(tmp_path / "d", tmp_path / "o")
    with pytest.raises(UtrackError, match="not found"):
        write_half_split_gt(tmp_path / "d", tmp_path / "o", sequences=["T"])
    with pytest.raises(UtrackError, match="must be a list of names"):
        write_half_split_gt(tmp_path / "d", tmp_path / "o", sequences="S")
    with pytest.raises(UtrackError, match="split must be one of"):
        write_half_split_gt(tmp_path / "d", tmp_path / "o", split="val_half")  # type: ignore[arg-type]
    assert not (tmp_path / "o").exists()  # nothing is written when an input is bad
    (tmp_path / "empty").mkdir()
    with pytest.raises(UtrackError, match="no sequences found"):
        write_half_split_gt(tmp_path / "empty", tmp_path / "o")
    with pytest.raises(UtrackError, match="does not exist"):
        write_half_split_gt(tmp_path / "nowhere", tmp_path / "o")


def test_sequence_length_errors(tmp_path: Path) -> None:
    seq = tmp_path / "S"
    seq.mkdir()
    with pytest.raises(UtrackError, match=r"missing seqinfo\.ini"):
        sequence_length(seq)
    (seq / "seqinfo.ini").write_text("[Sequence]\nname=S\n")
    with pytest.raises(FormatError, match="no seqLength"):
        sequence_length(seq)
    (seq / "seqinfo.ini").write_text("[Sequence]\nseqLength=ten\n")
    with pytest.raises(FormatError, match="must be an integer"):
        sequence_length(seq)
    (seq / "seqinfo.ini").write_text("name=S\n")
    with pytest.raises(FormatError, match="not a valid ini file"):
        sequence_length(seq)
