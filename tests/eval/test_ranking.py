"""Rank statistics: AUROC against a brute-force pair count, strata, partial Spearman."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core.errors import UtrackError
from utrack_core.eval import auroc, midranks, partial_spearman, stratified_auroc


def _brute(x, y):
    pos, neg = x[y], x[~y]
    diff = pos[:, None] - neg[None, :]
    return ((diff > 0).sum() + 0.5 * (diff == 0).sum()) / diff.size


@pytest.mark.parametrize("seed", range(6))
def test_auroc_equals_the_pair_count_with_and_without_ties(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 300))
    x = rng.normal(size=n)
    if seed % 2:
        x = np.round(x, 1)  # many ties
    y = rng.random(n) < rng.uniform(0.1, 0.9)
    y[0], y[-1] = True, False
    assert auroc(x, y) == pytest.approx(_brute(x, y), abs=1e-12)
    assert auroc(-x, y) == pytest.approx(1 - _brute(x, y), abs=1e-12)


def test_auroc_edge_cases():
    assert auroc([1.0, 2.0, 3.0], [0, 1, 1]) == 1.0
    assert auroc([3.0, 2.0, 1.0], [0, 1, 1]) == 0.0
    assert auroc([5.0, 5.0, 5.0, 5.0], [0, 1, 1, 0]) == 0.5  # all tied: chance
    assert np.isnan(auroc([1.0, 2.0], [1, 1]))
    np.testing.assert_array_equal(midranks([3.0, 1.0, 3.0, 2.0]), [3.5, 1.0, 3.5, 2.0])
    with pytest.raises(UtrackError, match="same length"):
        auroc([1.0, 2.0], [1])
    with pytest.raises(UtrackError, match="finite"):
        auroc([np.nan, 2.0], [1, 0])
    with pytest.raises(UtrackError, match="boolean or 0/1"):
        auroc([1.0, 2.0], [2, 0])


def test_stratified_auroc_counts_only_pairs_within_a_stratum():
    rng = np.random.default_rng(7)
    x = np.round(rng.normal(size=200), 1)
    y = rng.random(200) < 0.4
    s = rng.integers(0, 4, 200)
    got, pairs = stratified_auroc(x, y, s)
    diff = x[:, None] - x[None, :]
    use = y[:, None] & ~y[None, :] & (s[:, None] == s[None, :])
    want = ((diff > 0) & use).sum() + 0.5 * ((diff == 0) & use).sum()
    assert pairs == use.sum() and got == pytest.approx(want / use.sum(), abs=1e-12)
    # a value that only repeats the stratum carries nothing within it
    assert stratified_auroc(s.astype(float), y, s)[0] == 0.5
    assert stratified_auroc(x, y, np.zeros(200))[0] == pytest.approx(auroc(x, y))


def test_partial_spearman_removes_the_shared_variable():
    rng = np.random.default_rng(3)
    z = rng.normal(size=5000)
    x = z + 0.3 * rng.normal(size=5000)
    y = z + 0.3 * rng.normal(size=5000)  # x and y related only through z
    assert np.corrcoef(midranks(x), midranks(y))[0, 1] > 0.8
    assert abs(partial_spearman(x, y, z)) < 0.05
    w = rng.normal(size=5000)
    assert partial_spearman(x + w, y + w, z) > 0.5  # a shared part beyond z remains
    assert np.isnan(partial_spearman(np.ones(10), np.arange(10.0), np.arange(10.0) ** 2))
