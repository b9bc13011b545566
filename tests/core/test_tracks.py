"""``Tracks``: the per-frame tracker output (rule 10)."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core import UtrackError
from utrack_core.tracks import Track, Tracks


def _tracks(k: int = 3) -> Tracks:
    return Tracks(
        ids=np.arange(1, k + 1, dtype=np.int64),
        boxes=np.arange(4 * k, dtype=np.float64).reshape(k, 4) + np.array([0.0, 0.0, 5.0, 5.0]),
        covariances=np.broadcast_to(np.eye(4), (k, 4, 4)).copy(),
        scores=np.linspace(0.5, 0.9, k),
        labels=np.zeros(k, dtype=np.int64),
        detection_index=np.array([0, -1, 2][:k], dtype=np.int64),
    )


def test_empty() -> None:
    t = Tracks.empty()
    assert len(t) == 0
    assert t.ids.shape == (0,) and t.ids.dtype == np.int64
    assert t.boxes.shape == (0, 4) and t.boxes.dtype == np.float64
    assert t.covariances.shape == (0, 4, 4)
    assert t.scores.shape == (0,)
    assert t.labels.shape == (0,) and t.detection_index.shape == (0,)
    assert list(t) == []
    assert len(t[:]) == 0
    assert repr(t) == "Tracks(n=0, ids=[])"


def test_row_view_and_indexing() -> None:
    t = _tracks()
    row = t[1]
    assert isinstance(row, Track)
    assert (row.id, row.label, row.detection_index) == (2, 0, -1)
    assert isinstance(row.id, int) and isinstance(row.score, float)
    assert row.box.shape == (4,) and row.covariance.shape == (4, 4)
    assert t[-1].id == 3
    assert t[1:].ids.tolist() == [2, 3]
    assert t[t.detection_index >= 0].ids.tolist() == [1, 3]
    assert t[np.array([2, 0])].ids.tolist() == [3, 1]
    assert [r.id for r in t] == [1, 2, 3]
    assert repr(t) == "Tracks(n=3, ids=[1, 2, 3])"
    with pytest.raises(IndexError):
        t[3]


def test_read_only_and_frozen() -> None:
    t = _tracks()
    for name in ("ids", "boxes", "covariances", "scores", "labels", "detection_index"):
        arr = getattr(t, name)
        assert not arr.flags.writeable, name
    with pytest.raises(ValueError, match="read-only"):
        t.boxes[0, 0] = 1.0
    with pytest.raises(AttributeError):
        t.ids = np.zeros(3, dtype=np.int64)  # type: ignore[misc]
    assert not t[1:].boxes.flags.writeable


def test_shape_checks() -> None:
    good = _tracks()
    with pytest.raises(UtrackError, match=r"Tracks.boxes must have shape \(3, 4\), got \(2, 4\)"):
        Tracks(
            ids=good.ids,
            boxes=good.boxes[:2],
            covariances=good.covariances,
            scores=good.scores,
            labels=good.labels,
            detection_index=good.detection_index,
        )
    with pytest.raises(UtrackError, match=r"Tracks.covariances must have shape \(3, 4, 4\)"):
        Tracks(
            ids=good.ids,
            boxes=good.boxes,
            covariances=np.zeros((3, 4)),
            scores=good.scores,
            labels=good.labels,
            detection_index=good.detection_index,
        )
    with pytest.raises(UtrackError, match=r"Tracks.ids must have shape \(K,\), got \(\)"):
        Tracks(
            ids=np.int64(1),
            boxes=good.boxes,
            covariances=good.covariances,
            scores=good.scores,
            labels=good.labels,
            detection_index=good.detection_index,
        )


def test_plain_tracks_copy_and_pickle_as_read_only_tracks():
    import copy
    import pickle

    t = Tracks._trusted(np.array([3, 5]), np.array([[0.0, 0, 10, 20], [5, 5, 9, 9]]),
                        np.tile(np.eye(4), (2, 1, 1)), np.array([0.9, 0.8]),
                        np.zeros(2, dtype=np.int64), np.array([0, -1]))
    for twin in (pickle.loads(pickle.dumps(t)), copy.deepcopy(t)):
        assert type(twin) is Tracks
        for name in ("ids", "boxes", "covariances", "scores", "labels", "detection_index"):
            np.testing.assert_array_equal(getattr(twin, name), getattr(t, name))
            assert not getattr(twin, name).flags.writeable, name
