"""The trackers' fast kernels against the public functions they stand in for.

Every trusted twin in ``trackers._np_geom`` / ``utrack_core.kalman`` and ``matching``, and
the numba twins of the uncertainty kernels and GIoU (the ``numba`` runs), must give the
result of its public counterpart (which validates its inputs on every call), so
a change in one is caught here rather than by a drifting tracker.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from utrack_core import Detections, kalman, matching
from utrack_core.boxes import _iou_trusted, box_giou, box_iou
from utrack_core.config import UncertaintyConfig
from utrack_core.ellipse import ellipse_filter, gaussian_entropy, relax_boxes
from utrack_core.kalman import (
    Gaussian,
    SORTMotionModel,
    XYAHMotionModel,
    detection_measurement_noise,
    update,
)
from utrack_core.matching import greedy_edges, greedy_ordered, hungarian
from utrack_core.trackers import _np_geom
from utrack_core.trackers._backend import kernels
from utrack_core.trackers._relative import UncertaintyReference, relative_uncertainty


def _boxes(rng, n, scale=100.0):
    xy = rng.uniform(0, 10 * scale, size=(n, 2))
    return np.column_stack([xy, xy + rng.uniform(0.2 * scale, scale, size=(n, 2))])


def _covs(rng, n, kind):
    if kind == "zero":
        return np.zeros((n, 4, 4))
    if kind == "diag":
        c = np.zeros((n, 4, 4))
        c[:, range(4), range(4)] = rng.uniform(0.5, 200.0, size=(n, 4))
        return c
    a = rng.normal(size=(n, 4, 4)) * 4.0
    return a @ a.transpose(0, 2, 1)


@pytest.mark.parametrize("kind", ["zero", "diag", "full"])
@pytest.mark.parametrize("rule", ["paper", "released", "axis_aligned"])
def test_ellipse_masks_equal_ellipse_filter(kind, rule, kernel_backend):
    K = kernels(kernel_backend)  # each back-end's twin against the public reference
    rng = np.random.default_rng(1)
    boxes = _boxes(rng, 200, scale=20.0)
    dets = Detections(boxes=boxes, scores=np.full(200, 0.9), covariances=_covs(rng, 200, kind))
    unc = UncertaintyConfig(ellipse_filter=True, tau1=0.6, tau2=0.3, ellipse_rule=rule)
    k1, k2 = K.ellipse_masks(dets, unc)
    for got, tau in ((k1, 0.6), (k2, 0.3)):
        want = ellipse_filter(dets.boxes, dets.covariances, tau, rule=rule)
        np.testing.assert_array_equal(got, want)
    assert K.ellipse_masks(dets, UncertaintyConfig()) == (None, None)


@pytest.mark.parametrize("kind", ["zero", "diag", "full"])
def test_relaxed_and_entropy_equal_the_public_functions(kind, kernel_backend):
    K = kernels(kernel_backend)
    rng = np.random.default_rng(2)
    boxes, covs = _boxes(rng, 50), _covs(rng, 50, kind)
    want = relax_boxes(boxes, covs, prob=0.9)
    np.testing.assert_array_equal(K.relaxed(boxes, covs, 0.9), want)
    np.testing.assert_array_equal(K.relaxed(boxes, None, 0.9), boxes)
    # the entropies are NumPy on every back-end (no numba twin: it bought nothing)
    np.testing.assert_array_equal(_np_geom.entropy(covs, 50), gaussian_entropy(covs))
    np.testing.assert_array_equal(_np_geom.entropy(None, 3), np.zeros(3))


@pytest.mark.parametrize("kind", ["zero", "diag", "full"])
def test_rel_uncertainty_equals_relative_uncertainty_and_the_reference(kind, kernel_backend):
    K = kernels(kernel_backend)
    rng = np.random.default_rng(4)
    boxes, covs = _boxes(rng, 60), _covs(rng, 60, kind)
    boxes[::7, 2] = boxes[::7, 0]  # zero width: not valid, u = 0 there
    valid = boxes[:, 2] > boxes[:, 0]
    mask = rng.random(60) < 0.6
    u, entering = K.rel_uncertainty(boxes, covs, valid, mask)
    want = np.zeros(60)
    want[valid] = relative_uncertainty(boxes[valid], covs[valid])
    np.testing.assert_array_equal(u, want)  # bit for bit, both back-ends
    ref = want[mask]
    np.testing.assert_array_equal(entering, ref[np.isfinite(ref) & (ref > 0)])
    # ratios_given with these values is ratios() with the mask, state included
    a, b = UncertaintyReference(), UncertaintyReference()
    for _ in range(3):
        np.testing.assert_array_equal(a.ratios(want, mask), b.ratios_given(u, entering))


@pytest.mark.parametrize(("fmt", "mode", "kind"), list(itertools.product(
    ["cxcyah", "cxcysr"], ["jacobian", "released"], ["zero", "diag", "full"])))
def test_det_noise_equals_detection_measurement_noise(fmt, mode, kind, kernel_backend):
    K = kernels(kernel_backend)
    rng = np.random.default_rng(3)
    boxes, covs = _boxes(rng, 40), _covs(rng, 40, kind)
    want = detection_measurement_noise(boxes, covs, fmt=fmt, mode=mode)
    np.testing.assert_allclose(K.det_noise(boxes, covs, fmt, mode), want, rtol=1e-12, atol=0)


@pytest.mark.parametrize("offset", [0.0, 1.0])
def test_iou_dense_and_pairs_equal_box_iou(offset):
    rng = np.random.default_rng(4)
    a, b = _boxes(rng, 120), _boxes(rng, 150)
    b[:3] = a[:3]  # identical boxes
    b[3, 2] = b[3, 0]  # zero width
    want = box_iou(a, b, pixel_offset=offset)
    np.testing.assert_array_equal(_iou_trusted(a, b, offset), want)
    p = matching._iou_pairs(a, b, offset)
    got = np.zeros_like(want)
    got[p.rows, p.cols] = p.iou
    np.testing.assert_array_equal(got, want)
    assert (p.iou > 0).all() or offset == 0.0
    assert len(set(zip(p.rows.tolist(), p.cols.tolist(), strict=True))) == len(p.rows)
    assert matching._iou_pairs(a[:0], b, offset).rows.shape == (0,)


def test_giou_kernels_equal_box_giou(kernel_backend):
    K = kernels(kernel_backend)
    rng = np.random.default_rng(5)
    a, b = _boxes(rng, 30), _boxes(rng, 40)
    want = box_giou(a, b)
    np.testing.assert_array_equal(K.giou_dense(a, b), want)
    r, c = np.nonzero(np.ones_like(want, dtype=bool))
    np.testing.assert_array_equal(_np_geom.giou_pairs(a[r], b[c]), want[r, c])


def _prior(rng, k, d):
    a = rng.normal(size=(k, d, d))
    mean = rng.normal(size=(k, d)) * 10.0
    mean[:, 3] = np.abs(mean[:, 3]) + 50.0
    return mean, a @ a.transpose(0, 2, 1) + np.eye(d)


def test_predict_cv_equals_the_motion_models():
    rng = np.random.default_rng(6)
    xyah, sort = XYAHMotionModel(), SORTMotionModel()
    mean, cov = _prior(rng, 30, 8)
    want = xyah.predict(Gaussian(mean, cov))
    q = kalman.q_diag_xyah(mean, xyah.std_weight_position, xyah.std_weight_velocity,
                            xyah.aspect_std, xyah.aspect_velocity_std)
    kalman.predict_cv(mean, cov, 4, q)
    np.testing.assert_allclose(mean, want.mean, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(cov, want.cov, rtol=1e-13, atol=1e-12)
    mean, cov = _prior(rng, 30, 7)
    want = sort.predict(Gaussian(mean, cov))
    kalman.predict_cv(mean, cov, 3, np.asarray(sort.process_noise_diag))
    np.testing.assert_allclose(mean, want.mean, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(cov, want.cov, rtol=1e-13, atol=1e-12)


@pytest.mark.parametrize("d", [7, 8])
@pytest.mark.parametrize("diagonal", [False, True])
def test_update_h_equals_the_kalman_update(d, diagonal):
    rng = np.random.default_rng(7)
    mean, cov = _prior(rng, 25, d)
    R = _covs(rng, 25, "full") + np.eye(4)
    if diagonal:  # the baselines: block-diagonal P, diagonal R (the division path)
        cov = np.zeros((25, d, d))
        cov[:, range(d), range(d)] = rng.uniform(1, 5, size=(25, d))
        R = np.zeros((25, 4, 4))
        R[:, range(4), range(4)] = rng.uniform(1, 5, size=(25, 4))
    z = rng.normal(size=(25, 4)) * 10.0
    want = update(Gaussian(mean, cov), z, R, np.eye(4, d))
    got_mean, got_cov = kalman.update_h(mean, cov, z, R)
    np.testing.assert_allclose(got_mean, want.mean, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(got_cov, want.cov, rtol=1e-10, atol=1e-10)
    np.testing.assert_array_equal(got_cov, got_cov.transpose(0, 2, 1))


@pytest.mark.parametrize("mode", ["jacobian", "released"])
@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_update_xyah_dets_equals_the_kalman_update(mode, scale, kernel_backend):
    """ByteTrack's update from detections: z and R of the detections, then the update."""
    K = kernels(kernel_backend)
    rng = np.random.default_rng(8)
    mean, cov = _prior(rng, 30, 8)
    boxes, covs = _boxes(rng, 40), _covs(rng, 40, "full")
    rows = rng.permutation(30)[:20].astype(np.int64)
    det_idx = rng.permutation(40)[:20].astype(np.int64)
    b = boxes[det_idx]
    wh = b[:, 2:] - b[:, :2]
    z = np.column_stack([b[:, :2] + wh / 2, wh[:, 0] / wh[:, 1], wh[:, 1]])  # [cx, cy, a, h]
    R = detection_measurement_noise(b, covs[det_idx], fmt="cxcyah", mode=mode) * scale
    want = update(Gaussian(mean[rows], cov[rows]), z, R, np.eye(4, 8))
    got_m, got_c, obs = mean.copy(), cov.copy(), np.zeros((30, 4, 4))
    K.update_xyah_dets(got_m, got_c, rows, boxes, covs, det_idx, mode, scale, obs)
    np.testing.assert_allclose(got_m[rows], want.mean, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(got_c[rows], want.cov, rtol=1e-10, atol=1e-9)
    np.testing.assert_array_equal(obs[rows], covs[det_idx])  # the last observation
    other = np.setdiff1d(np.arange(30), rows)
    np.testing.assert_array_equal(got_m[other], mean[other])
    np.testing.assert_array_equal(got_c[other], cov[other])
    np.testing.assert_array_equal(obs[other], 0.0)


def _sparse_cost(rng, t, d, density):
    cost = np.where(rng.random((t, d)) < density, rng.uniform(0, 1, (t, d)).round(3), np.inf)
    return cost


@pytest.mark.parametrize("solver", ["numpy", "scipy", "lap", "lapx"])
@pytest.mark.parametrize(("t", "d", "density"), [(40, 50, 0.04), (60, 30, 0.1), (7, 9, 0.5)])
def test_assign_augment_equals_hungarian(solver, t, d, density):
    if solver in ("scipy", "lap"):
        pytest.importorskip(solver)
    if solver == "lapx" and not hasattr(pytest.importorskip("lap"), "lapjvr"):
        pytest.skip("lapx is not installed")
    rng = np.random.default_rng(8)
    for _ in range(20):
        cost = _sparse_cost(rng, t, d, density)
        ref = hungarian(cost, max_cost=0.8, gating="augment", solver="numpy").pairs
        ref_total = cost[ref[:, 0], ref[:, 1]].sum() + 0.4 * (t + d - 2 * len(ref))
        for pairs in (
            matching._solve_augment(cost, 0.8, solver),
            matching._assign_augment(*np.nonzero(cost < 0.8), cost[cost < 0.8], t, d, 0.8, solver),
        ):
            assert (np.diff(pairs[:, 0]) > 0).all()
            assert len(np.unique(pairs[:, 1])) == len(pairs)
            total = cost[pairs[:, 0], pairs[:, 1]].sum() + 0.4 * (t + d - 2 * len(pairs))
            assert total == pytest.approx(ref_total, abs=1e-9)


@pytest.mark.parametrize("solver", ["numpy", "scipy"])
def test_assign_augment_is_optimal_on_small_problems_with_ties(solver):
    # Stars + dense residual against the whole dense problem, on the shapes a frame's
    # rounds have (a few small components) and with costs rounded to 1-3 decimals (ties).
    pytest.importorskip("scipy")
    rng = np.random.default_rng(12)
    for _ in range(500):
        t, d = rng.integers(1, 14, size=2)
        cost = np.where(
            rng.random((t, d)) < rng.uniform(0.05, 0.8),
            rng.uniform(0, 1, (t, d)).round(int(rng.integers(1, 4))), np.inf,
        )
        r, c = np.nonzero(cost < 0.8)
        ref = matching._dense_augment(cost, 0.8, "scipy")
        got = matching._assign_augment(r, c, cost[r, c], t, d, 0.8, solver)
        assert (np.diff(got[:, 0]) > 0).all() and len(np.unique(got[:, 1])) == len(got)
        assert (cost[got[:, 0], got[:, 1]] < 0.8).all()
        # Unmatched rows and columns cost 0.4 each; every pair matched removes two.
        assert cost[got[:, 0], got[:, 1]].sum() - 0.8 * len(got) == pytest.approx(
            cost[ref[:, 0], ref[:, 1]].sum() - 0.8 * len(ref), abs=1e-9
        )


def test_numpy_augment_matches_isolated_pairs_and_solves_the_rest():
    inf = np.inf
    cost = np.array([
        [0.3, 0.2, inf, inf, inf],  # row 0: a star with columns 0 and 1 (neither shared)
        [inf, inf, 0.1, inf, inf],  # row 1 - col 2: an isolated edge
        [inf, inf, inf, 0.5, 0.1],  # rows 2, 3 x cols 3, 4: one component (2-4, 3-3)
        [inf, inf, inf, 0.1, 0.7],
        [inf, inf, inf, inf, inf],  # row 4: nothing allowed
    ])
    r, c = np.nonzero(cost < 0.8)  # stars + dense residual (solve_augment certifies this one)
    assert matching._assign_augment(r, c, cost[r, c], 5, 5, 0.8, "numpy").tolist() == [
        [0, 1], [1, 2], [2, 4], [3, 3]
    ]
    assert matching._solve_augment(cost, 0.8, "numpy").tolist() == [[0, 1], [1, 2], [2, 4], [3, 3]]
    assert matching._solve_augment(np.full((3, 2), inf), 0.8, "numpy").shape == (0, 2)


def _augment_total(cost, pairs, max_cost=0.8):
    t, d = cost.shape
    return cost[pairs[:, 0], pairs[:, 1]].sum() + max_cost / 2 * (t + d - 2 * len(pairs))


def test_own_best_is_the_optimum_when_it_certifies():
    # Tracking-like problems (sparse, a few small components) with continuous costs: when
    # every row's (or every column's) cheapest allowed partner is its own, those pairs are
    # the optimum; otherwise _own_best declines. Both sides are exercised.
    rng = np.random.default_rng(21)
    sides = {"rows": 0, "cols": 0, "none": 0}
    for _ in range(600):
        t, d = rng.integers(1, 16, size=2)
        cost = _sparse_cost(rng, t, d, rng.uniform(0.03, 0.4))
        cost = np.where(np.isinf(cost), cost, cost + rng.uniform(0, 1e-3, cost.shape))
        got = matching._own_best(cost, 0.8)
        ref = hungarian(cost, max_cost=0.8, gating="augment", solver="numpy").pairs
        allowed = np.where(cost < 0.8, cost, np.inf)
        r_ok = len(np.unique(allowed.argmin(1)[np.isfinite(allowed.min(1))])) == int(
            np.isfinite(allowed.min(1)).sum())
        c_ok = len(np.unique(allowed.argmin(0)[np.isfinite(allowed.min(0))])) == int(
            np.isfinite(allowed.min(0)).sum())
        if not (r_ok or c_ok):
            assert got is None
            sides["none"] += 1
            continue
        sides["rows" if (r_ok and t <= d) or not c_ok else "cols"] += 1
        assert got is not None
        assert (np.diff(got[:, 0]) > 0).all() and len(np.unique(got[:, 1])) == len(got)
        assert (cost[got[:, 0], got[:, 1]] < 0.8).all()
        assert _augment_total(cost, got) == pytest.approx(_augment_total(cost, ref), abs=1e-12)
        assert np.array_equal(matching._solve_augment(cost, 0.8, "numpy"), got)
    assert min(sides.values()) > 30, sides


def test_own_best_column_side_and_refusals():
    inf = np.inf
    # Rows 0 and 1 both prefer column 0, but each column's cheapest row is its own (the
    # side tried first with more rows than columns): column 0 -> row 1, column 1 -> row 0.
    cost = np.array([[0.2, 0.3], [0.1, inf], [0.5, inf]])
    assert matching._own_best(cost, 0.8).tolist() == [[0, 1], [1, 0]]
    # Transposed, the row side certifies it first.
    assert matching._own_best(cost.T.copy(), 0.8).tolist() == [[0, 1], [1, 0]]
    # Neither side: two rows share their cheapest column and so do two columns.
    conflict = np.array([[0.1, 0.2], [0.15, 0.3]])
    assert matching._own_best(conflict, 0.8) is None
    assert matching._solve_augment(conflict, 0.8, "numpy").tolist() == [[0, 1], [1, 0]]
    # A NaN is forbidden as the gate has it (NaN < max_cost is False), but min/argmin would
    # land on it: decline, and the edge-list route keeps the allowed pair of that row.
    nan_cost = np.array([[np.nan, 0.1], [0.2, inf]])
    assert matching._own_best(nan_cost, 0.8) is None
    assert matching._solve_augment(nan_cost, 0.8, "numpy").tolist() == [[0, 1], [1, 0]]
    nan_col = np.array([[np.nan], [0.1]])  # the column side (tried first here) as well
    assert matching._own_best(nan_col, 0.8) is None
    assert matching._solve_augment(nan_col, 0.8, "numpy").tolist() == [[1, 0]]
    # Ties go to the lowest index unless strict, which declines on them.
    tie = np.array([[0.3, 0.3], [inf, inf]])
    assert matching._own_best(tie, 0.8).tolist() == [[0, 0]]
    assert matching._own_best(tie, 0.8, strict=True) is None


def test_own_best_leaves_the_scipy_answer_unchanged():
    # SciPy is only spared when the optimum is unique in what it would be handed, so its
    # pairs are the same as solving every problem whole, ties and rounding included:
    # costs rounded to 1-3 decimals (exact ties), and costs one ulp apart, which tie once
    # max_cost is subtracted.
    pytest.importorskip("scipy")
    rng = np.random.default_rng(22)
    spared = 0
    for i in range(800):
        t, d = rng.integers(1, 14, size=2)
        cost = _sparse_cost(rng, t, d, rng.uniform(0.05, 0.5))
        if i % 2:
            cost = np.where(np.isinf(cost), cost, cost.round(int(rng.integers(1, 4))))
        else:
            near = np.nextafter(cost, 2.0)
            cost = np.where(np.isinf(cost) | (rng.random(cost.shape) < 0.5), cost, near)
        assert np.array_equal(
            matching._solve_augment(cost, 0.8, "scipy"), matching._dense_augment(cost, 0.8, "scipy")
        )
        spared += matching._own_best(cost - 0.8, 0.0, strict=True) is not None
    assert spared > 200  # the check above is not vacuous
    # A tie only in the gains: the cheaper cost is column 1, SciPy (tied gains) takes
    # column 0, and so must solve_augment (a check on the costs alone would take 1).
    a = 0.1
    b = np.nextafter(a, 1.0)
    assert a != b and a - 0.8 == b - 0.8
    tied = np.array([[b, a]])
    assert matching._own_best(tied, 0.8, strict=True).tolist() == [[0, 1]]
    assert matching._own_best(tied - 0.8, 0.0, strict=True) is None
    want = matching._dense_augment(tied, 0.8, "scipy")
    assert np.array_equal(matching._solve_augment(tied, 0.8, "scipy"), want)


def test_lap_and_lapx_always_solve_whole(monkeypatch):
    # lapx is handed costs (not gains) and settles one-ulp near-ties its own way, and lap is
    # the reference trackers' solver: neither takes the shortcut.
    monkeypatch.setattr(matching, "_own_best", lambda *a, **k: pytest.fail("shortcut taken"))
    cost = np.array([[np.inf, np.inf, 0.32991573849274597], [np.inf, np.inf, 0.3299157384927459],
                     [np.inf, 0.3299157384927461, np.inf]])
    for solver in ("lap", "lapx"):
        try:
            matching._best_solver(solver)
        except ImportError:
            continue
        assert np.array_equal(
            matching._solve_augment(cost, 0.8, solver), matching._dense_augment(cost, 0.8, solver)
        )


@pytest.mark.parametrize("solver", ["numpy", "scipy"])  # edge-list solver / stars + dense
def test_assign_max_weight_equals_the_full_assignment(solver):
    if solver == "scipy":
        pytest.importorskip("scipy")
    rng = np.random.default_rng(9)
    for density in (0.08, 0.25):
        for _ in range(30):
            w = np.where(rng.random((30, 25)) < density, rng.uniform(0.01, 1, (30, 25)), 0.0)
            ref = hungarian(-w, solver="numpy").pairs
            ref = ref[w[ref[:, 0], ref[:, 1]] > 0]
            r, c = np.nonzero(w > 0)
            got = matching._assign_max_weight(r, c, w[r, c], 30, 25, solver)
            assert w[got[:, 0], got[:, 1]].sum() == pytest.approx(w[ref[:, 0], ref[:, 1]].sum())
            assert (w[got[:, 0], got[:, 1]] > 0).all()
            assert (np.diff(got[:, 0]) > 0).all() and len(np.unique(got[:, 1])) == len(got)
        assert matching._solve_full(-w[:0], "numpy").shape == (0, 2)


def _greedy_by_column(cost, order):
    """The definition, column by column: each takes its cheapest free row (ties: lowest)."""
    free = np.ones(cost.shape[0], dtype=bool)
    pairs = []
    for k in order:
        col = np.where(free, cost[:, k], np.inf)
        r = int(np.argmin(col))
        if np.isfinite(col[r]):
            free[r] = False
            pairs.append((r, k))
    pairs.sort()
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


@pytest.mark.parametrize("density", [0.03, 0.2, 0.6])  # no shared row / mixed / most contested
def test_greedy_edges_and_greedy_ordered_equal_the_definition(density):
    rng = np.random.default_rng(10)
    for _ in range(50):
        cost = np.where(rng.random((12, 15)) < density, rng.integers(0, 4, (12, 15)) / 4, np.inf)
        order = rng.permutation(15)
        want = _greedy_by_column(cost, order.tolist())
        np.testing.assert_array_equal(greedy_ordered(cost, order).pairs, want)
        r, c = np.nonzero(np.isfinite(cost))
        rank = np.empty(15)
        rank[order] = np.arange(15)
        got = greedy_edges(r, c, cost[r, c], 12, 15, rank.__getitem__)
        np.testing.assert_array_equal(got, want)


def test_best_solver_resolves_auto_and_checks_named_solvers(monkeypatch):
    assert matching._best_solver("auto") in ("lapx", "scipy", "lap", "numpy")
    assert matching._best_solver("numpy") == "numpy"
    monkeypatch.setattr(matching, "_installed", lambda: pytest.fail("imports to check"))
    assert matching._best_solver("numpy") == "numpy"  # without importing SciPy or lap
    monkeypatch.setattr(matching, "_installed", lambda: (False, False, False))
    assert matching._best_solver("auto") == "numpy"
    for name in ("lap", "scipy", "lapx"):
        with pytest.raises(ImportError, match=f"needs the optional package '{name}'"):
            matching._best_solver(name)


@pytest.mark.parametrize("k", [5, 300])
def test_solve_spd4_equals_linalg_solve(k):
    rng = np.random.default_rng(11)
    a = rng.normal(size=(k, 4, 4))
    S = a @ a.transpose(0, 2, 1) + 0.1 * np.eye(4)
    B = rng.normal(size=(k, 4, 7))
    np.testing.assert_allclose(kalman._solve_spd4(S, B), np.linalg.solve(S, B), rtol=1e-9,
                               atol=1e-9)
    S[0] = -np.eye(4)  # not positive definite: LU solves it all the same
    np.testing.assert_allclose(kalman._solve_spd4(S, B), np.linalg.solve(S, B), rtol=1e-9,
                               atol=1e-9)
