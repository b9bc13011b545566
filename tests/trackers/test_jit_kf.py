"""The numba Kalman kernels (``_jit_kf``) against their NumPy twins (``utrack_core.kalman``).

Every kernel must give its twin's result to rounding, leave the rows it does not own
bit-identical, and accept the strided store views the trackers pass.
"""

from __future__ import annotations

import numpy as np
import pytest

numba = pytest.importorskip("numba", reason="numba (optional accelerator) is not installed")

from utrack_core import kalman  # noqa: E402
from utrack_core.kalman import SORTMotionModel, XYAHMotionModel  # noqa: E402
from utrack_core.trackers import _np_track  # noqa: E402
from utrack_core.trackers._numba import _jit_kf as jk  # noqa: E402

RTOL, ATOL = 1e-10, 1e-9
XYAH = XYAHMotionModel()
SORT = SORTMotionModel()
Q_ARGS = (XYAH.std_weight_position, XYAH.std_weight_velocity, XYAH.aspect_std,
          XYAH.aspect_velocity_std)
Q_SORT = np.asarray(SORT.process_noise_diag, dtype=np.float64)
R_SORT = np.asarray(SORT.measurement_noise_diag, dtype=np.float64)
SIZES = [0, 1, 50, 300]
#: tests/trackers/conftest.py: these tests call both kernel sets directly; run them once.
SINGLE_BACKEND = True


def _close(got, want, rtol=RTOL, atol=ATOL):
    np.testing.assert_allclose(got, want, rtol=rtol, atol=atol)


def _full_R(rng, k, scale):
    a = rng.normal(size=(k, 4, 4)) * scale
    return a @ a.transpose(0, 2, 1) + np.eye(4) * scale**2


def _diag_R(rng, k, scale):
    R = np.zeros((k, 4, 4))
    R[:, range(4), range(4)] = rng.uniform(0.5, 2.0, size=(k, 4)) * scale**2
    return R


def _xyah_z(rng, k):
    return np.column_stack([rng.uniform(0, 1900, k), rng.uniform(0, 1000, k),
                            rng.uniform(0.3, 0.9, k), rng.uniform(20, 300, k)])


def _sort_z(rng, k):
    w, h = rng.uniform(10, 200, k), rng.uniform(20, 300, k)
    return np.column_stack([rng.uniform(0, 1900, k), rng.uniform(0, 1000, k), w * h, w / h])


def _xyah_states(rng, k, full=True):
    """ByteTrack states: initiate (with a detection noise), then predict/update a few frames."""
    z = _xyah_z(rng, k)
    g = XYAH.initiate(z, _full_R(rng, k, 2.0) if full else None)
    mean, cov = g.mean.copy(), g.cov.copy()
    for _ in range(3):
        kalman.predict_xyah(mean, cov, *Q_ARGS, 1, None)
        z = z + rng.normal(size=z.shape) * [3.0, 3.0, 0.01, 2.0]
        R = _full_R(rng, k, 1.5) if full else _diag_R(rng, k, 1.5)
        mean, cov = kalman.update_h(mean, cov, z, R)
    return mean, cov


def _sort_states(rng, k, full=True):
    """OC-SORT states: initiate, then predict/update a few frames."""
    z = _sort_z(rng, k)
    g = SORT.initiate(z, _full_R(rng, k, 2.0) if full else None)
    mean, cov = g.mean.copy(), g.cov.copy()
    for _ in range(3):
        kalman.predict_sort(mean, cov, Q_SORT, 1)
        z = z + rng.normal(size=z.shape) * [3.0, 3.0, 50.0, 0.01]
        R = _full_R(rng, k, 1.5) if full else _diag_R(rng, k, 1.5)
        mean, cov = kalman.update_h(mean, cov, z, R)
    return mean, cov


def _states(rng, k, d, full=True):
    return _xyah_states(rng, k, full) if d == 8 else _sort_states(rng, k, full)


def _strided(mean, lead=3, trail=2):
    """`mean` as a column slice of a wider block (how the track store holds it)."""
    block = np.full((len(mean), lead + mean.shape[1] + trail), -7.0)
    block[:, lead:lead + mean.shape[1]] = mean
    return block, block[:, lead:lead + mean.shape[1]]


# --------------------------------------------------------------------------- predict
@pytest.mark.parametrize("k", SIZES)
@pytest.mark.parametrize("d", [7, 8])
@pytest.mark.parametrize("per_row", [False, True])
def test_predict_cv_equalskalman(k, d, per_row):
    rng = np.random.default_rng(10 + k + d)
    mean, cov = _states(rng, k, d)
    n_vel = 4 if d == 8 else 3
    q = rng.uniform(0.1, 3.0, size=(k, d)) if per_row else rng.uniform(0.1, 3.0, size=d)
    want_m, want_c = mean.copy(), cov.copy()
    kalman.predict_cv(want_m, want_c, n_vel, q)
    jk.predict_cv(mean, cov, n_vel, q)
    _close(mean, want_m, 1e-13, 1e-12)
    _close(cov, want_c, 1e-13, 1e-12)
    np.testing.assert_array_equal(cov, cov.transpose(0, 2, 1))


@pytest.mark.parametrize("k", SIZES)
@pytest.mark.parametrize("gap", [1, 3])
@pytest.mark.parametrize("mask_kind", ["none", "mixed", "few", "all", "nothing"])
def test_predict_xyah_equalskalman(k, gap, mask_kind):
    rng = np.random.default_rng(20 + k + gap)
    mean, cov = _xyah_states(rng, k)
    mask = {
        "none": None,
        "mixed": rng.random(k) < 0.6,
        "few": rng.random(k) < 0.2,
        "all": np.ones(k, dtype=bool),
        "nothing": np.zeros(k, dtype=bool),
    }[mask_kind]
    want_m, want_c = mean.copy(), cov.copy()
    kalman.predict_xyah(want_m, want_c, *Q_ARGS, gap, mask)
    block, got_m = _strided(mean)
    got_c = cov.copy()
    jk.predict_xyah(got_m, got_c, *Q_ARGS, gap, mask)
    _close(got_m, want_m, 1e-13, 1e-12)
    _close(got_c, want_c, 1e-13, 1e-12)
    # Rows outside the mask, and the block around the view, are untouched.
    skip = np.zeros(k, dtype=bool) if mask is None else ~mask
    np.testing.assert_array_equal(got_m[skip], mean[skip])
    np.testing.assert_array_equal(got_c[skip], cov[skip])
    np.testing.assert_array_equal(block[:, :3], -7.0)
    np.testing.assert_array_equal(block[:, -2:], -7.0)


def test_predict_xyah_equals_the_step_by_step_loop():
    """Per frame: q_diag_xyah of the current state, then predict_cv (n_vel = 4)."""
    rng = np.random.default_rng(21)
    mean, cov = _xyah_states(rng, 40)
    mask = rng.random(40) < 0.5
    idx = np.flatnonzero(mask)
    pm, pc = mean[idx], cov[idx]
    for _ in range(3):
        kalman.predict_cv(pm, pc, 4, kalman.q_diag_xyah(pm, *Q_ARGS))
    jk.predict_xyah(mean, cov, *Q_ARGS, 3, mask)
    _close(mean[idx], pm, 1e-13, 1e-12)
    _close(cov[idx], pc, 1e-13, 1e-12)


@pytest.mark.parametrize("k", SIZES)
@pytest.mark.parametrize("gap", [1, 3])
def test_predict_sort_equalskalman(k, gap):
    rng = np.random.default_rng(30 + k + gap)
    mean, cov = _sort_states(rng, k)
    # Some rows whose area velocity would make the area non-positive (the clamp), one on
    # the boundary (s + vs == 0) and some that only cross after a frame or two.
    n = k // 5
    mean[:n, 6] = -mean[:n, 2] * rng.uniform(1.0, 2.0, n)
    if k:
        mean[0, 6] = -mean[0, 2]
    mean[n:2 * n, 6] = -mean[n:2 * n, 2] * 0.45
    want_m, want_c = mean.copy(), cov.copy()
    kalman.predict_sort(want_m, want_c, Q_SORT, gap)
    block, got_m = _strided(mean)
    got_c = cov.copy()
    jk.predict_sort(got_m, got_c, Q_SORT, gap)
    _close(got_m, want_m, 1e-13, 1e-12)
    _close(got_c, want_c, 1e-13, 1e-12)
    np.testing.assert_array_equal(block[:, :3], -7.0)
    if k:
        assert (got_m[: max(n, 1), 6] == 0.0).all()


# --------------------------------------------------------------------------- update
@pytest.mark.parametrize("k", SIZES)
@pytest.mark.parametrize("d", [7, 8])
@pytest.mark.parametrize("r_kind", ["diag", "full", "diag_p"])
def test_update_h_equalskalman(k, d, r_kind):
    rng = np.random.default_rng(40 + k + d)
    mean, cov = _states(rng, k, d, full=r_kind == "full")
    if r_kind == "diag_p":  # block-diagonal P and diagonal R: the division path
        cov = np.zeros((k, d, d))
        cov[:, range(d), range(d)] = rng.uniform(1, 50, size=(k, d))
    R = _full_R(rng, k, 2.0) if r_kind == "full" else _diag_R(rng, k, 2.0)
    z = mean[:, :4] + rng.normal(size=(k, 4)) * [4.0, 4.0, 0.05, 3.0][: 4]
    before = (mean.copy(), cov.copy(), z.copy(), R.copy())
    want_m, want_c = kalman.update_h(mean, cov, z, R)
    got_m, got_c = jk.update_h(mean, cov, z, R)
    assert got_m.shape == (k, d) and got_c.shape == (k, d, d)
    _close(got_m, want_m)
    _close(got_c, want_c)
    np.testing.assert_array_equal(got_c, got_c.transpose(0, 2, 1))
    for a, b in zip((mean, cov, z, R), before, strict=True):  # inputs untouched
        np.testing.assert_array_equal(a, b)
    if r_kind == "diag_p":  # same divisions as the twin's diagonal path
        np.testing.assert_array_equal(got_m, want_m)


def test_update_h_strided_inputs():
    rng = np.random.default_rng(41)
    mean, cov = _sort_states(rng, 30)
    z = mean[:, :4] + rng.normal(size=(30, 4))
    R = _full_R(rng, 30, 1.0)
    _, view = _strided(mean)
    want = kalman.update_h(mean, cov, z, R)
    got = jk.update_h(view, cov, z[:, ::1], R)
    _close(got[0], want[0])
    _close(got[1], want[1])


@pytest.mark.parametrize("k", SIZES)
@pytest.mark.parametrize("d", [7, 8])
def test_update_rows_equals_update_h_on_the_rows(k, d):
    rng = np.random.default_rng(50 + k + d)
    t = k + 13
    mean, cov = _states(rng, t, d)
    rows = rng.permutation(t)[:k].astype(np.int64)
    z = mean[rows, :4] + rng.normal(size=(k, 4)) * 3.0
    R = _full_R(rng, k, 1.5)
    want_m, want_c = mean.copy(), cov.copy()
    kalman.update_rows(want_m, want_c, rows, z, R)
    block, got_m = _strided(mean)
    got_c = cov.copy()
    jk.update_rows(got_m, got_c, rows, z, R)
    _close(got_m, want_m)
    _close(got_c, want_c)
    other = np.setdiff1d(np.arange(t), rows)
    np.testing.assert_array_equal(got_m[other], mean[other])
    np.testing.assert_array_equal(got_c[other], cov[other])
    np.testing.assert_array_equal(block[:, :3], -7.0)
    # The same as update_h of the gathered rows.
    m2, c2 = jk.update_h(mean[rows], cov[rows], z, R)
    _close(got_m[rows], m2, 1e-14, 1e-12)
    _close(got_c[rows], c2, 1e-14, 1e-12)


@pytest.mark.parametrize("k", SIZES)
@pytest.mark.parametrize("mode", ["jacobian", "released"])
@pytest.mark.parametrize("scale", [1.0, 2.5])
def test_update_xyah_dets_is_the_composed_update(k, mode, scale):
    """One compiled call: the numba kernels composed as ByteTrack did, bit for bit."""
    from utrack_core.trackers._numba import _jit_geom

    rng = np.random.default_rng(60 + k)
    t, n_det = k + 13, k + 7
    mean, cov = _states(rng, t, 8)
    rows = rng.permutation(t)[:k].astype(np.int64)
    det_idx = rng.permutation(n_det)[:k].astype(np.int64)
    xy = rng.uniform(0, 1500, size=(n_det, 2))
    boxes = np.column_stack([xy, xy + rng.uniform(10, 200, size=(n_det, 2))])
    a = rng.normal(size=(n_det, 4, 4)) * 3.0
    covs = a @ a.transpose(0, 2, 1)
    boxes.flags.writeable = covs.flags.writeable = False  # as a Detections holds them
    R = _jit_geom.det_noise(boxes[det_idx], covs[det_idx], "cxcyah", mode)
    want_m, want_c = mean.copy(), cov.copy()
    jk.update_rows(want_m, want_c, rows, _np_track.det_xyah(boxes[det_idx]),
                   R if scale == 1.0 else R * scale)
    want_obs = np.full((t, 4, 4), -3.0)
    want_obs[rows] = covs[det_idx]
    block, got_m = _strided(mean)
    got_c, got_obs = cov.copy(), np.full((t, 4, 4), -3.0)
    jk.update_xyah_dets(got_m, got_c, rows, boxes, covs, det_idx, mode, scale, got_obs)
    np.testing.assert_array_equal(got_m, want_m)
    np.testing.assert_array_equal(got_c, want_c)
    np.testing.assert_array_equal(got_obs, want_obs)
    np.testing.assert_array_equal(block[:, :3], -7.0)
    # and the NumPy twin, to rounding
    np_m, np_c, np_obs = mean.copy(), cov.copy(), np.full((t, 4, 4), -3.0)
    _np_track.update_xyah_dets(np_m, np_c, rows, boxes, covs, det_idx, mode, scale, np_obs)
    _close(got_m, np_m)
    _close(got_c, np_c)
    np.testing.assert_array_equal(np_obs, want_obs)


def _generic_update(mean, cov, z, R):
    """The Kalman update written out with np.linalg.solve (LAPACK LU) for every block."""
    d = mean.shape[1]
    H = np.eye(4, d)
    S = cov[:, :4, :4] + R
    gain = np.linalg.solve(S, cov[:, :4, :]).transpose(0, 2, 1)
    new_mean = mean + (gain @ (z - mean[:, :4])[:, :, None])[:, :, 0]
    A = np.eye(d) - gain @ H
    new_cov = A @ cov @ A.transpose(0, 2, 1) + gain @ R @ gain.transpose(0, 2, 1)
    return new_mean, (new_cov + new_cov.transpose(0, 2, 1)) / 2


@pytest.mark.parametrize("k", [5, 200])
@pytest.mark.parametrize("d", [7, 8])
def test_update_h_indefinite_S_falls_back_to_lu(k, d):
    """Symmetric S that is not positive definite (well conditioned): LU, as LAPACK."""
    rng = np.random.default_rng(60 + k + d)
    mean, cov = _states(rng, k, d)
    # S = P[:4, :4] + R = Q diag(eig) Q^T with mixed signs (and one S = -I, one with a
    # negative leading entry, one whose third pivot goes negative).
    q, _ = np.linalg.qr(rng.normal(size=(k, 4, 4)))
    eig = rng.uniform(1.0, 5.0, size=(k, 4)) * rng.choice([-1.0, 1.0], size=(k, 4))
    eig[:, 0] = -np.abs(eig[:, 0])
    S = q @ (eig[:, :, None] * q.transpose(0, 2, 1))
    S[0] = -np.eye(4)
    S[1] = np.diag([-2.0, 1.0, 1.0, 1.0]) + 0.1 * (1 - np.eye(4))
    S[2] = np.array([[4.0, 1, 0, 0], [1, 3, 2, 0], [0, 2, 1, 0.5], [0, 0, 0.5, 2]])
    R = S - cov[:, :4, :4]
    z = mean[:, :4] + rng.normal(size=(k, 4))
    want = _generic_update(mean, cov, z, R)
    got = jk.update_h(mean, cov, z, R)
    assert np.isfinite(got[0]).all() and np.isfinite(got[1]).all()
    scale_m = np.abs(want[0]).max()
    scale_c = np.abs(want[1]).max()
    _close(got[0], want[0], 1e-8, 1e-10 * scale_m)
    _close(got[1], want[1], 1e-8, 1e-10 * scale_c)
    twin = kalman.update_h(mean, cov, z, R)  # the twin's LU path
    _close(got[0], twin[0], 1e-8, 1e-10 * scale_m)
    _close(got[1], twin[1], 1e-8, 1e-10 * scale_c)


@pytest.mark.parametrize("d", [7, 8])
def test_update_h_near_singular_S(d):
    """Ill-conditioned SPD S (condition 1e8 .. 1e10): close to LAPACK's answer, finite."""
    rng = np.random.default_rng(70 + d)
    k = 40
    mean, cov = _states(rng, k, d)
    q, _ = np.linalg.qr(rng.normal(size=(k, 4, 4)))
    eig = np.column_stack([rng.uniform(1, 10, (k, 3)), 10.0 ** rng.uniform(-9, -7, k)])
    S = q @ (eig[:, :, None] * q.transpose(0, 2, 1))
    S = (S + S.transpose(0, 2, 1)) / 2
    R = S - cov[:, :4, :4]
    R = (R + R.transpose(0, 2, 1)) / 2
    z = mean[:, :4] + rng.normal(size=(k, 4)) * 1e-3
    want = _generic_update(mean, cov, z, R)
    got = jk.update_h(mean, cov, z, R)
    assert np.isfinite(got[0]).all() and np.isfinite(got[1]).all()
    # The posterior mean is well determined (innovations are tiny); rounding of the
    # gain grows with the condition number, hence the looser tolerance.
    _close(got[0], want[0], 1e-6, 1e-6 * np.abs(want[0]).max())
    # Solving the same systems: compare the gains through the posterior covariances'
    # measured block, which is S-independent to first order (P - P S^-1 P ~ R-ish).
    assert np.abs(got[1] - want[1]).max() <= 1e-4 * np.abs(want[1]).max()


def test_update_h_singular_S_does_not_raise():
    """Exactly singular S: LAPACK raises; the kernel returns non-finite values, silently."""
    mean, cov = _sort_states(np.random.default_rng(80), 3)
    R = -cov[:, :4, :4].copy()  # S = 0
    z = mean[:, :4].copy()
    _, got_c = jk.update_h(mean, cov, z, R)
    assert not np.isfinite(got_c).all()


# --------------------------------------------------------------------------- ORU replay
def _replay_step_by_step(mean, cov, z1, z2, gaps, offset, r_diag, q_diag):
    """A direct transcription of OCSORT's ORU, one row at a time, with kalman's steps."""
    mean, cov = mean.copy(), cov.copy()
    R = np.diag(r_diag)[None]
    for r in range(len(mean)):
        a, b = z1[r], z2[r]
        w1, h1 = np.sqrt(a[2] * a[3]), np.sqrt(a[2] / a[3])
        w2, h2 = np.sqrt(b[2] * b[3]), np.sqrt(b[2] / b[3])
        g = float(gaps[r])
        d = ((b[0] - a[0]) / g, (b[1] - a[1]) / g, (w2 - w1) / g, (h2 - h1) / g)
        m, c = mean[r:r + 1], cov[r:r + 1]
        for i in range(int(offset[r]) - 1, int(gaps[r])):
            w, h = w1 + (i + 1) * d[2], h1 + (i + 1) * d[3]
            zi = np.array([[a[0] + (i + 1) * d[0], a[1] + (i + 1) * d[1], w * h, w / h]])
            m, c = kalman.update_h(m, c, zi, R)
            if i < gaps[r] - 1:
                kalman.predict_cv(m, c, 3, q_diag)
        mean[r], cov[r] = m[0], c[0]
    return mean, cov


def _replay_inputs(rng, k, offsets):
    mean, cov = _sort_states(rng, k)
    z1 = _sort_z(rng, k)
    z2 = z1 + rng.normal(size=(k, 4)) * [30.0, 30.0, 0.0, 0.0]
    z2[:, 2:] *= rng.uniform(0.6, 1.6, size=(k, 2))  # areas and aspects stay positive
    gaps = rng.integers(1, 8, size=k).astype(np.int64)
    if offsets == "equal":
        offset = np.ones(k, dtype=np.int64)
    elif offsets == "equal2":
        offset = np.full(k, 2, dtype=np.int64)
        gaps = np.maximum(gaps, 2)
    else:  # 1 .. gap, some past the gap (nothing to replay)
        offset = (rng.integers(0, 8, size=k) % (gaps + 1) + 1).astype(np.int64)
        if k > 2:
            offset[0], offset[1] = gaps[0], gaps[1] + 1
    return mean, cov, z1, z2, gaps, offset


@pytest.mark.parametrize("k", SIZES)
@pytest.mark.parametrize("offsets", ["equal", "equal2", "mixed"])
def test_replay_sort_equals_fastkf_and_the_transcription(k, offsets):
    rng = np.random.default_rng(90 + k)
    mean, cov, z1, z2, gaps, offset = _replay_inputs(rng, k, offsets)
    inputs = (z1.copy(), z2.copy(), gaps.copy(), offset.copy())
    want_m, want_c = mean.copy(), cov.copy()
    kalman.replay_sort(want_m, want_c, z1, z2, gaps, offset, R_SORT, Q_SORT)
    ref_m, ref_c = _replay_step_by_step(mean, cov, z1, z2, gaps, offset, R_SORT, Q_SORT)
    block, got_m = _strided(mean)
    got_c = cov.copy()
    jk.replay_sort(got_m, got_c, z1, z2, gaps, offset, R_SORT, Q_SORT)
    assert np.isfinite(got_m).all() and np.isfinite(got_c).all()
    for ref in ((want_m, want_c), (ref_m, ref_c)):
        _close(got_m, ref[0])
        _close(got_c, ref[1])
    np.testing.assert_array_equal(got_c, got_c.transpose(0, 2, 1))
    # Rows with nothing to replay (offset past the gap) are untouched.
    idle = offset > gaps
    np.testing.assert_array_equal(got_m[idle], mean[idle])
    np.testing.assert_array_equal(got_c[idle], cov[idle])
    np.testing.assert_array_equal(block[:, :3], -7.0)
    for a, b in zip((z1, z2, gaps, offset), inputs, strict=True):
        np.testing.assert_array_equal(a, b)


def test_replay_sort_does_not_clamp_the_area():
    """The replay predicts without the area clamp (as OCSORT._replay)."""
    rng = np.random.default_rng(95)
    mean, cov, z1, z2, gaps, offset = _replay_inputs(rng, 20, "equal")
    gaps[:] = 4
    z2[:, 2] = z1[:, 2] * 0.05  # shrinking boxes: large negative area velocities
    want = _replay_step_by_step(mean, cov, z1, z2, gaps, offset, R_SORT, Q_SORT)
    jk.replay_sort(mean, cov, z1, z2, gaps, offset, R_SORT, Q_SORT)
    _close(mean, want[0])
    _close(cov, want[1])
