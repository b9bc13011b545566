"""RTS smoother against a textbook filter and smoother with explicit inverses, and filterpy."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core.refine import (
    ORIGIN_FILLED,
    ORIGIN_TRACKER,
    RefineConfig,
    TrackResults,
    smooth_tracks,
)

WP, WV = 1 / 20, 1 / 160  # ByteTrack's _std_weight_position / _std_weight_velocity


def textbook(z: list[np.ndarray | None], use_filterpy: bool = False):
    """ByteTrack's xyah model, written out: KF forward (None = no measurement), RTS backward."""
    F = np.eye(8)
    F[:4, 4:] = np.eye(4)
    H = np.eye(4, 8)
    h = z[0][3]
    x = np.r_[z[0], np.zeros(4)]
    P = np.diag(np.square([2 * WP * h, 2 * WP * h, 1e-2, 2 * WP * h,
                           10 * WV * h, 10 * WV * h, 1e-5, 10 * WV * h]))
    xs, Ps, Qs = [x], [P], []
    for zk in z[1:]:
        hq = x[3]
        Q = np.diag(np.square([WP * hq, WP * hq, 1e-2, WP * hq, WV * hq, WV * hq, 1e-5, WV * hq]))
        Qs.append(Q)
        x, P = F @ x, F @ P @ F.T + Q
        if zk is not None:
            hr = x[3]
            R = np.diag(np.square([WP * hr, WP * hr, 1e-1, WP * hr]))
            K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
            x = x + K @ (zk - H @ x)
            P = (np.eye(8) - K @ H) @ P
        xs.append(x)
        Ps.append(P)
    if use_filterpy:
        kalman = pytest.importorskip("filterpy.kalman")
        kf = kalman.KalmanFilter(dim_x=8, dim_z=4)
        # filterpy's step k uses Fs[k + 1], Qs[k + 1]: the model from frame k to k + 1
        out, cov, _, _ = kf.rts_smoother(np.array(xs), np.array(Ps), [F] * len(xs),
                                         [np.eye(8), *Qs])
        return out, cov
    n = len(xs)
    sx, sP = [None] * n, [None] * n
    sx[-1], sP[-1] = xs[-1], Ps[-1]
    for k in range(n - 2, -1, -1):
        Pp = F @ Ps[k] @ F.T + Qs[k]
        C = Ps[k] @ F.T @ np.linalg.inv(Pp)
        sx[k] = xs[k] + C @ (sx[k + 1] - F @ xs[k])
        sP[k] = Ps[k] + C @ (sP[k + 1] - Pp) @ C.T
    return np.array(sx), np.array(sP)


def xyah_to_xyxy(m: np.ndarray) -> np.ndarray:
    w = m[..., 2] * m[..., 3]
    return np.stack([m[..., 0] - w / 2, m[..., 1] - m[..., 3] / 2,
                     m[..., 0] + w / 2, m[..., 1] + m[..., 3] / 2], axis=-1)


def walking_track(rng: np.random.Generator, n: int, missing: list[int], start=(100.0, 200.0)):
    frames = [f for f in range(1, n + 1) if f not in missing]
    cx = start[0] + 3.0 * np.arange(n) + rng.normal(0, 2, n)
    cy = start[1] + 1.0 * np.arange(n) + rng.normal(0, 2, n)
    h = 120 + rng.normal(0, 2, n)
    a = 0.4 + rng.normal(0, 0.01, n)
    zs = np.stack([cx, cy, a, h], axis=1)
    return frames, zs


@pytest.mark.parametrize("use_filterpy", [False, True])
def test_matches_the_textbook_smoother_with_a_gap(use_filterpy):
    rng = np.random.default_rng(0)
    frames, zs = walking_track(rng, 30, missing=[10, 11, 12, 20])
    z_in = [zs[f - 1] if f in frames else None for f in range(1, 31)]
    boxes = xyah_to_xyxy(zs[np.array(frames) - 1])
    r = TrackResults.from_arrays(frames, [4] * len(frames), boxes, scores=[0.8] * len(frames))
    out = smooth_tracks(r)
    sx, sP = textbook(z_in, use_filterpy)
    assert out.frames.tolist() == list(range(1, 31))
    assert out.origin[np.isin(out.frames, [10, 11, 12, 20])].tolist() == [ORIGIN_FILLED] * 4
    np.testing.assert_allclose(out.boxes, xyah_to_xyxy(sx[:, :4]), rtol=0, atol=1e-7)
    # the box covariance is the smoothed (cx, cy, a, h) block through the Jacobian of xyah->xyxy
    m = sx[:, :4]
    J = np.zeros((30, 4, 4))
    J[:, 0, 0] = J[:, 2, 0] = 1
    J[:, 1, 1] = J[:, 3, 1] = 1
    J[:, 0, 2], J[:, 2, 2] = -m[:, 3] / 2, m[:, 3] / 2
    J[:, 0, 3], J[:, 2, 3] = -m[:, 2] / 2, m[:, 2] / 2
    J[:, 1, 3], J[:, 3, 3] = -0.5, 0.5
    want = J @ sP[:, :4, :4] @ J.transpose(0, 2, 1)
    np.testing.assert_allclose(out.covariances, want, rtol=1e-7, atol=1e-9)


def test_batched_tracks_equal_one_at_a_time():
    rng = np.random.default_rng(1)
    parts = []
    for tid, (n, miss, start) in enumerate([(25, [5, 6], (50, 60)), (12, [], (300, 80)),
                                            (40, [30], (500, 100))], start=1):
        frames, zs = walking_track(rng, n, miss, start)
        frames = [f + 3 * tid for f in frames]  # tracks start at different frames
        parts.append(TrackResults.from_arrays(frames, [tid] * len(frames),
                                              xyah_to_xyxy(zs[: len(frames)])))
    alone = [smooth_tracks(p) for p in parts]
    together = TrackResults.from_arrays(
        np.concatenate([p.frames for p in parts]), np.concatenate([p.ids for p in parts]),
        np.concatenate([p.boxes for p in parts]))
    out = smooth_tracks(together)
    for tid, a in enumerate(alone, start=1):
        mine = out.take(out.ids == tid)
        np.testing.assert_array_equal(mine.frames, a.frames)
        np.testing.assert_allclose(mine.boxes, a.boxes, rtol=0, atol=1e-9)


def test_long_gaps_are_not_filled_and_interpolated_rows_are_replaced():
    frames = [1, 2, 3, 30, 31, 32]
    boxes = [[f, 0, f + 40, 100] for f in frames] + [[0, 0, 1, 1]]
    r = TrackResults.from_arrays([*frames, 4], [1] * 7, boxes,
                                 origin=[ORIGIN_TRACKER] * 6 + [ORIGIN_FILLED])
    out = smooth_tracks(r, config=RefineConfig(smooth_max_gap=18))  # 26 missing frames > 18
    assert out.frames.tolist() == frames
    assert (out.origin == ORIGIN_TRACKER).all()


def test_covariance_measurement_noise_trusts_precise_rows():
    rng = np.random.default_rng(2)
    frames, zs = walking_track(rng, 20, missing=[])
    boxes = xyah_to_xyxy(zs)
    tiny = np.broadcast_to(np.eye(4) * 1e-6, (20, 4, 4))
    r = TrackResults.from_arrays(frames, [1] * 20, boxes, covariances=tiny)
    out = smooth_tracks(r, config=RefineConfig(smooth_measurement_noise="covariance"))
    np.testing.assert_allclose(out.boxes, boxes, atol=1e-2)  # R -> 0 snaps to the rows
    fixed = smooth_tracks(r)
    assert np.abs(fixed.boxes - boxes).max() > 0.5  # ByteTrack's R smooths the noise


def test_empty():
    empty = TrackResults.from_arrays([], [], np.zeros((0, 4)))
    assert len(smooth_tracks(empty)) == 0
