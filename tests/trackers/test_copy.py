"""A tracker copied (``copy.deepcopy``) or pickled mid-stream goes on as the original would."""

from __future__ import annotations

import copy
import importlib.util
import pickle
from dataclasses import replace

import numpy as np
import pytest

from utrack_core import OCSORT, ByteTrack, Detections
from utrack_core.presets import baseline, uncertaintytrack
from utrack_core.trackers._store import TrackStore

SINGLE_BACKEND = True  # the backends are parametrized here (conftest.py)
BACKENDS = ["numpy"] + (["numba"] if importlib.util.find_spec("numba") else [])


def _frames(n: int) -> list[Detections]:
    rng = np.random.default_rng(0)
    start = rng.uniform(0, 800, (12, 2))
    out = []
    for f in range(n):
        tl = start + 3.0 * f
        size = np.array([40.0, 90.0])
        boxes = np.concatenate([tl, tl + size], axis=1) + rng.normal(0, 1, (12, 4))
        keep = rng.random(12) > 0.1  # people missed now and then: lost tracks, re-finds
        covs = np.tile(np.diag([4.0, 9.0, 4.0, 9.0]), (int(keep.sum()), 1, 1))
        out.append(Detections(boxes=boxes[keep], scores=rng.uniform(0.3, 1.0, 12)[keep],
                              covariances=covs))
    return out


CONFIGS = [
    ("bytetrack", lambda: baseline("bytetrack")),
    ("ut-bytetrack", lambda: uncertaintytrack("bytetrack")),
    ("ut-bytetrack-cal", lambda: uncertaintytrack("bytetrack", variant="calibrated")),
    ("ocsort", lambda: baseline("ocsort")),
    ("ut-ocsort", lambda: uncertaintytrack("ocsort")),
]


def _same(a, b) -> None:
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.ids, y.ids)
        np.testing.assert_array_equal(x.boxes, y.boxes)
        np.testing.assert_array_equal(x.covariances, y.covariances)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(("name", "make"), CONFIGS, ids=[c[0] for c in CONFIGS])
def test_copies_and_pickles_go_on_as_the_original(name, make, backend):
    frames = _frames(60)
    cfg = replace(make(), backend=backend)
    cls = ByteTrack if "bytetrack" in name else OCSORT
    tracker = cls(cfg)
    for d in frames[:30]:
        tracker.update(d)
    twins = [copy.deepcopy(tracker), pickle.loads(pickle.dumps(tracker))]
    # the twins run first: a copy that shared arrays with the original would change it
    ran = [[t.update(d) for d in frames[30:]] for t in twins]
    original = [tracker.update(d) for d in frames[30:]]
    assert sum(len(o) for o in original) > 0
    for r in ran:
        _same(original, r)


def test_a_copied_store_writes_through_its_field_views():
    store = TrackStore.zeros({"id": ((), np.int64), "mean": ((8,), np.float64),
                              "cov": ((8, 8), np.float64)}, 3)
    store.mean  # noqa: B018 - caches the field view, as the trackers do
    for twin in (copy.deepcopy(store), pickle.loads(pickle.dumps(store))):
        twin.mean[1, 2] = 5.0
        twin.id[2] = 7
        assert twin.take(np.array([1, 2])).mean[0, 2] == 5.0  # reached the block
        assert twin.take(np.array([2])).id[0] == 7
    assert store.mean[1, 2] == 0.0 and store.id[2] == 0  # the original is untouched
    with pytest.raises(AttributeError):
        store.__missing_dunder__  # noqa: B018


def test_taken_stores_have_their_views_and_old_layout_pickles_load():
    spec = {"id": ((), np.int64), "mean": ((8,), np.float64), "cov": ((8, 8), np.float64)}
    store = TrackStore.zeros(spec, 3)
    store.id[:] = [4, 5, 6]
    taken = store.take(np.array([2, 0]))
    assert {"id", "mean", "cov"} <= set(vars(taken))  # built with the store, not on access
    taken.mean[0, 1] = 3.0
    assert taken.take(np.array([0])).mean[0, 1] == 3.0 and taken.id.tolist() == [6, 4]
    # A layout pickled before it had `views` (its state lacks the slot) still takes rows.
    layout = store._layout
    rebuild, args, state = layout.__reduce_ex__(2)[:3]
    old = rebuild(*args)
    old.__setstate__((None, {k: v for k, v in state[1].items() if k != "views"}))
    assert old.views == layout.views
    assert TrackStore(old, store._blocks).take(np.array([1])).id[0] == 5
