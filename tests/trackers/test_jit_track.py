"""The numba box/state kernels of the trackers (``_jit_track``) against their NumPy twins.

The twins are the ``"numpy"`` kernel set of :mod:`utrack_core.trackers._backend` (the
helpers of ``bytetrack`` and ``ocsort``), and the trackers' own ``_output`` /
``_previous_obs`` / ``_first_round_cost``. Inputs are tracker states after 30 frames of
jittered detections, read as the store's strided field views and as contiguous copies,
plus edge cases. Elementwise kernels keep the twin's order of operations and must be bit
identical; the covariance products (BLAS in the twin) and ``arccos`` agree to 1e-12.
"""

from __future__ import annotations

import numpy as np
import pytest

numba = pytest.importorskip("numba", reason="numba (optional accelerator) is not installed")

from utrack_core import Detections  # noqa: E402
from utrack_core.config import ByteTrackConfig, OCSORTConfig  # noqa: E402
from utrack_core.trackers import _np_track, ocsort  # noqa: E402
from utrack_core.trackers._backend import kernels  # noqa: E402
from utrack_core.trackers._numba import _jit_track as jt  # noqa: E402
from utrack_core.trackers._store import TrackStore  # noqa: E402
from utrack_core.trackers.bytetrack import ByteTrack  # noqa: E402
from utrack_core.trackers.ocsort import OCSORT  # noqa: E402

REF = kernels("numpy")
N_FRAMES = 30
#: tests/trackers/conftest.py: run once (this module picks the backends itself).
SINGLE_BACKEND = True


# --------------------------------------------------------------------------- helpers
def _same(got, want, *, exact):
    """Same shape and dtype, equal to 1e-12 with NaN at the same places; bitwise if `exact`."""
    assert got.shape == want.shape
    assert got.dtype == want.dtype == np.float64
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    if exact:
        np.testing.assert_array_equal(got, want)


def _frames(seed, n_obj=40, n_frames=N_FRAMES + 1):
    """Jittered boxes of moving objects with misses and false positives, one list per frame."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, 1500.0, (n_obj, 2))
    wh = rng.uniform(20.0, 150.0, (n_obj, 2))
    vel = rng.normal(0.0, 4.0, (n_obj, 2))
    frames = []
    for f in range(n_frames):
        keep = rng.random(n_obj) > 0.15
        c = xy[keep] + vel[keep] * f
        boxes = np.column_stack([c, c + wh[keep]]) + rng.normal(0.0, 2.0, (int(keep.sum()), 4))
        fp = rng.uniform(0.0, 1500.0, (5, 2))
        boxes = np.vstack([boxes, np.column_stack([fp, fp + rng.uniform(20.0, 80.0, (5, 2))])])
        scores = rng.uniform(0.3, 1.0, len(boxes))
        frames.append(Detections(boxes=boxes, scores=scores))
    return frames


def _run(tracker, seed):
    frames = _frames(seed)
    for dets in frames[:-1]:
        tracker.update(dets)
    return tracker, frames[-1]


@pytest.fixture(scope="module", params=[1, 3], ids=["delta_t=1", "delta_t=3"])
def oc(request):
    """An OCSORT after 30 frames and the next frame's detections."""
    return _run(OCSORT(OCSORTConfig(delta_t=request.param, backend="numpy")), seed=10)


@pytest.fixture(scope="module")
def bt():
    """A ByteTrack after 30 frames and the next frame's detections."""
    return _run(ByteTrack(ByteTrackConfig(backend="numpy")), seed=11)


def _layouts(arr):
    """The array as given (often a strided store view), C-contiguous and Fortran-ordered."""
    return [arr, np.ascontiguousarray(arr), np.asfortranarray(arr)]


def _rows_cases(n, rng):
    yield np.arange(n, dtype=np.int64)
    yield rng.permutation(n)[: max(n // 2, 1)].astype(np.int64)
    yield np.array([n - 1, 0, n - 1, n // 2], dtype=np.int64)  # repeats, any order
    yield np.arange(n, dtype=np.int64)[::-1]  # negative stride
    yield np.zeros(0, dtype=np.int64)


# --------------------------------------------------------------------------- the states
def test_states_are_realistic(oc, bt):
    tr, _ = oc
    s = tr._store
    assert len(s) > 40
    assert (s.hits <= 0).any() and (s.hits > 0).any()  # tracks born last frame
    assert (~s.has_velocity).any() and s.has_velocity.any()
    assert (s.last_obs.sum(axis=1) < 0).any()  # never observed
    assert not s.last_obs.flags.c_contiguous and not s.mean.flags.c_contiguous
    b, _ = bt
    assert len(b._store) > 40 and not b._store.mean.flags.c_contiguous


# --------------------------------------------------------------------------- conversions
def test_xyah_cov_to_xyxy(bt):
    tr = bt[0]
    s = tr._store
    rng = np.random.default_rng(6)
    for rows in _rows_cases(len(s), rng):
        for mean, cov in [(s.mean, s.cov), (np.ascontiguousarray(s.mean), s.cov[:, :4, :4])]:
            got = jt.xyah_cov_to_xyxy(mean, cov, rows)
            _same(got, REF.xyah_cov_to_xyxy(s.mean, s.cov, rows), exact=False)
            np.testing.assert_array_equal(got, got.swapaxes(1, 2))  # exactly symmetric
    # What the tracker reports (its tracked list, rows [0, n_tracked) of the store).
    tracked = np.arange(tr._n_tracked)
    out = tr._output(s, tracked, _np_track.mean_to_xyxy(s.mean))
    rows = np.flatnonzero(s.activated[: tr._n_tracked])
    assert len(rows)
    np.testing.assert_array_equal(out.ids, s.id[rows])
    _same(jt.xyah_cov_to_xyxy(s.mean, s.cov, rows), out.covariances, exact=False)


def test_sort_cov_to_xyxy(oc):
    tr = oc[0]
    s = tr._store
    rng = np.random.default_rng(7)
    for rows in _rows_cases(len(s), rng):
        for mean, cov in [(s.mean, s.cov), (np.asfortranarray(s.mean), s.cov[:, :4, :4])]:
            got = jt.sort_cov_to_xyxy(mean, cov, rows)
            _same(got, REF.sort_cov_to_xyxy(s.mean, s.cov, rows), exact=False)
            np.testing.assert_array_equal(got, got.swapaxes(1, 2))
    # What the tracker reports (reversed creation order).
    show = (s.time_since_update < 1) & (
        (s.hit_streak >= tr.config.min_hits) | (tr.frame_count <= tr.config.min_hits)
    )
    rows = np.flatnonzero(show)[::-1]
    assert len(rows)
    _same(jt.sort_cov_to_xyxy(s.mean, s.cov, rows), tr._output(s).covariances, exact=False)


def test_sort_cov_to_xyxy_clamps_s_and_r():
    rng = np.random.default_rng(8)
    mean = np.zeros((6, 7))
    mean[:, :2] = rng.uniform(0, 100, (6, 2))
    mean[:, 2:4] = [
        [-5.0, 0.5],
        [400.0, -1.0],
        [0.0, 0.0],
        [1e-13, 2.0],
        [400.0, 0.5],
        [np.nan, 0.5],
    ]
    a = rng.normal(size=(6, 7, 7))
    cov = a @ a.swapaxes(1, 2)
    rows = np.arange(6, dtype=np.int64)
    got = jt.sort_cov_to_xyxy(mean, cov, rows)
    _same(got, REF.sort_cov_to_xyxy(mean, cov, rows), exact=False)
    assert np.isfinite(got[:5]).all() and np.isnan(got[5]).all()


def test_covariances_of_an_empty_store():
    rows = np.zeros(0, dtype=np.int64)
    for fn, n in (("xyah_cov_to_xyxy", 8), ("sort_cov_to_xyxy", 7)):
        mean, cov = np.zeros((0, n)), np.zeros((0, n, n))
        got = getattr(jt, fn)(mean, cov, rows)
        assert got.shape == (0, 4, 4)
        _same(got, getattr(REF, fn)(mean, cov, rows), exact=True)


# --------------------------------------------------------------------------- OC-SORT rounds
def _fields(s):
    return s.last_obs, s.ring_obs, s.ring_age, s.age


def test_previous_obs(oc):
    tr = oc[0]
    s, dt = tr._store, tr.config.delta_t
    rng = np.random.default_rng(9)
    never = s.last_obs.sum(axis=1) < 0
    for rows in [None, *_rows_cases(len(s), rng)]:
        want = REF.previous_obs(*_fields(s), rows, dt)
        _same(jt.previous_obs(*_fields(s), rows, dt), want, exact=True)
        contiguous = [np.ascontiguousarray(f) for f in _fields(s)]
        _same(jt.previous_obs(*contiguous, rows, dt), want, exact=True)
    got = jt.previous_obs(*_fields(s), None, dt)
    assert (got[never] == -1.0).all()
    # Some tracks found an observation in the ring that is not their last one.
    assert dt == 1 or (got[~never] != s.last_obs[~never]).any()


@pytest.mark.parametrize("delta_t", [1, 3])
def test_previous_obs_empty_store(delta_t):
    s = TrackStore.empty_like(ocsort._spec(delta_t))
    for rows in [None, np.zeros(0, dtype=np.int64)]:
        got = jt.previous_obs(*_fields(s), rows, delta_t)
        assert got.shape == (0, 5)
        _same(got, REF.previous_obs(*_fields(s), rows, delta_t), exact=True)


def _first_round_inputs(tr, dets):
    s = tr._store
    prev_all = jt.previous_obs(*_fields(s), None, tr.config.delta_t)
    trk_boxes = _np_track.x_to_xyxy(s.mean)
    return s, prev_all, trk_boxes, dets.boxes, dets.scores


def _check_first_round(prev_all, s_fields, det_boxes, det_scores, trk_boxes, inertia):
    hits, has_vel, vel = s_fields
    got = jt.first_round_cost(
        prev_all, hits, has_vel, vel, det_boxes, det_scores, trk_boxes, inertia
    )
    want = REF.first_round_cost(
        prev_all, hits, has_vel, vel, det_boxes, det_scores, trk_boxes, inertia
    )
    assert len(got) == 2
    D, T = len(det_boxes), len(prev_all)
    assert got[0].shape == got[1].shape == (D, T)
    _same(got[0], want[0], exact=False)  # arccos: last-bit differences allowed
    _same(got[1], want[1], exact=True)  # IoU: same operations
    return got


def test_first_round_cost(oc):
    tr, dets = oc
    s, prev_all, trk_boxes, det_boxes, det_scores = _first_round_inputs(tr, dets)
    assert not np.isnan(trk_boxes).any()
    fields = (s.hits, s.has_velocity, s.velocity)
    cost, iou = _check_first_round(prev_all, fields, det_boxes, det_scores, trk_boxes, 0.2)
    assert (cost != 0).any() and (iou > 0.3).any()
    # Contiguous copies, another inertia, a subset of detections.
    c_fields = tuple(np.ascontiguousarray(f) for f in fields)
    _check_first_round(
        np.ascontiguousarray(prev_all),
        c_fields,
        np.asfortranarray(det_boxes),
        det_scores[::-1].copy(),
        trk_boxes,
        0.7,
    )
    _check_first_round(prev_all, fields, det_boxes[::3], det_scores[::3], trk_boxes, 0.2)


def test_first_round_cost_edge_cases(oc):
    tr, dets = oc
    s, prev_all, trk_boxes, det_boxes, det_scores = _first_round_inputs(tr, dets)
    fields = (s.hits, s.has_velocity, s.velocity)
    # D = 0, T = 0, both.
    _check_first_round(prev_all, fields, det_boxes[:0], det_scores[:0], trk_boxes, 0.2)
    empty = tuple(f[:0] for f in fields)
    _check_first_round(prev_all[:0], empty, det_boxes, det_scores, trk_boxes[:0], 0.2)
    _check_first_round(prev_all[:0], empty, det_boxes[:0], det_scores[:0], trk_boxes[:0], 0.2)
    # Degenerate boxes (zero union), a detection on a previous observation's centre
    # (zero displacement), velocities that are not unit (cos clipped), never-updated tracks.
    prev = np.array(
        [
            [0.0, 0.0, 10.0, 10.0, 0.9],
            [5.0, 5.0, 5.0, 5.0, 0.8],
            [-1.0, -1.0, -1.0, -1.0, -1.0],
            [20.0, 0.0, 40.0, 30.0, 0.7],
        ]
    )
    hits = np.array([3, 2, 0, 0], dtype=np.int64)
    has_vel = np.array([True, True, False, True])
    vel = np.array([[0.6, 0.8], [3.0, -4.0], [0.5, 0.5], [-1.0, 0.0]])
    trk = np.array(
        [
            [0.0, 0.0, 10.0, 10.0],
            [5.0, 5.0, 5.0, 5.0],
            [7.0, 7.0, 7.0, 7.0],
            [20.0, 0.0, 40.0, 30.0],
        ]
    )
    dbox = np.array(
        [
            [0.0, 0.0, 10.0, 10.0],
            [5.0, 5.0, 5.0, 5.0],
            [100.0, 50.0, 130.0, 90.0],
            [7.0, 7.0, 7.0, 7.0],
        ]
    )
    dscore = np.array([0.9, 0.5, 0.7, 0.6])
    cost, iou = _check_first_round(prev, (hits, has_vel, vel), dbox, dscore, trk, 0.2)
    assert iou[1, 1] == 0.0 and iou[3, 2] == 0.0  # union 0
    assert cost[0, 0] == 0.0  # zero displacement: cos = 0, angle = 0.5 * 0
    assert (cost[:, 2] == 0.0).all()  # never updated: weight 0


def test_wrappers_accept_int_like_scalars(oc):
    tr, dets = oc
    s = tr._store
    dt = tr.config.delta_t
    a = jt.previous_obs(*_fields(s), None, np.int64(dt))
    _same(a, jt.previous_obs(*_fields(s), None, dt), exact=True)
    _, prev_all, trk_boxes, det_boxes, det_scores = _first_round_inputs(tr, dets)
    args = (prev_all, s.hits, s.has_velocity, s.velocity, det_boxes, det_scores, trk_boxes)
    for g, w in zip(
        jt.first_round_cost(*args, np.float64(0.2)), jt.first_round_cost(*args, 0.2), strict=True
    ):
        _same(g, w, exact=True)
