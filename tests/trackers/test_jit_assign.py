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
