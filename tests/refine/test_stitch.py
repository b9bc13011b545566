"""Tracklet stitching: synthetic golden cases, and the rules checked on real tracks."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from utrack_core.io import read_mot_results
from utrack_core.refine import RefineConfig, TrackResults, stitch_tracks
from utrack_core.refine.stitch import stitch_cost

from ..conftest import shared_path


def walker(frames, x0, vx, *, y0=100.0, tid=1, label=0):
    boxes = [[x0 + vx * f, y0, x0 + vx * f + 40, y0 + 100] for f in frames]
    n = len(frames)
    return TrackResults.from_arrays(frames, [tid] * n, boxes, labels=[label] * n)


def join(*parts: TrackResults) -> TrackResults:
    cat = lambda name: np.concatenate([getattr(p, name) for p in parts])  # noqa: E731
    return TrackResults.from_arrays(cat("frames"), cat("ids"), cat("boxes"), labels=cat("labels"))


def test_a_person_refound_by_a_new_track_is_linked():
    # walks right at 3 px/frame; hidden for frames 11-20, re-found as id 2; id 3 is elsewhere
    r = join(walker(range(1, 11), 0, 3, tid=1), walker(range(21, 31), 0, 3, tid=2),
             walker(range(21, 31), 600, -3, y0=300, tid=3))
    out = stitch_tracks(r)
    assert sorted(set(out.ids.tolist())) == [1, 3]
    assert out.ids[r.ids == 2].tolist() == [1] * 10
    np.testing.assert_array_equal(out.boxes, r.boxes)  # boxes untouched, order kept
    np.testing.assert_array_equal(out.frames, r.frames)


def test_one_to_one_takes_the_cheaper_total():
    # two walkers hidden together; both re-found: each continues the one on its own line
    r = join(walker(range(1, 11), 0, 3, tid=1), walker(range(1, 11), 0, 3, y0=400, tid=2),
             walker(range(16, 26), 0, 3, y0=400, tid=3), walker(range(16, 26), 0, 3, tid=4))
    out = stitch_tracks(r)
    assert out.ids[r.ids == 4].tolist() == [1] * 10
    assert out.ids[r.ids == 3].tolist() == [2] * 10


def test_chains_take_the_first_id():
    r = join(walker(range(1, 11), 0, 3, tid=5), walker(range(15, 25), 0, 3, tid=6),
             walker(range(30, 40), 0, 3, tid=7))
    assert set(stitch_tracks(r).ids.tolist()) == {5}


@pytest.mark.parametrize(
    ("later", "why"),
    [
        (lambda: walker(range(21, 31), 300, 3, tid=2), "far off the predicted path"),
        (lambda: walker(range(45, 55), 0, 3, tid=2), "gap of 34 missing frames > 30"),
        (lambda: walker(range(21, 31), 0, 3, tid=2, label=1), "another class"),
        (lambda: walker(range(5, 15), 0, 3, tid=2), "overlaps in time"),
        (lambda: walker(range(21, 23), 0, 3, tid=2), "2 rows < stitch_min_rows"),
    ],
)
def test_no_link(later, why):
    r = join(walker(range(1, 11), 0, 3, tid=1), later())
    assert set(stitch_tracks(r).ids.tolist()) == {1, 2}, why


def test_cost_is_chi_square_gated_and_grows_with_distance():
    first = walker(range(1, 11), 0, 3, tid=1)
    costs = []
    for shift in (0, 10, 20, 40):
        _, c = stitch_cost(join(first, walker(range(21, 31), shift, 3, tid=2)))
        costs.append(c[0, 1])
    assert costs == sorted(costs) and costs[0] < 1.0 < costs[-1]
    ids, c = stitch_cost(join(first, walker(range(21, 31), 0, 3, tid=2)))
    assert ids.tolist() == [1, 2] and np.isinf(c[1, 0]) and np.isinf(np.diag(c)).all()
    tight = RefineConfig(stitch_gate=1e-9)
    assert set(stitch_tracks(join(first, walker(range(21, 31), 10, 3, tid=2)),
                             config=tight).ids.tolist()) == {1, 2}


def test_empty_and_single():
    assert len(stitch_tracks(TrackResults.from_arrays([], [], np.zeros((0, 4))))) == 0
    one = walker(range(1, 5), 0, 1)
    assert stitch_tracks(one).ids.tolist() == one.ids.tolist()


@pytest.mark.parametrize("seq", ["MOT17-02-FRCNN", "MOT17-05-FRCNN"])
def test_links_on_real_tracks_obey_the_rules(seq):
    """On OC-SORT's val-half output: links are gated, time-disjoint, one-to-one, boxes kept."""
    res = TrackResults.from_frames(read_mot_results(shared_path("reference", "ocsort_plain",
                                                                f"{seq}.txt")))
    cfg = RefineConfig()
    out = stitch_tracks(res, config=cfg)
    np.testing.assert_array_equal(out.boxes, res.boxes)
    ids, cost = stitch_cost(res, config=cfg)
    col = {int(t): k for k, t in enumerate(ids)}
    links = 0
    for root in np.unique(out.ids):
        members = sorted(np.unique(res.ids[out.ids == root]).tolist(),
                         key=lambda t: res.frames[res.ids == t].min())
        assert root == members[0]  # the chain keeps its first id
        for a, b in itertools.pairwise(members):
            gap = res.frames[res.ids == b].min() - res.frames[res.ids == a].max()
            assert 1 <= gap <= cfg.stitch_max_gap + 1
            assert cost[col[a], col[b]] <= cfg.stitch_gate
            links += 1
    assert links == len(np.unique(res.ids)) - len(np.unique(out.ids)) > 0
