"""The block-structured Kalman kernels give the reference kernels' bits.

:func:`utrack_core.kalman.predict_xyah_blocks` and :func:`~utrack_core.kalman.update_rows_blocks`
replace :func:`~utrack_core.kalman.predict_xyah` and :func:`~utrack_core.kalman.update_rows`
(the reference, on (K, 8, 8) matrices) for ByteTrack with
fixed or scaled noise. Every comparison here is exact (``tobytes``: the signs of zeros
included), on random block-structured states, on long filter runs with the tracker's own
initial covariances and noises, and through the tracker on whole streams.
"""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core import Detections, kalman
from utrack_core.config import ByteTrackConfig, UncertaintyConfig
from utrack_core.kalman import XYAHMotionModel
from utrack_core.trackers import ByteTrack
from utrack_core.trackers._backend import kernels

SINGLE_BACKEND = True  # the block kernels exist on the NumPy back-end only

MOTION = XYAHMotionModel()
Q_ARGS = (MOTION.std_weight_position, MOTION.std_weight_velocity, MOTION.aspect_std,
          MOTION.aspect_velocity_std)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _block_state(rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Random states (K, 8) and symmetric positive-definite block covariances (K, 8, 8)."""
    mean = rng.normal(size=(k, 8)) * [300.0, 200.0, 0.2, 40.0, 3.0, 2.0, 0.01, 1.0]
    mean[:, 2] = np.abs(mean[:, 2]) + 0.3
    mean[:, 3] = np.abs(mean[:, 3]) + 20.0
    cov = np.zeros((k, 8, 8))
    for i in range(4):
        a = rng.uniform(0.5, 900.0, k)
        c = rng.uniform(0.01, 200.0, k)
        b = rng.uniform(-0.9, 0.9, k) * np.sqrt(a * c)
        cov[:, i, i], cov[:, i + 4, i + 4] = a, c
        cov[:, i, i + 4] = cov[:, i + 4, i] = b
    return mean, cov


def _fixed_r(prior_mean: np.ndarray, factor: np.ndarray | None = None) -> np.ndarray:
    """ByteTrack's fixed R (as ``ByteTrack._measurement_noise`` builds it), optionally scaled."""
    k = len(prior_mean)
    std = np.empty((k, 4))
    std[:, 0] = std[:, 1] = std[:, 3] = MOTION.std_weight_position * prior_mean[:, 3]
    std[:, 2] = MOTION.measurement_aspect_std
    var = std**2
    if factor is not None:
        var *= factor[:, None]
    R = np.zeros((k, 4, 4))
    R.reshape(k, 16)[:, ::5] = var
    return R


def test_block_index_names_the_block_entries():
    idx = kalman._BLOCK_INDEX.reshape(2, 2, 4)
    for bi in range(2):
        for bj in range(2):
            for k in range(4):
                assert divmod(int(idx[bi, bj, k]), 8) == (4 * bi + k, 4 * bj + k)


@pytest.mark.parametrize("seed", range(5))
def test_update_rows_equals_the_reference_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    T = int(rng.integers(1, 80))
    mean, cov = _block_state(rng, T)
    rows = rng.permutation(T)[: int(rng.integers(1, T + 1))]
    z = mean[rows, :4] + rng.normal(size=(len(rows), 4)) * [5.0, 5.0, 0.05, 5.0]
    R = _fixed_r(mean[rows], rng.uniform(0.25, 4.0, len(rows)) if seed % 2 else None)
    want_m, want_c = mean.copy(), cov.copy()
    kalman.update_rows(want_m, want_c, rows, z, R)
    got_m, got_c = mean.copy(), cov.copy()
    kalman.update_rows_blocks(got_m, got_c, rows, z, R)
    assert _same(got_m, want_m)
    assert _same(got_c, want_c)
    # R given as its diagonals (4, K), as ByteTrack builds it for these kernels
    got_m, got_c = mean.copy(), cov.copy()
    diag = np.ascontiguousarray(np.diagonal(R, axis1=1, axis2=2).T)
    kalman.update_rows_blocks(got_m, got_c, rows, z, diag)
    assert _same(got_m, want_m)
    assert _same(got_c, want_c)


def test_update_rows_of_no_row_changes_nothing():
    mean, cov = _block_state(np.random.default_rng(9), 4)
    m, c = mean.copy(), cov.copy()
    kalman.update_rows_blocks(m, c, np.zeros(0, dtype=np.int64), np.zeros((0, 4)),
                              np.zeros((0, 4, 4)))
    assert _same(m, mean) and _same(c, cov)


@pytest.mark.parametrize("gap", [1, 3])
@pytest.mark.parametrize("mask_kind", ["none", "most", "few", "empty"])
def test_predict_xyah_equals_the_reference_bit_for_bit(gap, mask_kind):
    rng = np.random.default_rng(11 + gap)
    T = 60
    mean, cov = _block_state(rng, T)
    mask = {
        "none": None,
        "most": rng.random(T) < 0.9,
        "few": rng.random(T) < 0.2,
        "empty": np.zeros(T, dtype=bool),
    }[mask_kind]
    want_m, want_c = mean.copy(), cov.copy()
    kalman.predict_xyah(want_m, want_c, *Q_ARGS, gap, mask)
    got_m, got_c = mean.copy(), cov.copy()
    kalman.predict_xyah_blocks(got_m, got_c, *Q_ARGS, gap, mask)
    assert _same(got_m, want_m)
    assert _same(got_c, want_c)


@pytest.mark.parametrize("seed", range(3))
def test_a_long_filter_run_stays_bit_for_bit(seed):
    """ByteTrack's own P0 and R, 300 steps of masked predictions and partial updates."""
    rng = np.random.default_rng(100 + seed)
    T = 50
    truth = np.column_stack([
        rng.uniform(0, 1920, T), rng.uniform(0, 1080, T), rng.uniform(0.3, 0.6, T),
        rng.uniform(40, 200, T),
    ])
    vel = rng.normal(size=(T, 4)) * [3.0, 1.5, 0.001, 0.3]
    init = MOTION.initiate(truth.copy())
    ref = [init.mean.copy(), init.cov.copy()]
    blk = [init.mean.copy(), init.cov.copy()]
    for step in range(300):
        truth += vel
        lost = rng.random(T) < 0.2
        for state in (ref, blk):
            state[0][lost, 7] = 0.0  # the tracker zeroes a lost track's height velocity
        mask = None if step % 3 else rng.random(T) < 0.85
        gap = 2 if step % 17 == 5 else 1
        kalman.predict_xyah(ref[0], ref[1], *Q_ARGS, gap, mask)
        kalman.predict_xyah_blocks(blk[0], blk[1], *Q_ARGS, gap, mask)
        assert _same(blk[0], ref[0]) and _same(blk[1], ref[1]), step
        rows = rng.permutation(T)[: int(rng.integers(0, T + 1))]
        if len(rows) == 0:
            continue
        z = truth[rows] + rng.normal(size=(len(rows), 4)) * [2.0, 2.0, 0.01, 2.0]
        factor = rng.uniform(0.25, 4.0, len(rows)) if seed == 2 else None
        R = _fixed_r(ref[0][rows], factor)
        kalman.update_rows(ref[0], ref[1], rows, z, R)
        kalman.update_rows_blocks(blk[0], blk[1], rows, z, R)
        assert _same(blk[0], ref[0]) and _same(blk[1], ref[1]), step


def _stream(seed: int, frames: int = 120, n: int = 30):
    """Objects moving at constant velocity with noisy, missed and low-score detections."""
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0, 1500, n), rng.uniform(0, 800, n)])
    size = np.column_stack([rng.uniform(20, 60, n), rng.uniform(50, 150, n)])
    vel = rng.normal(size=(n, 2)) * [3.0, 1.5]
    out = []
    for f in range(frames):
        pos += vel
        seen = rng.random(n) > 0.15
        boxes = np.column_stack([pos, pos + size])[seen]
        boxes += rng.normal(size=boxes.shape) * 1.5
        scores = np.where(rng.random(len(boxes)) < 0.7, rng.uniform(0.6, 0.95, len(boxes)),
                          rng.uniform(0.15, 0.6, len(boxes)))
        covs = np.zeros((len(boxes), 4, 4))
        covs[:, range(4), range(4)] = rng.uniform(1.0, 40.0, size=(len(boxes), 4))
        labels = rng.integers(0, 2, len(boxes))
        if f % 40 == 39:
            boxes, scores, covs, labels = boxes[:0], scores[:0], covs[:0], labels[:0]
        out.append(Detections(boxes=boxes, scores=scores, covariances=covs, labels=labels))
    return out


CONFIGS = {
    "default": ByteTrackConfig(),
    "class_aware": ByteTrackConfig(class_aware=True),
    "scaled": ByteTrackConfig(uncertainty=UncertaintyConfig(
        measurement_noise="scaled", ellipse_filter=True, relaxation=True)),
    "gated": ByteTrackConfig(uncertainty=UncertaintyConfig(mahalanobis_gate=9.4877)),
    "relax_prediction": ByteTrackConfig(uncertainty=UncertaintyConfig(
        relaxation=True, relaxation_track_box="prediction")),
}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_bytetrack_on_the_block_kernels_equals_the_reference_kernels(name):
    cfg = CONFIGS[name]
    block = ByteTrack(cfg)
    assert block._k.update_rows is kalman.update_rows_blocks
    assert block._k.predict_xyah is kalman.predict_xyah_blocks
    ref = ByteTrack(cfg)
    ref._k = kernels("numpy")  # the reference kernel set
    assert ref._k.update_rows is kalman.update_rows
    for i, dets in enumerate(_stream(len(name))):
        gap = 2 if i % 25 == 24 else 1
        a, b = block.update(dets, frame_gap=gap), ref.update(dets, frame_gap=gap)
        for field in ("ids", "boxes", "covariances", "scores", "detection_index"):
            assert _same(getattr(a, field), getattr(b, field)), (i, field)
        assert _same(block._store.mean, ref._store.mean), i
        assert _same(block._store.cov, ref._store.cov), i


@pytest.mark.parametrize("mode", ["jacobian", "released"])
def test_full_covariance_noise_keeps_the_reference_kernels(mode):
    cfg = ByteTrackConfig(uncertainty=UncertaintyConfig(measurement_noise=mode))
    k = ByteTrack(cfg)._k
    assert k.update_rows is kalman.update_rows
    assert k.predict_xyah is kalman.predict_xyah


def test_block_cov_leaves_the_numba_kernels_alone():
    pytest.importorskip("numba")
    assert kernels("numba", block_cov=True) is kernels("numba")


def test_a_covariance_that_is_not_contiguous_is_refused():
    mean, cov = _block_state(np.random.default_rng(3), 6)
    wide = np.zeros((6, 8, 16))
    wide[:, :, :8] = cov
    view = wide[:, :, :8]  # same values, rows 128 bytes apart: no flat view of it
    with pytest.raises(ValueError, match="C-contiguous"):
        kalman.predict_xyah_blocks(mean, view, *Q_ARGS, 1, None)
    with pytest.raises(ValueError, match="C-contiguous"):
        kalman.update_rows_blocks(mean, view, np.arange(2), mean[:2, :4], _fixed_r(mean[:2]))


@pytest.mark.parametrize("mode", ["fixed", "jacobian"])
def test_output_covariances_read_late_equal_those_read_at_once(mode):
    """NumPy ByteTrack maps its output covariances on first read, from a snapshot."""
    cfg = ByteTrackConfig(uncertainty=UncertaintyConfig(measurement_noise=mode))
    late, now = ByteTrack(cfg), ByteTrack(cfg)
    kept, read = [], []
    for dets in _stream(7, frames=60):
        kept.append(late.update(dets))
        out = now.update(dets)
        s = now._store  # the eager mapping of the reported rows, as before the deferral
        rows = np.flatnonzero(s.activated[: now._n_tracked])
        eager = kernels("numpy").xyah_cov_to_xyxy(s.mean, s.cov, rows)
        assert _same(out.covariances, eager)
        read.append(eager)
    assert any(len(c) for c in read)
    for out, want in zip(kept, read, strict=True):  # read after the trackers moved on
        assert _same(out.covariances, want)
