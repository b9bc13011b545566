"""Fuzzing every file reader: only FormatError escapes, and it names the file and a line.

Inputs are valid files mutated by truncation, byte flips, deletions, duplicated lines and
insertions of hostile fields (NaN, inf, overflowing or 5000-digit numbers, NUL, invalid
UTF-8, non-ASCII digits, JSON brackets), plus arbitrary bytes and arbitrary text.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from utrack_core import Detections
from utrack_core.errors import FormatError
from utrack_core.io import (
    read_bdd100k,
    read_detections,
    read_mot_detections,
    read_mot_ground_truth,
    read_mot_results,
    read_seqinfo,
)

NATIVE = (
    b"# utrack-detections v1\n"
    b"frame,x1,y1,x2,y2,score,label,c00,c01,c02,c03,c11,c12,c13,c22,c23,c33,extra:q\n"
    b"1,10.5,20.0,50.25,120.0,0.9,0,4.0,0.0,1.0,0.0,9.0,0.0,2.0,4.0,0.0,9.0,0.75\n"
    b"1,0.0,0.0,1.0,1.0,0.5,3,1.0,0.0,0.0,0.0,1.0,0.0,0.0,1.0,0.0,1.0,nan\n"
    b"4,5.0,5.0,6.0,7.0,1.0,1,2.0,0.5,0.0,0.0,2.0,0.0,0.0,2.0,0.5,2.0,-1.0\n"
)
MOT_DET = (
    b"2,-1,10,20,30,40,0.9,-1,-1,-1\n1,-1,0,0,5,5,0.5,-1,-1,-1\n1,-1,1.5,2,3,4,0.25,-1,-1,-1\n"
)
MOT_GT17 = b"1,1,912,484,97,109,0,7,1\n2,1,912,484,97,109,1,1,0.5\n1,2,10,20,30,40,1,1,0.25\n"
MOT_GT15 = b"1,1,1703,385,157,339,1,-1,-1,-1\n1,3,1293,455,83,213,1,-1,-1,-1\n2,1,1,2,3,4,0,1,2,3\n"
MOT_RES = b"1,3,113.84,274.5,57.307,130.05,-1,-1,-1,-1\n2,3,1,2,3,4,0.5,-1,-1,-1\n"
BDD = (
    b'[{"name": "v-0000001.jpg", "videoName": "v", "frameIndex": 0, "labels": ['
    b'{"id": "00122062", "category": "car", "attributes": {"crowd": false}, '
    b'"box2d": {"x1": 0, "x2": 75.4, "y1": 346.5, "y2": 407.4}},\n'
    b'{"id": "7", "category": "pedestrian", "score": 0.5, '
    b'"box2d": {"x1": 1, "x2": 2, "y1": 3, "y2": 4}}]},\n'
    b'{"videoName": "v", "frameIndex": 1, "labels": []}]\n'
)
SEQINFO = (
    b"[Sequence]\nname=MOT17-02-FRCNN\nimDir=img1\nframeRate=30\nseqLength=600\n"
    b"imWidth=1920\nimHeight=1080\nimExt=.jpg\n\n"
)


def _check_detections(pairs: list[tuple[int, Detections]]) -> None:
    frames = [f for f, _ in pairs]
    assert frames == sorted(set(frames)) and all(f >= 1 for f in frames)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # tiny-eigenvalue repairs are not our concern here
        for _, d in pairs:  # the invariants Detections checks hold for what we return
            Detections(boxes=d.boxes, scores=d.scores, labels=d.labels, covariances=d.covariances)


READERS: dict[str, tuple[Callable[[Path], Any], bytes]] = {
    "native": (lambda p: _check_detections(list(read_detections(p))), NATIVE),
    "mot_det": (lambda p: _check_detections(list(read_detections(p))), MOT_DET),
    "mot_det_rescale": (lambda p: list(read_mot_detections(p, scores="rescale")), MOT_DET),
    "mot_gt17": (read_mot_ground_truth, MOT_GT17),
    "mot_gt15": (read_mot_ground_truth, MOT_GT15),
    "mot_results": (read_mot_results, MOT_RES),
    "bdd100k": (read_bdd100k, BDD),
    "seqinfo": (read_seqinfo, SEQINFO),
}

HOSTILE = [
    b",",
    b"\n",
    b"\r",
    b"\r\n",
    b" ",
    b"nan",
    b"-inf",
    b"1e999",
    b"-1e308",
    b"1e-400",
    b"9" * 5000,
    b"0." + b"1" * 3000,
    b"-0",
    b"1_0",
    b"0x1f",
    b"\x00",
    b"\xff",
    b"\xc3",
    "\uff11".encode(),
    "\u0661".encode(),
    b"\xef\xbb\xbf",
    b"#",
    b";",
    b"=",
    b"[",
    b"]",
    b"{",
    b"}",
    b'"',
    b":",
    b"null",
    b"true",
    b"[Sequence]",
    b"# utrack-detections v1\n",
]


@st.composite
def mutated(draw: st.DrawFn, base: bytes) -> bytes:
    data = bytearray(base)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["truncate", "flip", "insert", "delete", "duplicate"]))
        pos = draw(st.integers(0, len(data)))
        if op == "truncate":
            del data[pos:]
        elif op == "flip" and data:
            data[min(pos, len(data) - 1)] = draw(st.integers(0, 255))
        elif op == "insert":
            data[pos:pos] = draw(st.sampled_from(HOSTILE) | st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del data[pos : pos + draw(st.integers(1, 20))]
        elif op == "duplicate":
            lines = bytes(data).split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(i, lines[i])
            data = bytearray(b"\n".join(lines))
    return bytes(data)


def _run(reader: Callable[[Path], Any], path: Path, data: bytes) -> None:
    path.write_bytes(data)
    err: FormatError | None = None
    try:
        reader(path)
    except FormatError as exc:  # the only exception type allowed to escape
        err = exc
    if err is not None:
        assert err.path == str(path)
        assert isinstance(err.line, int), err
        assert 1 <= err.line <= data.count(b"\n") + 1, err
        assert str(err).startswith(f"{path}:{err.line}: ")
        assert err.message


def fuzz(max_examples: int) -> settings:
    # CI runs a bounded, fixed-seed set; long runs scale it: UTRACK_FUZZ_EXAMPLES=5000
    scale = os.environ.get("UTRACK_FUZZ_EXAMPLES")
    return settings(
        derandomize=True,
        max_examples=int(scale) if scale else max_examples,
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


@pytest.mark.parametrize("name", sorted(READERS))
def test_valid_bases_parse(tmp_path: Path, name: str) -> None:
    reader, base = READERS[name]
    path = tmp_path / "f"
    path.write_bytes(base)
    reader(path)


@pytest.mark.parametrize("name", sorted(READERS))
@fuzz(250)
@given(data=st.data())
def test_mutated_files(tmp_path: Path, name: str, data: st.DataObject) -> None:
    reader, base = READERS[name]
    _run(reader, tmp_path / "f", data.draw(mutated(base)))


@pytest.mark.parametrize("name", sorted(READERS))
@fuzz(60)
@given(blob=st.binary(max_size=400) | st.text(max_size=200).map(str.encode))
def test_arbitrary_bytes(tmp_path: Path, name: str, blob: bytes) -> None:
    _run(READERS[name][0], tmp_path / "f", blob)


@pytest.mark.parametrize("name", sorted(READERS))
def test_oversized_inputs(tmp_path: Path, name: str) -> None:
    reader, base = READERS[name]
    for blob in (
        b"1" * 200_000,  # one huge line without newline
        base + b"9" * 100_000 + b"\n",  # a huge trailing field
        base.replace(b",", b"," + b"7" * 70_000, 1),  # a field longer than a line may be
        np.random.default_rng(0).integers(0, 256, 300_000, dtype=np.uint8).tobytes(),
    ):
        _run(reader, tmp_path / "f", blob)
