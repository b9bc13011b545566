"""iter_frames fills in the frames a file has no rows for."""

from __future__ import annotations

import pytest

from utrack_core import Detections
from utrack_core.errors import UtrackError
from utrack_core.io import iter_frames

ONE = Detections(boxes=[[0, 0, 1, 1]], scores=[0.5])


def test_fills_gaps_and_both_ends() -> None:
    got = list(iter_frames([(3, ONE), (5, ONE)], 1, 7))
    assert [(f, len(d)) for f, d in got] == [(1, 0), (2, 0), (3, 1), (4, 0), (5, 1), (6, 0), (7, 0)]
    assert got[2][1] is ONE


def test_default_range_ends_at_last_pair() -> None:
    assert [f for f, _ in iter_frames([(2, ONE), (4, ONE)])] == [1, 2, 3, 4]
    assert list(iter_frames([])) == []


def test_clips_to_first_and_last_and_stops_reading() -> None:
    def pairs():  # type: ignore[no-untyped-def]
        yield 1, ONE
        yield 4, ONE
        yield 9, ONE
        raise AssertionError("read past last")

    assert [f for f, _ in iter_frames(pairs(), 2, 5)] == [2, 3, 4, 5]


def test_empty_frames_with_covariances() -> None:
    ((_, d),) = iter_frames([], 1, 1, with_covariances=True)
    assert d.covariances is not None and d.covariances.shape == (0, 4, 4)
    assert list(iter_frames([], 3, 2)) == []


def test_errors() -> None:
    with pytest.raises(UtrackError, match="strictly increasing: frame 2 after frame 2"):
        list(iter_frames([(2, ONE), (2, ONE)]))
    with pytest.raises(UtrackError, match="last must be >= first - 1"):
        list(iter_frames([], 5, 2))
