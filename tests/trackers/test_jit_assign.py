"""The numba association-round kernel against its NumPy twin (_assign.round_pairs)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba (optional accelerator) is not installed")

from utrack_core.trackers import _assign, _jit_assign

SINGLE_BACKEND = True  # compares both implementations itself (tests/trackers/conftest.py)


def _problem(rng, t, d, density):
    """IoU matrix with a given share of overlapping pairs (continuous values: no ties)."""
    rel = rng.uniform(0.0, 1.0, size=(t, d))
    rel[rng.random((t, d)) > density] = 0.0
    return rel


def _total(pairs, rel, rows, cols, scores, max_cost):
    c = 1.0 - rel[rows[pairs[:, 0]], cols[pairs[:, 1]]]
    if scores is not None:
        c = 1.0 - (1.0 - c) * scores[pairs[:, 1]]
    unmatched = len(rows) + len(cols) - 2 * len(pairs)
    return c.sum() + unmatched * max_cost / 2


@pytest.mark.parametrize("solver", ["numpy", "scipy", "lap"])
@pytest.mark.parametrize(("t", "d", "density"), [
    (1, 1, 1.0), (5, 7, 0.3), (40, 45, 0.05), (40, 45, 0.3), (60, 30, 0.8), (3, 50, 1.0),
])
@pytest.mark.parametrize("fuse", [False, True])
def test_round_pairs_equals_the_dense_round(solver, t, d, density, fuse):
    rng = np.random.default_rng([t, d, int(100 * density), fuse])
    for trial in range(20):
        rel = _problem(rng, t + 3, d + 2, density)
        rows = np.sort(rng.choice(t + 3, size=t, replace=False)).astype(np.int64)
        if trial % 2:
            rows = np.arange(t + 3, dtype=np.int64)  # the "every row" shortcut of the twin
        cols = rng.choice(d + 2, size=d, replace=False).astype(np.int64)
        scores = rng.uniform(0.1, 1.0, size=len(cols)) if fuse else None
        max_cost = 0.9 if trial % 3 else 0.5
        want = _assign.round_pairs(rel, rows, cols, scores, max_cost, solver)
        got = _jit_assign.round_pairs(rel, rows, cols, scores, max_cost, solver)
        assert got.dtype == np.int64 and got.shape[1] == 2
        assert (np.diff(got[:, 0]) > 0).all()  # sorted by row, each row once
        assert len(np.unique(got[:, 1])) == len(got)
        # continuous costs: the optimum is unique, so the pairs are the same
        np.testing.assert_array_equal(got, want)
        np.testing.assert_allclose(
            _total(got, rel, rows, cols, scores, max_cost),
            _total(want, rel, rows, cols, scores, max_cost),
        )


def test_round_pairs_with_ties_is_still_optimal():
    rng = np.random.default_rng(3)
    for _ in range(50):
        rel = rng.choice([0.0, 0.5, 0.8], size=(12, 14))
        rows = np.arange(12, dtype=np.int64)
        cols = np.arange(14, dtype=np.int64)
        want = _assign.round_pairs(rel, rows, cols, None, 0.9, "scipy")
        got = _jit_assign.round_pairs(rel, rows, cols, None, 0.9, "scipy")
        np.testing.assert_allclose(
            _total(got, rel, rows, cols, None, 0.9), _total(want, rel, rows, cols, None, 0.9)
        )
        assert (1.0 - rel[got[:, 0], got[:, 1]] < 0.9).all()


def test_round_pairs_empty_and_isolated():
    e = np.zeros(0, dtype=np.int64)
    rel = np.eye(4) * 0.7
    assert _jit_assign.round_pairs(rel, e, np.arange(4), None, 0.9, "numpy").shape == (0, 2)
    assert _jit_assign.round_pairs(rel, np.arange(4), e, None, 0.9, "numpy").shape == (0, 2)
    got = _jit_assign.round_pairs(rel, np.arange(4), np.arange(4)[::-1].copy(), None, 0.9,
                                  "numpy")
    np.testing.assert_array_equal(got, [[0, 3], [1, 2], [2, 1], [3, 0]])
    # nothing allowed: no pairs and no solver call
    none = _jit_assign.round_pairs(np.zeros((3, 3)), np.arange(3), np.arange(3), None, 0.9,
                                   "numpy")
    assert none.shape == (0, 2)


def test_greedy_edges_equals_the_twin():
    from utrack_core.matching import greedy_edges

    rng = np.random.default_rng(41)
    for trial in range(300):
        n_r, n_c = int(rng.integers(0, 9)), int(rng.integers(0, 9))
        allowed = rng.random((n_r, n_c)) < rng.uniform(0.1, 0.9)
        cost = rng.integers(0, 4, (n_r, n_c)) / 4.0  # many equal costs: ties by row
        r, c = np.nonzero(allowed)
        keys = rng.integers(0, 3, n_c).astype(float)  # equal keys: ties by column index
        for key in (None, keys.__getitem__):
            want = greedy_edges(r, c, cost[r, c], n_r, n_c, key)
            got = _jit_assign.greedy_edges(r, c, cost[r, c], n_r, n_c, key)
            np.testing.assert_array_equal(got, want, err_msg=f"trial {trial}")
            assert got.dtype == np.int64 and got.shape[1:] == (2,)


def test_greedy_edges_in_any_order_and_with_nan_or_inf_costs():
    """The twin scans each column's edges; the reference sorts them (NaN last, ties by row)."""
    from utrack_core.matching import greedy_edges

    rng = np.random.default_rng(42)
    for trial in range(300):
        n_r, n_c = int(rng.integers(1, 9)), int(rng.integers(1, 9))
        r, c = np.nonzero(rng.random((n_r, n_c)) < rng.uniform(0.1, 0.9))
        dup = rng.integers(0, len(r) + 1, int(rng.integers(0, 3)))  # repeated edges
        r, c = np.concatenate([r, r[dup[dup < len(r)]]]), np.concatenate([c, c[dup[dup < len(c)]]])
        cost = rng.choice([0.0, 0.25, 0.5, np.inf, -np.inf, np.nan], size=len(r))
        order = rng.permutation(len(r))
        r, c, cost = r[order], c[order], cost[order]
        keys = rng.integers(0, 3, n_c).astype(float)
        for key in (None, keys.__getitem__):
            want = greedy_edges(r, c, cost, n_r, n_c, key)
            got = _jit_assign.greedy_edges(r, c, cost, n_r, n_c, key)
            np.testing.assert_array_equal(got, want, err_msg=f"trial {trial}")


def _relaxation_problem(rng, n_t, n_d, full):
    """Track and detection boxes near each other, duplicates included (GIoU ties)."""
    centre = rng.uniform(0, 300, size=(max(n_t, n_d), 2))
    size = rng.uniform(20, 60, size=(len(centre), 2))
    base = np.column_stack([centre, centre + size])
    t_box = base[rng.integers(0, len(base), n_t)] + rng.normal(0, 3, (n_t, 4)).round()
    d_box = base[rng.integers(0, len(base), n_d)] + rng.normal(0, 3, (n_d, 4)).round()
    t_box[:, 2:] = np.maximum(t_box[:, 2:], t_box[:, :2] + 5)
    d_box[:, 2:] = np.maximum(d_box[:, 2:], d_box[:, :2] + 5)

    def covs(n):
        c = np.zeros((n, 4, 4))
        c[:, range(4), range(4)] = rng.uniform(1.0, 40.0, (n, 4))
        if full:
            a = rng.normal(size=(n, 4, 4))
            c = c + a @ a.transpose(0, 2, 1)
        return 0.5 * (c + c.transpose(0, 2, 1))

    return t_box, covs(n_t), d_box, covs(n_d)


@pytest.mark.parametrize("full", [False, True])
def test_relax_greedy_equals_the_composed_relaxation_stage(full):
    from dataclasses import replace

    from utrack_core import Detections
    from utrack_core.presets import uncertaintytrack
    from utrack_core.trackers._backend import kernels
    from utrack_core.trackers._common import relaxation_match

    base = uncertaintytrack("bytetrack").uncertainty
    variants = [
        base,
        replace(base, greedy_order="input"),
        replace(base, relaxation_score_weighted=True, relaxation_min_giou=0.1),
        replace(base, relaxation_min_giou=-0.2, ellipse_prob=0.5),
    ]
    numba_k = kernels("numba")
    rng = np.random.default_rng(7 + full)
    n_pairs = 0
    for trial in range(200):
        n_t, n_d = int(rng.integers(1, 12)), int(rng.integers(1, 12))
        t_box, t_cov, d_box, d_cov = _relaxation_problem(rng, n_t, n_d + 3, full)
        dets = Detections(boxes=d_box, scores=rng.uniform(0.1, 1.0, n_d + 3),
                          labels=rng.integers(0, 2, n_d + 3), covariances=d_cov)
        det_idx = rng.choice(n_d + 3, size=n_d, replace=False).astype(np.int64)
        labels = rng.integers(0, 2, n_t) if trial % 3 == 0 else None
        for unc in variants:
            # the reference: relaxation_match on the NumPy kernels (kern=None)
            want = relaxation_match(t_box, t_cov, dets, det_idx, unc, track_labels=labels)
            got = _jit_assign.relax_greedy(t_box, t_cov, dets, det_idx, unc, labels)
            np.testing.assert_array_equal(got, want, err_msg=f"trial {trial} {unc}")
            assert got.dtype == np.int64 and got.shape[1:] == (2,)
            # and what the numba kernel set's relaxation_match returns through it
            np.testing.assert_array_equal(
                relaxation_match(t_box, t_cov, dets, det_idx, unc, track_labels=labels,
                                 kern=numba_k), want)
            n_pairs += len(want)
    assert n_pairs > 500  # the problems really matched


def _crowd_stream(n, frames, seed):
    """Moving boxes with noisy diagonal covariances, a share of them very noisy."""
    from utrack_core import Detections

    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 30 * np.sqrt(n), size=(n, 2))
    wh = rng.uniform(20, 60, size=(n, 2)) * np.array([1.0, 2.0])
    vel = rng.normal(0, 3, size=(n, 2))
    out = []
    for _ in range(frames):
        xy = xy + vel
        seen = rng.random(n) > 0.15
        k = int(seen.sum())
        boxes = np.column_stack([xy, xy + wh])[seen] + rng.normal(0, 1.5, size=(k, 4))
        boxes[:, 2:] = np.maximum(boxes[:, 2:], boxes[:, :2] + 1.0)
        scores = np.where(rng.random(k) < 0.7, rng.uniform(0.6, 0.95, k),
                          rng.uniform(0.12, 0.6, k))
        var = rng.uniform(1, 30, size=(k, 4))
        var[rng.random(k) < 0.1] *= 100.0
        covs = np.zeros((k, 4, 4))
        covs[:, range(4), range(4)] = var
        out.append(Detections(boxes=boxes, scores=scores, labels=rng.integers(0, 2, k),
                              covariances=covs))
    return out


def test_relax_stage_equals_the_trackers_own_block():
    """ByteTrack on the numba kernels with and without the fused stage: the same output."""
    from dataclasses import replace

    from utrack_core import Detections
    from utrack_core.presets import uncertaintytrack
    from utrack_core.trackers import ByteTrack

    ut = replace(uncertaintytrack("bytetrack"), backend="numba")
    u = ut.uncertainty
    configs = [
        ut,
        replace(uncertaintytrack("bytetrack", released=True), backend="numba"),
        replace(ut, class_aware=True),
        replace(ut, uncertainty=replace(u, relaxation_max_age=3, relaxation_detections="high")),
        replace(ut, uncertainty=replace(u, ellipse_filter=False)),
        replace(ut, uncertainty=replace(u, relaxation_score_weighted=True)),
    ]
    streams = [_crowd_stream(30, 80, 1), _crowd_stream(120, 40, 2)]
    n_fused = 0
    for cfg in configs:
        for stream in streams:
            fused, own = ByteTrack(cfg), ByteTrack(cfg)
            assert fused._k.relax_stage is not None
            own._k = replace(own._k, relax_stage=None)  # the tracker's block
            for f, frame in enumerate(stream):
                # now and then an empty frame, or a frame after a skipped one
                dets = Detections.empty(with_covariances=True) if f % 11 == 5 else frame
                gap = 2 if f % 7 == 3 else 1
                a, b = fused.update(dets, frame_gap=gap), own.update(dets, frame_gap=gap)
                assert a.ids.tolist() == b.ids.tolist(), f"{cfg} frame {f}"
                np.testing.assert_array_equal(a.boxes, b.boxes)
                np.testing.assert_array_equal(a.covariances, b.covariances)
                np.testing.assert_array_equal(a.detection_index, b.detection_index)
            assert fused.num_tracks == own.num_tracks
            n_fused += 1
    assert n_fused == 2 * len(configs)


def test_relax_stage_leaves_large_problems_to_the_sparse_path(monkeypatch):
    from dataclasses import replace

    from utrack_core.presets import uncertaintytrack
    from utrack_core.trackers import ByteTrack, _common

    calls = []
    real = _jit_assign.relax_stage

    def spy(*args):
        out = real(*args)
        # handled in the kernel only when there is nothing to match (no candidates)
        calls.append(out is None or len(out[0]) == 0)
        return out

    monkeypatch.setattr(_common, "RELAXATION_SPARSE_MIN_CELLS", 0)
    cfg = replace(uncertaintytrack("bytetrack"), backend="numba")
    fused, own = ByteTrack(cfg), ByteTrack(cfg)
    fused._k = replace(fused._k, relax_stage=spy)
    own._k = replace(own._k, relax_stage=None)
    for dets in _crowd_stream(50, 40, 3):
        a, b = fused.update(dets), own.update(dets)
        assert a.ids.tolist() == b.ids.tolist()
        np.testing.assert_array_equal(a.boxes, b.boxes)
    assert calls and all(calls)


#: The UncertaintyConfig fields that existed when relax_stage was written; each one that the
#: tracker's tau2/relaxation block reads is handled by the kernel or by the conditions of
#: _common.fused_relaxation_stage.
FIELDS_KNOWN_TO_RELAX_STAGE = {
    "birth_max_uncertainty", "births_from_relaxed_boxes", "ellipse_filter", "ellipse_prob",
    "ellipse_rule", "greedy_matching", "greedy_order", "mahalanobis_gate", "measurement_noise",
    "ocsort_motion_noise", "relaxation", "relaxation_detections", "relaxation_max_age",
    "relaxation_min_giou", "relaxation_score_weighted", "relaxation_track_box", "tau1", "tau2",
    "uncertain_birth_hits",  # read by the births block only, after the fused stage
    "measurement_noise_scale",  # read by the Kalman update only
}


def test_a_new_uncertainty_option_is_checked_against_the_fused_stage():
    from dataclasses import fields

    from utrack_core.config import UncertaintyConfig

    new = {f.name for f in fields(UncertaintyConfig)} - FIELDS_KNOWN_TO_RELAX_STAGE
    assert not new, (
        f"new UncertaintyConfig field(s) {sorted(new)}: if ByteTrack's tau2/relaxation block "
        "reads one, make _jit_assign.relax_stage handle it or _common.fused_relaxation_stage "
        "return None for it (and add a configuration to "
        "test_relax_stage_equals_the_trackers_own_block); then list it here"
    )
