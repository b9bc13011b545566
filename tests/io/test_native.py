"""The utrack-detections v1 format: round trip, streaming, header and row errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from utrack_core import Detections
from utrack_core.errors import FormatError, UtrackError
from utrack_core.io import DetectionWriter, read_detections, write_detections
from utrack_core.io.native import BASE_COLUMNS, COVARIANCE_COLUMNS

HEADER = "# utrack-detections v1\n"
COLS = ",".join(BASE_COLUMNS)
COV_COLS = COLS + "," + ",".join(COVARIANCE_COLUMNS)


def _dets(n: int, *, rng: np.random.Generator, cov: bool = False, **extras: object) -> Detections:
    xy = rng.uniform(0, 1000, size=(n, 2))
    wh = rng.uniform(1, 100, size=(n, 2))
    covs = None
    if cov:
        a = rng.normal(size=(n, 4, 4))
        c = a @ a.transpose(0, 2, 1) + np.eye(4)
        covs = 0.5 * (c + c.transpose(0, 2, 1))
    return Detections(
        boxes=np.column_stack([xy, xy + wh]),
        scores=rng.uniform(0, 1, n),
        labels=rng.integers(0, 5, n),
        covariances=covs,
        extras={k: np.asarray(v) for k, v in extras.items()},
    )


def _same(a: list[tuple[int, Detections]], b: list[tuple[int, Detections]]) -> bool:
    return [f for f, _ in a] == [f for f, _ in b] and all(
        x.equals(y) for (_, x), (_, y) in zip(a, b, strict=True)
    )


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- golden


def test_golden_file_layout(tmp_path: Path) -> None:
    # covariance diag(4, 9, 4, 9) -> upper triangle c00=4, c11=9, c22=4, c33=9, zeros elsewhere
    dets = Detections(
        boxes=[[10.5, 20.0, 50.25, 120.0]],
        scores=[0.9],
        labels=[2],
        covariances=[[4.0, 9.0, 4.0, 9.0]],
        extras={"iou_pred": np.array([0.75])},
    )
    path = tmp_path / "dets.txt"
    write_detections(path, [(1, dets)])
    assert path.read_text() == (
        HEADER + COV_COLS + ",extra:iou_pred\n"
        "1,10.5,20.0,50.25,120.0,0.9,2,4.0,0.0,0.0,0.0,9.0,0.0,0.0,4.0,0.0,9.0,0.75\n"
    )


def test_read_handwritten_file(tmp_path: Path) -> None:
    # off-diagonal c02 = 1 couples x1 and x2; the reader fills the lower triangle
    path = _write(
        tmp_path / "d.txt",
        HEADER + COV_COLS + "\n"
        "1,0,0,10,10,0.5,0,4,0,1,0,4,0,0,4,0,4\n"
        "1,5,5,6,6,1,3,1,0,0,0,1,0,0,1,0,1\n"
        "3,1,2,3,4,0,7,0,0,0,0,0,0,0,0,0,0\n",
    )
    got = list(read_detections(path))
    assert [f for f, _ in got] == [1, 3]
    first = got[0][1]
    assert len(first) == 2
    assert first.labels.tolist() == [0, 3]
    assert first.covariances is not None
    assert first.covariances[0, 0, 2] == first.covariances[0, 2, 0] == 1.0
    np.testing.assert_array_equal(first.boxes[1], [5, 5, 6, 6])
    assert got[1][1].scores.tolist() == [0.0]


def test_without_covariances_has_none(tmp_path: Path) -> None:
    path = _write(tmp_path / "d.txt", HEADER + COLS + "\n2,0,0,1,1,0.5,0\n")
    ((frame, dets),) = read_detections(path)
    assert frame == 2
    assert dets.covariances is None
    assert dets.boxes.flags.c_contiguous
    assert not dets.boxes.flags.writeable


def test_blank_lines_and_crlf_are_accepted(tmp_path: Path) -> None:
    path = tmp_path / "d.txt"
    path.write_bytes(
        (HEADER + COLS + "\n1,0,0,1,1,0.5,0\n\n  \n2,0,0,1,1,0.5,0\n")
        .replace("\n", "\r\n")
        .encode()
    )
    assert [f for f, _ in read_detections(path)] == [1, 2]


# --------------------------------------------------------------------------- round trip


def test_round_trip_with_covariances_and_extras(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    pairs = [
        (f, _dets(n, rng=rng, cov=True, q=rng.random(n), k=rng.integers(0, 9, n)))
        for f, n in [(1, 3), (2, 0), (5, 7), (6, 1)]
    ]
    path = tmp_path / "d.txt"
    write_detections(path, pairs)
    back = list(read_detections(path))
    expected = [(f, d) for f, d in pairs if len(d)]  # empty frames are absent
    assert [f for f, _ in back] == [1, 5, 6]
    for (_, want), (_, got) in zip(expected, back, strict=True):
        np.testing.assert_array_equal(got.boxes, want.boxes)
        np.testing.assert_array_equal(got.covariances, want.covariances)
        np.testing.assert_array_equal(got.extras["q"], want.extras["q"])
        assert got.extras["k"].dtype == np.float64  # extras come back as float64
        np.testing.assert_array_equal(got.extras["k"], want.extras["k"])


def test_empty_file_and_header_only_file(tmp_path: Path) -> None:
    assert list(read_detections(_write(tmp_path / "a.txt", ""))) == []
    path = tmp_path / "b.txt"
    write_detections(path, [])
    assert path.read_text() == HEADER + COLS + "\n"
    assert list(read_detections(path)) == []
    write_detections(path, [(1, Detections.empty()), (2, Detections.empty())], covariances=True)
    assert path.read_text() == HEADER + COV_COLS + "\n"


def test_mapping_input(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    pairs = {3: _dets(2, rng=rng), 4: _dets(1, rng=rng)}
    path = tmp_path / "d.txt"
    write_detections(path, pairs)
    assert _same(list(read_detections(path)), list(pairs.items()))


def test_nan_and_inf_extras_round_trip(tmp_path: Path) -> None:
    dets = Detections(
        boxes=[[0, 0, 1, 1]] * 3, scores=[0.5] * 3, extras={"d": np.array([np.nan, np.inf, -0.0])}
    )
    path = tmp_path / "d.txt"
    write_detections(path, [(1, dets)])
    ((_, got),) = read_detections(path)
    np.testing.assert_array_equal(got.extras["d"], [np.nan, np.inf, -0.0])
    assert np.signbit(got.extras["d"][2])


finite = st.floats(allow_nan=False, allow_infinity=False, allow_subnormal=True)
unit = st.floats(0.0, 1.0, allow_subnormal=True)


@st.composite
def frame_pairs(draw: st.DrawFn) -> tuple[list[tuple[int, Detections]], bool]:
    with_cov = draw(st.booleans())
    frames = sorted(draw(st.sets(st.integers(1, 2**53), max_size=4)))
    pairs = []
    for frame in frames:
        n = draw(st.integers(0, 4))
        corners = np.array(draw(st.lists(finite, min_size=4 * n, max_size=4 * n))).reshape(n, 2, 2)
        boxes = np.concatenate([corners.min(axis=1), corners.max(axis=1)], axis=1)
        covs = None
        if with_cov:
            a = np.array(
                draw(st.lists(st.floats(-1e3, 1e3), min_size=16 * n, max_size=16 * n))
            ).reshape(n, 4, 4)
            d = np.array(draw(st.lists(st.floats(1e-3, 1e6), min_size=4 * n, max_size=4 * n)))
            c = a @ a.transpose(0, 2, 1) + d.reshape(n, 4)[:, :, None] * np.eye(4)
            covs = 0.5 * (c + c.transpose(0, 2, 1))
        extra = np.array(draw(st.lists(finite, min_size=n, max_size=n)))
        pairs.append(
            (
                frame,
                Detections(
                    boxes=boxes.reshape(n, 4),
                    scores=draw(st.lists(unit, min_size=n, max_size=n)),
                    labels=draw(st.lists(st.integers(-(2**53), 2**53), min_size=n, max_size=n)),
                    covariances=covs,
                    extras={"x": extra},
                ),
            )
        )
    return pairs, with_cov


@settings(
    derandomize=True,
    max_examples=150,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(frame_pairs())
def test_round_trip_is_bit_exact(
    tmp_path: Path, case: tuple[list[tuple[int, Detections]], bool]
) -> None:
    pairs, with_cov = case
    path = tmp_path / "rt.txt"
    write_detections(path, pairs, covariances=with_cov)
    back = list(read_detections(path))
    assert _same(back, [(f, d) for f, d in pairs if len(d)])
    by_frame = dict(pairs)
    for f, got in back:  # bit-exact: compare the bytes, which also tells -0.0 from 0.0
        want = by_frame[f]
        assert got.boxes.tobytes() == want.boxes.tobytes()
        assert got.scores.tobytes() == want.scores.tobytes()
        if with_cov:
            assert got.covariances is not None and want.covariances is not None
            assert got.covariances.tobytes() == want.covariances.tobytes()


# --------------------------------------------------------------------------- streaming


def test_streams_frames_before_a_later_error(tmp_path: Path) -> None:
    # ~1.3 MB of valid rows (more than one 1 MiB block), then a bad row: early frames
    # are yielded before the error is found
    rows = [f"{f},0,0,1,1,0.5,0" for f in range(1, 60001)]
    path = _write(tmp_path / "d.txt", HEADER + COLS + "\n" + "\n".join(rows) + "\n60001,0,0,1\n")
    it = read_detections(path)
    frame, dets = next(it)
    assert (frame, len(dets)) == (1, 1)
    with pytest.raises(FormatError, match=rf"d.txt:{len(rows) + 3}: expected 7 comma-separated"):
        for _ in it:
            pass


def test_frames_split_across_blocks_are_joined(tmp_path: Path) -> None:
    # one frame with 100k rows spans several 1 MiB blocks
    rows = "\n".join("7,0,0,1,1,0.25,1" for _ in range(100_000))
    path = _write(tmp_path / "d.txt", HEADER + COLS + "\n" + rows + "\n8,0,0,2,2,1,0\n")
    got = list(read_detections(path))
    assert [(f, len(d)) for f, d in got] == [(7, 100_000), (8, 1)]


def test_frames_filter_and_early_stop(tmp_path: Path) -> None:
    rows = "\n".join(f"{f},0,0,1,1,0.5,0" for f in range(1, 11))
    path = _write(tmp_path / "d.txt", HEADER + COLS + "\n" + rows + "\nnot a row\n")
    assert [f for f, _ in read_detections(path, frames=range(3, 6))] == [3, 4, 5]
    assert [f for f, _ in read_detections(path, frames={2, 9})] == [2, 9]
    assert list(read_detections(path, frames=[])) == []


def test_abandoned_iterator_closes_the_file(tmp_path: Path) -> None:
    rows = "\n".join(f"{f},0,0,1,1,0.5,0" for f in range(1, 11))
    path = _write(tmp_path / "d.txt", HEADER + COLS + "\n" + rows + "\n")
    it = read_detections(path)
    next(it)
    it.close()  # a ResourceWarning would fail the test (filterwarnings=error)
    del it


# --------------------------------------------------------------------------- errors


@pytest.mark.parametrize(
    ("text", "line", "message"),
    [
        ("# utrack-detections v2\n" + COLS + "\n", 1, "unknown format version 'v2'"),
        ("# utrack-detections\n" + COLS + "\n", 1, "expected the header"),
        ("# utrack-detections v1 extra\n" + COLS + "\n", 1, "expected the header"),
        ("# utrack-detectionsv1\n", 1, "expected the header"),
        ("# something else\n1,2\n", 1, "unrecognised header"),
        (HEADER, 1, "end of file after the version line: line 2 must be the column header"),
        (HEADER[:-1], 1, "end of file after the version line"),
        (HEADER + "frame,x,y,w,h,score,label\n", 2, "must start with"),
        (HEADER + COLS + ",c00,c01\n", 2, "covariance columns must be"),
        (HEADER + COLS + ",foo\n", 2, "unexpected column 'foo'"),
        (HEADER + COLS + ",extra:a,extra:a\n", 2, "duplicate column 'extra:a'"),
        (HEADER + COLS + ",extra:\n", 2, "unexpected column"),
        (HEADER + COLS + "\n1,0,0,1,1,0.5\n", 3, "expected 7 comma-separated columns"),
        (HEADER + COLS + "\n1,0,0,1,1,0.5,0,9\n", 3, "expected 7 comma-separated columns"),
        (HEADER + COLS + "\n1,0,0,1,1,0.5,0\n1,0,abc,1,1,0.5,0\n", 4, "column 3: 'abc' is not"),
        (HEADER + COLS + "\n1,0,0,1,1,0.5,\n", 3, "column 7: '' is not a number"),
        (HEADER + COLS + "\n1,0,0,1_0,1,0.5,0\n", 3, "column 4: '1_0' is not a number"),
        (HEADER + COLS + "\n0,0,0,1,1,0.5,0\n", 3, "frame must be an integer >= 1, got 0"),
        (HEADER + COLS + "\n1.5,0,0,1,1,0.5,0\n", 3, "frame must be an integer >= 1, got 1.5"),
        (HEADER + COLS + "\n2,0,0,1,1,0.5,0\n1,0,0,1,1,0.5,0\n", 4, "frame 1 comes after frame 2"),
        (HEADER + COLS + "\n1,0,nan,1,1,0.5,0\n", 3, "box contains NaN or inf"),
        (HEADER + COLS + "\n1,0,0,1e999,1,0.5,0\n", 3, "box contains NaN or inf"),
        (HEADER + COLS + "\n1,5,0,1,1,0.5,0\n", 3, "x1 <= x2 and y1 <= y2"),
        (HEADER + COLS + "\n1,0,0,1,1,1.5,0\n", 3, r"score must lie in \[0, 1\], got 1.5"),
        (HEADER + COLS + "\n1,0,0,1,1,nan,0\n", 3, r"score must lie in \[0, 1\], got nan"),
        (HEADER + COLS + "\n1,0,0,1,1,0.5,0.5\n", 3, "label must be an integer, got 0.5"),
        (HEADER + COV_COLS + "\n1,0,0,1,1,0.5,0,1,0,0,0,1,0,0,nan,0,1\n", 3, "covariance contains"),
        (HEADER + COV_COLS + "\n1,0,0,1,1,0.5,0,1,0,0,0,1,0,0,-1,0,1\n", 3, "negative variance"),
        (HEADER + COV_COLS + "\n1,0,0,1,1,0.5,0,1,2,0,0,1,0,0,1,0,1\n", 3, "not positive semi-def"),
    ],
)
def test_malformed_native_file(tmp_path: Path, text: str, line: int, message: str) -> None:
    path = _write(tmp_path / "bad.txt", text)
    with pytest.raises(FormatError, match=message) as info:
        list(read_detections(path))
    assert info.value.path == str(path)
    assert info.value.line == line
    assert str(info.value).startswith(f"{path}:{line}: ")


def test_first_bad_line_wins_across_checks(tmp_path: Path) -> None:
    # line 4 has a bad score, line 3 a bad box: the box error (earlier line) is reported
    text = HEADER + COLS + "\n1,0,0,1,1,0.5,0\n1,9,0,1,1,0.5,0\n1,0,0,1,1,2,0\n"
    with pytest.raises(FormatError, match=r":4: box must have"):
        list(read_detections(_write(tmp_path / "d.txt", text)))


def test_binary_file_is_a_format_error(tmp_path: Path) -> None:
    path = tmp_path / "d.txt"
    path.write_bytes(HEADER.encode() + COLS.encode() + b"\n1,0,0,1,1,0.5,0\n\xff\xfe\x00\n")
    with pytest.raises(FormatError, match=r"d.txt:4: not UTF-8 text \(byte 0xff"):
        list(read_detections(path))


def test_overlong_line_is_rejected(tmp_path: Path) -> None:
    path = _write(tmp_path / "d.txt", HEADER + COLS + "\n1," + "1" * 100_000 + ",0,1,1,0.5,0\n")
    with pytest.raises(FormatError, match=r"d.txt:3: line is longer than the limit"):
        list(read_detections(path))
    path = _write(tmp_path / "e.txt", "#" * 100_000)
    with pytest.raises(FormatError, match=r"e.txt:1: line is longer"):
        read_detections(path)


def test_missing_file_is_an_oserror(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        read_detections(tmp_path / "nope.txt")


# --------------------------------------------------------------------------- writer


def test_writer_rejects_out_of_order_frames(tmp_path: Path) -> None:
    path = tmp_path / "d.txt"
    dets = Detections(boxes=[[0, 0, 1, 1]], scores=[0.5])

    def write_twice() -> None:
        with DetectionWriter(path) as writer:
            writer.write(2, dets)
            writer.write(2, dets)

    with pytest.raises(UtrackError, match="strictly increasing order: frame 2 after frame 2"):
        write_twice()
    assert not path.exists()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("frame", "error", "message"),
    [
        (0, UtrackError, r"frame must be an integer in \[1,"),
        (2**53 + 1, UtrackError, r"frame must be an integer in \[1,"),
        (1.0, TypeError, "frame must be an int, got float"),
        (True, TypeError, "frame must be an int, got bool"),
    ],
)
def test_writer_rejects_bad_frames(
    tmp_path: Path, frame: object, error: type[Exception], message: str
) -> None:
    with pytest.raises(error, match=message):
        write_detections(tmp_path / "d.txt", [(frame, Detections.empty())])  # type: ignore[list-item]


def test_writer_covariance_consistency(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    with_cov, without = _dets(2, rng=rng, cov=True), _dets(2, rng=rng)
    with pytest.raises(UtrackError, match="frame 2 has covariances but the first non-empty"):
        write_detections(tmp_path / "a.txt", [(1, without), (2, with_cov)])
    with pytest.raises(UtrackError, match="frame 2 has no covariances"):
        write_detections(tmp_path / "a.txt", [(1, with_cov), (2, without)])
    write_detections(tmp_path / "b.txt", [(1, without), (2, with_cov)], covariances=False)
    assert all(d.covariances is None for _, d in read_detections(tmp_path / "b.txt"))
    assert not (tmp_path / "a.txt").exists()


def test_writer_extras_consistency(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    a, b = _dets(2, rng=rng, q=[1, 2]), _dets(2, rng=rng, r=[1, 2])
    with pytest.raises(UtrackError, match=r"frame 2 has extras \['r'\] but the file has"):
        write_detections(tmp_path / "a.txt", [(1, a), (2, b)])
    with pytest.raises(UtrackError, match="frame 1 lacks the extra field 'r'"):
        write_detections(tmp_path / "a.txt", [(1, a)], extras=["r"])
    write_detections(tmp_path / "b.txt", [(1, a), (2, b)], extras=[])
    assert all(not d.extras for _, d in read_detections(tmp_path / "b.txt"))
    emb = _dets(2, rng=rng, emb=np.zeros((2, 8)))
    with pytest.raises(
        UtrackError, match=r"extra field 'emb' must be a numeric array of shape \(2,\)"
    ):
        write_detections(tmp_path / "a.txt", [(1, emb)])
    bad_name = _dets(1, rng=rng, **{"a b": [1]})
    with pytest.raises(UtrackError, match="extra field name 'a b' cannot be a column name"):
        write_detections(tmp_path / "a.txt", [(1, bad_name)])
    with pytest.raises(UtrackError, match="duplicate extra field names"):
        DetectionWriter(tmp_path / "a.txt", extras=["q", "q"])
    with pytest.raises(TypeError, match="not a str"):
        DetectionWriter(tmp_path / "a.txt", extras="q")


def test_writer_rejects_huge_labels(tmp_path: Path) -> None:
    dets = Detections(boxes=[[0, 0, 1, 1]], scores=[0.5], labels=[2**60])
    with pytest.raises(UtrackError, match="label 1152921504606846976 exceeds"):
        write_detections(tmp_path / "d.txt", [(1, dets)])


def test_writer_misuse(tmp_path: Path) -> None:
    writer = DetectionWriter(tmp_path / "d.txt")
    with pytest.raises(RuntimeError, match="outside its with block"):
        writer.write(1, Detections.empty())
    with writer:
        with pytest.raises(TypeError, match="detections must be Detections, got list"):
            writer.write(1, [])  # type: ignore[arg-type]
    with pytest.raises(RuntimeError, match="entered only once"):
        with writer:
            pass
    with pytest.raises(TypeError, match=re.escape("pairs must hold (frame, Detections) tuples")):
        write_detections(tmp_path / "e.txt", [Detections.empty()])  # type: ignore[list-item]


def test_rows_after_the_last_requested_frame_are_not_checked(tmp_path: Path) -> None:
    rows = "\n".join(f"{f},0,0,1,1,0.5,0" for f in range(1, 6))
    text = HEADER + COLS + "\n" + rows + "\n6,0,0,1,1,0.5,0\n6,bad\n"
    path = _write(tmp_path / "d.txt", text)
    assert [f for f, _ in read_detections(path, frames={5})] == [5]
    assert [f for f, _ in read_detections(path, frames=range(1, 4))] == [1, 2, 3]
    with pytest.raises(FormatError, match=r"d.txt:9: expected 7"):
        list(read_detections(path, frames={6}))
    # a bad row *before* the last requested frame is still reported
    path = _write(tmp_path / "e.txt", HEADER + COLS + "\n1,0,0,1,1,0.5,0\n2,bad\n3,0,0,1,1,0.5,0\n")
    with pytest.raises(FormatError, match=r"e.txt:4: expected 7"):
        list(read_detections(path, frames={3}))


DOCS = Path(__file__).resolve().parents[2] / "docs" / "formats.md"


@pytest.mark.skipif(not DOCS.is_file(), reason="docs/formats.md not present")
def test_worked_example_in_the_docs(tmp_path: Path) -> None:
    text = DOCS.read_text(encoding="utf-8")
    block = text.split("### Worked example", 1)[1].split("```text\n", 1)[1].split("```", 1)[0]
    path = _write(tmp_path / "example.txt", block)
    got = list(read_detections(path))
    assert [(f, len(d)) for f, d in got] == [(1, 2), (3, 1)]
    first = got[0][1]
    np.testing.assert_array_equal(first.boxes[0], [100, 50, 140, 150])
    assert first.covariances is not None
    np.testing.assert_array_equal(
        first.covariances[0], [[4, 0, 2, 0], [0, 9, 0, 4.5], [2, 0, 4, 0], [0, 4.5, 0, 9]]
    )
    np.testing.assert_array_equal(first.covariances[1], 2.25 * np.eye(4))
    assert first.extras["iou_pred"].tolist() == [0.81, 0.4]
    # the example is exactly what the writer produces for these detections
    out = tmp_path / "again.txt"
    write_detections(out, got)
    assert out.read_text() == block


def test_writer_recovers_after_a_rejected_first_frame(tmp_path: Path) -> None:
    # a rejected frame writes nothing, not even the header it would have implied
    path = tmp_path / "d.txt"
    emb = Detections(boxes=[[0, 0, 1, 1]], scores=[0.5], extras={"emb": np.zeros((1, 4))})
    plain = Detections(boxes=[[0, 0, 1, 1]], scores=[0.5])
    with DetectionWriter(path) as writer:
        with pytest.raises(UtrackError, match="extra field 'emb' must be a numeric array"):
            writer.write(1, emb)
        writer.write(2, plain)
    assert path.read_text() == HEADER + COLS + "\n2,0.0,0.0,1.0,1.0,0.5,0\n"
