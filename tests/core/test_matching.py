"""Assignment: Hungarian (both gating semantics, every solver), greedy, entropy-greedy."""

from __future__ import annotations

import itertools
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from utrack_core import UtrackError
from utrack_core.matching import (
    Matches,
    available_solvers,
    greedy,
    greedy_ordered,
    hungarian,
    linear_sum_assignment_numpy,
)

EMPTY_SHAPES = [(0, 0), (0, 3), (2, 0)]
SOLVERS = ["numpy", "scipy", "lap", "auto"]


@pytest.fixture(params=SOLVERS)
def solver(request: pytest.FixtureRequest) -> str:
    name: str = request.param
    if name == "scipy":
        pytest.importorskip("scipy.optimize")
    if name == "lap":
        pytest.importorskip("lap")
    return name


def _random_cost(
    rng: np.random.Generator, n: int, m: int, *, p_inf: float = 0.0, integer: bool = False
) -> np.ndarray:
    c = rng.integers(0, 4, size=(n, m)).astype(float) if integer else rng.random((n, m))
    return np.where(rng.random((n, m)) < p_inf, np.inf, c)


def _check_contract(res: Matches, n: int, m: int) -> None:
    pairs, ur, uc = res
    assert pairs.dtype == ur.dtype == uc.dtype == np.int64
    assert pairs.ndim == 2 and pairs.shape[1] == 2
    assert np.all(np.diff(pairs[:, 0]) > 0)  # sorted by row, rows unique
    assert len(set(pairs[:, 1].tolist())) == len(pairs)
    assert np.all(np.diff(ur) > 0) and np.all(np.diff(uc) > 0)
    assert sorted([*pairs[:, 0].tolist(), *ur.tolist()]) == list(range(n))
    assert sorted([*pairs[:, 1].tolist(), *uc.tolist()]) == list(range(m))


# ----------------------------------------------------------------------------- brute force
def _brute_filter(c: np.ndarray) -> tuple[int, float]:
    """Best full assignment of min(n, m) pairs: fewest forbidden pairs, then least cost."""
    n, m = c.shape
    best = (10**9, np.inf)
    if n <= m:
        for cols in itertools.permutations(range(m), n):
            v = c[np.arange(n), list(cols)]
            fin = np.isfinite(v)
            best = min(best, (int((~fin).sum()), float(v[fin].sum())))
    else:
        for rows in itertools.permutations(range(n), m):
            v = c[list(rows), np.arange(m)]
            fin = np.isfinite(v)
            best = min(best, (int((~fin).sum()), float(v[fin].sum())))
    return best


def _partial_matchings(n: int, m: int) -> list[list[tuple[int, int]]]:
    out: list[list[tuple[int, int]]] = []

    def rec(r: int, used: frozenset[int], acc: list[tuple[int, int]]) -> None:
        if r == n:
            out.append(acc)
            return
        rec(r + 1, used, acc)
        for k in range(m):
            if k not in used:
                rec(r + 1, used | {k}, [*acc, (r, k)])

    rec(0, frozenset(), [])
    return out


def _augmented_cost(c: np.ndarray, pairs: np.ndarray, max_cost: float) -> float:
    """ByteTrack's objective: matched costs plus max_cost / 2 per unmatched row or column."""
    n, m = c.shape
    k = len(pairs)
    matched = float(c[pairs[:, 0], pairs[:, 1]].sum()) if k else 0.0
    return matched + (n - k + m - k) * max_cost / 2


def _brute_augment(c: np.ndarray, max_cost: float) -> float:
    best = np.inf
    for pm in _partial_matchings(*c.shape):
        p = np.array(pm, dtype=np.int64).reshape(-1, 2)
        if len(p) and not np.all(c[p[:, 0], p[:, 1]] < max_cost):
            continue
        best = min(best, _augmented_cost(c, p, max_cost))
    return best


# ----------------------------------------------------------------------------- pure-NumPy LSA
def test_lsa_numpy_against_brute_force() -> None:
    rng = np.random.default_rng(0)
    for trial in range(150):
        n, m = (int(v) for v in rng.integers(1, 7, size=2))
        c = _random_cost(rng, n, m, integer=trial % 2 == 0)  # integers: many ties
        r, k = linear_sum_assignment_numpy(c)
        assert r.dtype == k.dtype == np.int64
        assert len(r) == min(n, m) and np.all(np.diff(r) > 0) and len(set(k.tolist())) == len(k)
        assert c[r, k].sum() == pytest.approx(_brute_filter(c)[1], abs=1e-12)


def test_lsa_numpy_against_scipy() -> None:
    optimize = pytest.importorskip("scipy.optimize")
    rng = np.random.default_rng(1)
    for trial in range(40):
        n, m = (int(v) for v in rng.integers(1, 40, size=2))
        c = _random_cost(rng, n, m, integer=trial % 3 == 0) * rng.uniform(0.1, 1e3)
        if trial % 4 == 1:
            c = c - c.max()  # negative costs
        r, k = linear_sum_assignment_numpy(c)
        r2, k2 = optimize.linear_sum_assignment(c)
        assert len(r) == len(r2)
        np.testing.assert_allclose(c[r, k].sum(), c[r2, k2].sum(), rtol=1e-12, atol=1e-9)
        if trial % 3 != 0:  # continuous costs: the optimum is unique
            np.testing.assert_array_equal(k, k2)


def test_lsa_numpy_equals_scipy_on_wide_matrices() -> None:
    optimize = pytest.importorskip("scipy.optimize")
    rng = np.random.default_rng(5)
    for shape in ((20, 158), (158, 20)):
        c = _random_cost(rng, *shape, integer=False)
        r, k = linear_sum_assignment_numpy(c)
        r2, k2 = optimize.linear_sum_assignment(c)
        np.testing.assert_array_equal(r, r2)
        np.testing.assert_array_equal(k, k2)


def test_lsa_numpy_golden_and_errors() -> None:
    r, k = linear_sum_assignment_numpy([[4.0, 1.0, 3.0], [2.0, 0.0, 5.0], [3.0, 2.0, 2.0]])
    # 1 + 2 + 2 = 5 is the optimum (0 -> 1, 1 -> 0, 2 -> 2)
    assert (r.tolist(), k.tolist()) == ([0, 1, 2], [1, 0, 2])
    r, k = linear_sum_assignment_numpy([[5.0], [1.0], [3.0]])  # tall: one pair
    assert (r.tolist(), k.tolist()) == ([1], [0])
    for shape in EMPTY_SHAPES:
        r, k = linear_sum_assignment_numpy(np.zeros(shape))
        assert r.shape == k.shape == (0,) and r.dtype == np.int64
    with pytest.raises(UtrackError, match="linear_sum_assignment_numpy needs finite costs"):
        linear_sum_assignment_numpy([[np.inf, 1.0]])
    with pytest.raises(UtrackError, match=r"cost must be 2-D, got shape \(3,\)"):
        linear_sum_assignment_numpy([1.0, 2.0, 3.0])


# ----------------------------------------------------------------------------- hungarian filter
def test_hungarian_filter_against_brute_force(solver: str) -> None:
    rng = np.random.default_rng(2)
    for trial in range(120):
        n, m = (int(v) for v in rng.integers(1, 7, size=2))
        c = _random_cost(rng, n, m, p_inf=0.3, integer=trial % 3 == 0)
        res = hungarian(c, solver=solver)  # type: ignore[arg-type]
        _check_contract(res, n, m)
        n_forbidden, best = _brute_filter(c)
        assert len(res.pairs) == min(n, m) - n_forbidden
        got = c[res.pairs[:, 0], res.pairs[:, 1]].sum() if len(res.pairs) else 0.0
        assert got == pytest.approx(best, abs=1e-12)


def test_hungarian_filter_against_scipy(solver: str) -> None:
    optimize = pytest.importorskip("scipy.optimize")
    rng = np.random.default_rng(3)
    for _ in range(20):
        n, m = (int(v) for v in rng.integers(7, 40, size=2))
        c = _random_cost(rng, n, m, p_inf=0.5)
        # keep one full assignment finite so that SciPy's problem is feasible
        rows, cols = rng.permutation(n)[: min(n, m)], rng.permutation(m)[: min(n, m)]
        c[rows, cols] = rng.random(min(n, m))
        r2, k2 = optimize.linear_sum_assignment(c)
        res = hungarian(c, solver=solver)  # type: ignore[arg-type]
        assert len(res.pairs) == len(r2)
        np.testing.assert_allclose(
            c[res.pairs[:, 0], res.pairs[:, 1]].sum(), c[r2, k2].sum(), rtol=1e-12
        )
        np.testing.assert_array_equal(res.pairs, np.column_stack([r2, k2]))  # unique optimum


def test_hungarian_filter_drops_after_solving(solver: str) -> None:
    rng = np.random.default_rng(4)
    for _ in range(30):
        c = _random_cost(rng, 5, 6)
        full = hungarian(c, solver=solver)  # type: ignore[arg-type]
        gated = hungarian(c, max_cost=0.4, solver=solver)  # type: ignore[arg-type]
        keep = c[full.pairs[:, 0], full.pairs[:, 1]] <= 0.4
        np.testing.assert_array_equal(gated.pairs, full.pairs[keep])


# ----------------------------------------------------------------------------- hungarian augment
def test_gating_semantics_differ() -> None:
    """Filter takes the cheapest full assignment; augment weighs leaving pairs unmatched.

    ``[[0.2, 0.6], [0.6, 5.0]]`` with max_cost 0.7: the full assignment with the least
    total is the anti-diagonal (1.2 < 5.2), and both of its pairs pass 0.6 <= 0.7. Under
    augmentation an unmatched row or column costs 0.35, so (0, 0) alone costs
    0.2 + 2 * 0.35 = 0.9 < 1.2, and that wins.
    """
    c = np.array([[0.2, 0.6], [0.6, 5.0]])
    assert hungarian(c, max_cost=0.7, gating="filter").pairs.tolist() == [[0, 1], [1, 0]]
    res = hungarian(c, max_cost=0.7, gating="augment")
    assert res.pairs.tolist() == [[0, 0]]
    assert res.unmatched_rows.tolist() == [1] and res.unmatched_cols.tolist() == [1]


def test_hungarian_augment_against_brute_force(solver: str) -> None:
    rng = np.random.default_rng(5)
    for trial in range(100):
        n, m = (int(v) for v in rng.integers(1, 6, size=2))
        c = _random_cost(rng, n, m, p_inf=0.2, integer=trial % 3 == 0)
        max_cost = float(rng.choice([0.3, 0.5, 0.9, 2.0]))
        res = hungarian(c, max_cost=max_cost, gating="augment", solver=solver)  # type: ignore[arg-type]
        _check_contract(res, n, m)
        if len(res.pairs):
            assert np.all(c[res.pairs[:, 0], res.pairs[:, 1]] < max_cost)
        assert _augmented_cost(c, res.pairs, max_cost) == pytest.approx(
            _brute_augment(c, max_cost), abs=1e-12
        )


def test_hungarian_augment_against_lap(solver: str) -> None:
    """ByteTrack semantics: equal optimal augmented cost as ``lap.lapjv(cost_limit=...)``,
    and equal pairs (the optimum is unique for continuous random costs)."""
    lap = pytest.importorskip("lap")
    rng = np.random.default_rng(6)
    for _ in range(60):
        n, m = (int(v) for v in rng.integers(1, 25, size=2))
        c = _random_cost(rng, n, m, p_inf=0.2)
        max_cost = float(rng.uniform(0.2, 1.0))
        _, x, _ = lap.lapjv(np.where(np.isinf(c), 1e6, c), extend_cost=True, cost_limit=max_cost)
        rows = np.flatnonzero(x >= 0)
        ref = np.column_stack([rows, x[rows]]).astype(np.int64)
        res = hungarian(c, max_cost=max_cost, gating="augment", solver=solver)  # type: ignore[arg-type]
        assert _augmented_cost(c, res.pairs, max_cost) == pytest.approx(
            _augmented_cost(c, ref, max_cost), abs=1e-12
        )
        np.testing.assert_array_equal(res.pairs, ref)


def test_hungarian_augment_negative_max_cost(solver: str) -> None:
    """Regression: ``lap`` substituted +inf by ``2 * max_cost + 1``, which is *below*
    max_cost when max_cost < -1 and made a forbidden pair look attractive."""
    # e.g. negated similarities; +inf forbids. With the old substitute -5 the anti-diagonal
    # (-10) beat the diagonal (-8) and was then dropped, leaving nothing matched.
    c = np.array([[-4.0, np.inf], [np.inf, -4.0]])
    res = hungarian(c, max_cost=-3.0, gating="augment", solver=solver)  # type: ignore[arg-type]
    assert res.pairs.tolist() == [[0, 0], [1, 1]]
    assert _augmented_cost(c, res.pairs, -3.0) == pytest.approx(_brute_augment(c, -3.0))


def test_hungarian_augment_never_takes_pairs_at_the_limit(solver: str) -> None:
    c = np.array([[0.9, 0.95], [0.2, 0.9]])
    res = hungarian(c, max_cost=0.9, gating="augment", solver=solver)  # type: ignore[arg-type]
    assert res.pairs.tolist() == [[1, 0]]
    assert (
        len(hungarian(np.full((2, 2), 1.0), max_cost=0.9, gating="augment", solver=solver).pairs)
        == 0
    )


def test_hungarian_all_forbidden(solver: str) -> None:
    c = np.full((2, 3), np.inf)
    for gating in ("filter", "augment"):
        res = hungarian(c, max_cost=0.5, gating=gating, solver=solver)  # type: ignore[arg-type]
        assert res.pairs.shape == (0, 2)
        assert res.unmatched_rows.tolist() == [0, 1] and res.unmatched_cols.tolist() == [0, 1, 2]


@pytest.mark.parametrize(("n", "m"), EMPTY_SHAPES)
def test_matchers_empty(n: int, m: int, solver: str) -> None:
    c = np.zeros((n, m))
    results = [
        hungarian(c, solver=solver),  # type: ignore[arg-type]
        hungarian(c, max_cost=0.5, gating="augment", solver=solver),  # type: ignore[arg-type]
        greedy(c),
        greedy_ordered(c, np.arange(m)),
    ]
    for res in results:
        assert res.pairs.shape == (0, 2) and res.pairs.dtype == np.int64
        assert res.unmatched_rows.tolist() == list(range(n))
        assert res.unmatched_cols.tolist() == list(range(m))


@settings(derandomize=True, max_examples=100, deadline=None)
@given(
    hnp.arrays(
        np.float64,
        hnp.array_shapes(min_dims=2, max_dims=2, min_side=0, max_side=6),
        elements=st.one_of(st.floats(-10, 10), st.just(np.inf)),
    ),
    st.sampled_from([0.5, 3.0, np.inf]),
)
def test_matches_contract(c: np.ndarray, max_cost: float) -> None:
    n, m = c.shape
    for res in (
        hungarian(c, max_cost=max_cost, solver="numpy"),
        greedy(c, max_cost=max_cost),
        greedy_ordered(c, np.arange(m)[::-1], max_cost=max_cost),
    ):
        _check_contract(res, n, m)
        if len(res.pairs):
            assert np.all(c[res.pairs[:, 0], res.pairs[:, 1]] <= max_cost)
    if np.isfinite(max_cost):
        _check_contract(hungarian(c, max_cost=max_cost, gating="augment", solver="numpy"), n, m)


def test_hungarian_examples_and_solvers() -> None:
    assert "numpy" in available_solvers()
    assert available_solvers()[-1] == "numpy"
    cost = np.array([[0.1, 0.9], [0.8, 0.95]])
    assert hungarian(cost, max_cost=0.9, gating="augment").pairs.tolist() == [[0, 0]]
    assert hungarian(cost, max_cost=1.0).pairs.tolist() == [[0, 0], [1, 1]]


def test_missing_solver_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "lap", None)  # makes `import lap` fail
    assert "lap" not in available_solvers()
    with pytest.raises(
        ImportError, match=r"solver='lap' needs the optional package 'lap' \(pip install lap\)"
    ):
        hungarian(np.zeros((2, 2)), solver="lap")
    # auto falls back silently
    assert len(hungarian(np.zeros((2, 2))).pairs) == 2


# ----------------------------------------------------------------------------- greedy
def _greedy_reference(c: np.ndarray, max_cost: float) -> list[list[int]]:
    cand = sorted(
        (c[r, k], r, k)
        for r in range(c.shape[0])
        for k in range(c.shape[1])
        if np.isfinite(c[r, k]) and c[r, k] <= max_cost
    )
    used_r: set[int] = set()
    used_c: set[int] = set()
    out = []
    for _, r, k in cand:
        if r not in used_r and k not in used_c:
            used_r.add(r)
            used_c.add(k)
            out.append([r, k])
    return sorted(out)


def test_greedy_golden_and_ties() -> None:
    # cheapest pair (0, 0) = 0.1 first; then row 1 can only take column 1 (0.9 > max 0.5)
    assert greedy([[0.1, 0.2], [0.15, 0.9]], max_cost=0.5).pairs.tolist() == [[0, 0]]
    # not optimal: Hungarian finds 0.2 + 0.15 = 0.35 < 0.1 + 0.9
    assert hungarian([[0.1, 0.2], [0.15, 0.9]]).pairs.tolist() == [[0, 1], [1, 0]]
    # ties are broken by (cost, row, col)
    assert greedy(np.zeros((2, 2))).pairs.tolist() == [[0, 0], [1, 1]]
    assert greedy([[1.0, 0.5], [0.5, 1.0]]).pairs.tolist() == [[0, 1], [1, 0]]
    assert greedy([[0.5, 0.5, 0.5]]).pairs.tolist() == [[0, 0]]
    assert greedy([[np.inf, 0.3]]).pairs.tolist() == [[0, 1]]


def test_greedy_against_loop_reference() -> None:
    rng = np.random.default_rng(7)
    for trial in range(80):
        n, m = (int(v) for v in rng.integers(1, 9, size=2))
        c = _random_cost(rng, n, m, p_inf=0.2, integer=trial % 2 == 0)
        max_cost = float(rng.choice([0.5, 2.0, np.inf]))
        assert greedy(c, max_cost=max_cost).pairs.tolist() == _greedy_reference(c, max_cost)


def test_greedy_equals_hungarian_for_mutual_best() -> None:
    rng = np.random.default_rng(8)
    for _ in range(20):
        c = rng.uniform(0.5, 1.0, size=(5, 7))
        c[np.arange(5), rng.permutation(7)[:5]] = rng.uniform(0.0, 0.4, size=5)
        assert greedy(c).pairs.tolist() == hungarian(c, solver="numpy").pairs.tolist()


def test_greedy_ordered() -> None:
    cost = np.array([[0.2, 0.1]])  # one track, two detections
    assert greedy_ordered(cost, [0, 1]).pairs.tolist() == [[0, 0]]
    assert greedy_ordered(cost, [1, 0]).pairs.tolist() == [[0, 1]]
    # each detection takes its cheapest free track; ties go to the lower track index
    c = np.array([[0.3, 0.1], [0.3, 0.2]])
    assert greedy_ordered(c, [0, 1]).pairs.tolist() == [[0, 0], [1, 1]]
    assert greedy_ordered(c, [1, 0]).pairs.tolist() == [[0, 1], [1, 0]]
    # max_cost and +inf forbid; a detection with no allowed free track stays unmatched
    c = np.array([[0.2, np.inf], [0.9, 0.95]])
    res = greedy_ordered(c, [0, 1], max_cost=0.5)
    assert res.pairs.tolist() == [[0, 0]] and res.unmatched_cols.tolist() == [1]
    # the visiting order matters where greedy and Hungarian differ
    c = np.array([[0.1, 0.2], [0.15, 0.9]])
    assert greedy_ordered(c, [1, 0]).pairs.tolist() == [[0, 1], [1, 0]]
    assert greedy_ordered(c, np.array([0, 1], dtype=np.int32)).pairs.tolist() == [[0, 0], [1, 1]]


@pytest.mark.parametrize(
    "order", [[0, 0, 1], [0, 1], [0, 1, 3], [0.0, 1.0, 2.0], [[0, 1, 2]], [True, False, True]]
)
def test_greedy_ordered_rejects_non_permutations(order: object) -> None:
    with pytest.raises(UtrackError, match=r"col_order must be a permutation of range\(3\)"):
        greedy_ordered(np.zeros((2, 3)), order)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- errors
@pytest.mark.parametrize(
    ("cost", "pattern"),
    [
        ([[0.1, np.nan]], r"cost contains NaN at \(0, 1\); use \+inf to forbid a pair"),
        ([[0.1, -np.inf]], r"cost contains -inf; costs must be finite or \+inf"),
        ([0.1, 0.2], r"cost must be a 2-D \(tracks, detections\) array, got shape \(2,\)"),
    ],
)
def test_cost_errors(cost: object, pattern: str) -> None:
    for fn in (hungarian, greedy):
        with pytest.raises(UtrackError, match=pattern):
            fn(cost)
    with pytest.raises(UtrackError, match=pattern):
        greedy_ordered(cost, [0, 1])  # type: ignore[arg-type]


def test_option_errors() -> None:
    c = np.zeros((2, 2))
    with pytest.raises(UtrackError, match=r"gating='augment' needs a finite max_cost \(got inf\)"):
        hungarian(c, gating="augment")
    with pytest.raises(UtrackError, match="gating='augment' needs a finite max_cost"):
        hungarian(np.zeros((0, 3)), gating="augment")  # checked on empty input too
    with pytest.raises(UtrackError, match="gating must be 'filter' or 'augment', got 'lapjv'"):
        hungarian(c, gating="lapjv")  # type: ignore[arg-type]
    with pytest.raises(
        UtrackError, match="solver must be 'auto', 'lap', 'scipy' or 'numpy', got 'jv'"
    ):
        hungarian(c, solver="jv")  # type: ignore[arg-type]
    for fn in (hungarian, greedy):
        with pytest.raises(UtrackError, match="max_cost must not be NaN"):
            fn(c, max_cost=float("nan"))
    with pytest.raises(UtrackError, match="max_cost must not be NaN"):
        greedy_ordered(c, [0, 1], max_cost=float("nan"))
    with pytest.raises(UtrackError, match="max_cost must be a number, got 'a'"):
        hungarian(c, max_cost="a")  # type: ignore[arg-type]
    with pytest.raises(UtrackError, match="too large to combine with \\+inf entries"):
        hungarian([[1e308, np.inf], [1.0, 1.0]])
