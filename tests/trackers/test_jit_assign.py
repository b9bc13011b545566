"""The numba greedy matching against its NumPy twin (matching.greedy_edges)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba", reason="numba (optional accelerator) is not installed")

from utrack_core.trackers._numba import _jit_assign

SINGLE_BACKEND = True  # compares both implementations itself (tests/trackers/conftest.py)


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
