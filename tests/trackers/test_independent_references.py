"""Tracker outputs pinned to independent references, not to their twins (issue #28, step 5).

Every reference here is written in this file from the formulas (or is filterpy's
``KalmanFilter``): the Jacobians of the filter states to xyxy and of xyxy to the
measurement spaces (themselves checked by finite differences), a textbook Kalman filter
with ByteTrack's noise scheme, and brute-force IoU. Nothing imports the code under test to
build its own expectation, so a mistake shared by the NumPy kernels and their numba twins
(e.g. a 0.5 turned into 0.6 in ``_np_track.xyah_cov_to_xyxy``) fails here. Every test runs
on the NumPy kernels, and on numba too where it is installed (``conftest.py``).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.boxes import _iou_trusted
from utrack_core.io.runner import build_tracker, tracker_config
from utrack_core.kalman import MEASUREMENT_NOISE_RTOL, RELEASED_ASPECT_VARIANCE
from utrack_core.trackers import _np_geom, _np_track

from .test_preset_outputs import _frames

#: ByteTrack ``yolox/tracker/kalman_filter.py``: ``_std_weight_position``, ``_velocity``.
WP, WV = 1.0 / 20, 1.0 / 160
TINY = float(np.finfo(np.float64).tiny)


# ----------------------------------------------------------------- independent formulas
def xyah_of(box: np.ndarray) -> np.ndarray:
    """``[cx, cy, a, h]`` of one xyxy box."""
    x1, y1, x2, y2 = box
    w, h = x2 - x1, y2 - y1
    return np.array([x1 + w / 2, y1 + h / 2, w / h, h])


def sr_of(box: np.ndarray) -> np.ndarray:
    """``[cx, cy, s, r]`` of one xyxy box (SORT's ``convert_bbox_to_z``)."""
    x1, y1, x2, y2 = box
    w, h = x2 - x1, y2 - y1
    return np.array([x1 + w / 2, y1 + h / 2, w * h, w / h])


def box_of_xyah(z: np.ndarray) -> np.ndarray:
    cx, cy, a, h = z[:4]
    return np.array([cx - a * h / 2, cy - h / 2, cx + a * h / 2, cy + h / 2])


def box_of_sr(z: np.ndarray) -> np.ndarray:
    cx, cy, s, r = z[:4]
    w, h = np.sqrt(s * r), np.sqrt(s / r)
    return np.array([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])


def jac_xyah_to_xyxy(z: np.ndarray) -> np.ndarray:
    """d(x1, y1, x2, y2) / d(cx, cy, a, h): x = cx -+ a h / 2, y = cy -+ h / 2."""
    _, _, a, h = z[:4]
    return np.array(
        [[1, 0, -h / 2, -a / 2], [0, 1, 0, -1 / 2], [1, 0, h / 2, a / 2], [0, 1, 0, 1 / 2]]
    )


def jac_sr_to_xyxy(z: np.ndarray) -> np.ndarray:
    """d(x1, y1, x2, y2) / d(cx, cy, s, r) with w = sqrt(s r), h = sqrt(s / r).

    dw/ds = w / 2s, dw/dr = w / 2r, dh/ds = h / 2s, dh/dr = -h / 2r.
    """
    _, _, s, r = z[:4]
    w, h = np.sqrt(s * r), np.sqrt(s / r)
    dw, dh = np.array([w / (2 * s), w / (2 * r)]), np.array([h / (2 * s), -h / (2 * r)])
    return np.array(
        [[1, 0, *(-dw / 2)], [0, 1, *(-dh / 2)], [1, 0, *(dw / 2)], [0, 1, *(dh / 2)]]
    )


def jac_xyxy_to(box: np.ndarray, fmt: str) -> np.ndarray:
    """d(fmt) / d(x1, y1, x2, y2) for fmt "cxcyah" or "cxcysr"."""
    x1, y1, x2, y2 = box
    w, h = x2 - x1, y2 - y1
    centre = [[0.5, 0, 0.5, 0], [0, 0.5, 0, 0.5]]
    aspect = [-1 / h, w / h**2, 1 / h, -w / h**2]  # a = w / h
    if fmt == "cxcyah":
        return np.array([*centre, aspect, [0, -1, 0, 1]])
    return np.array([*centre, [-h, -w, h, w], aspect])  # s = w h


def map_cov(J: np.ndarray, P: np.ndarray) -> np.ndarray:
    return J @ P[:4, :4] @ J.T


def measurement_noise(box: np.ndarray, cov: np.ndarray, fmt: str, mode: str) -> np.ndarray:
    """SPEC 5's R from a detector covariance, with the documented relative floor."""
    J = jac_xyxy_to(box, fmt)
    aspect = 2 if fmt == "cxcyah" else 3
    if mode == "released":
        J[aspect] = 0.0
    R = J @ cov @ J.T
    if mode == "released":
        R[aspect, aspect] = RELEASED_ASPECT_VARIANCE
        if fmt == "cxcyah":
            R[3, :3] = R[:3, 3] = 0.0
    z = xyah_of(box) if fmt == "cxcyah" else sr_of(box)
    scale = np.array([box[3] - box[1], box[3] - box[1], abs(z[2]), abs(z[3])])
    return R + np.diag((MEASUREMENT_NOISE_RTOL * scale) ** 2 + TINY)


def central_difference(f, x: np.ndarray, step: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    J = np.empty((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = step * max(1.0, abs(x[j]))
        J[:, j] = (f(x + e) - f(x - e)) / (2 * e[j])
    return J


def test_the_jacobians_written_here_match_finite_differences() -> None:
    rng = np.random.default_rng(20)
    for _ in range(20):
        x1, y1 = rng.uniform(0, 500, 2)
        box = np.array([x1, y1, x1 + rng.uniform(5, 200), y1 + rng.uniform(5, 300)])
        xyah, sr = xyah_of(box), sr_of(box)
        np.testing.assert_allclose(box_of_xyah(xyah), box, rtol=1e-12)
        np.testing.assert_allclose(box_of_sr(sr), box, rtol=1e-12)
        for J, f, x in [
            (jac_xyah_to_xyxy(xyah), box_of_xyah, xyah),
            (jac_sr_to_xyxy(sr), box_of_sr, sr),
            (jac_xyxy_to(box, "cxcyah"), xyah_of, box),
            (jac_xyxy_to(box, "cxcysr"), sr_of, box),
        ]:
            np.testing.assert_allclose(J, central_difference(f, x), rtol=1e-6, atol=1e-8)


# ------------------------------------------- output covariance = J(state) P J^T, real data
#: (tracker, variant, released, overrides): every preset of the sample's dataset, and
#: OC-SORT with its [cx, cy, a, h] state.
PRESETS = [
    ("bytetrack", "paper", False, ()),
    ("ocsort", "paper", False, ()),
    ("ut-bytetrack", "paper", False, ()),
    ("ut-bytetrack", "paper", True, ()),
    ("ut-bytetrack", "calibrated", False, ()),
    ("ut-ocsort", "paper", False, ()),
    ("ut-ocsort", "paper", True, ()),
    ("ut-ocsort", "calibrated", False, ()),
    ("ut-ocsort", "paper", False, ("uncertainty.ocsort_motion_noise=xyah",)),
]
#: The sample's first frames: births, coasting, losses and re-finds (ORU) at half the cost.
SAMPLE_FRAMES = 150


def _state_by_id(tracker: object) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Each live track's filter state (mean, cov), read from the tracker's store.

    The one private read of this file: a track's state covariance is not public, and it
    is what the output covariances must be the image of.
    """
    store = tracker._store  # type: ignore[attr-defined]
    return {int(i): (m, c) for i, m, c in zip(store.id, store.mean, store.cov, strict=True)}


@pytest.mark.parametrize(("name", "variant", "released", "overrides"), PRESETS)
def test_output_covariances_are_the_state_mapped_to_xyxy(
    name: str, variant: str, released: bool, overrides: tuple[str, ...]
) -> None:
    """Tracks.covariances == J P[:4, :4] J^T, J the Jacobian at the track's own state."""
    cfg = tracker_config(name, variant=variant, released=released, overrides=overrides)
    tracker = build_tracker(cfg)
    checked = 0
    for _, dets in _frames()[:SAMPLE_FRAMES]:
        tracks = tracker.update(dets)
        states = _state_by_id(tracker)
        for tid, cov in zip(tracks.ids, tracks.covariances, strict=True):
            mean, P = states[int(tid)]
            assert np.all(mean[2:4] > 0), "a degenerate state would need the kernels' clamp"
            J = jac_xyah_to_xyxy(mean) if len(mean) == 8 else jac_sr_to_xyxy(mean)
            np.testing.assert_allclose(cov, map_cov(J, P), rtol=1e-9, atol=1e-9)
            checked += 1
    assert checked > 800  # the sample's tracks, not a vacuous loop


# ------------------------------------------- one object: a textbook Kalman filter, end to end
N_FRAMES = 14
MISSED = 6  # ByteTrack's tests skip this frame: the track coasts, is lost, and is re-found


def _one_object() -> tuple[np.ndarray, np.ndarray]:
    """Boxes (F, 4) of one moving, growing object with jitter, and SPD covariances (F, 4, 4)."""
    rng = np.random.default_rng(7)
    t = np.arange(N_FRAMES, dtype=np.float64)
    x1, y1 = 200 + 4.0 * t, 120 + 1.5 * t
    w, h = 40 + 0.6 * t, 95 + 1.2 * t
    boxes = np.stack([x1, y1, x1 + w, y1 + h], axis=1) + rng.normal(0, 0.7, (N_FRAMES, 4))
    a = rng.normal(0, 1.0, (N_FRAMES, 4, 4))
    covs = a @ a.swapaxes(1, 2) / 4 + 0.5 * np.eye(4)  # std ~1 px, correlated corners
    return boxes, 0.5 * (covs + covs.swapaxes(1, 2))


def _dets(box: np.ndarray, cov: np.ndarray) -> Detections:
    return Detections(boxes=box[None], covariances=cov[None], scores=[0.9], labels=[0])


def _textbook_update(
    x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``x + K (z - H x)``, ``P - K S K^T`` with ``K = P H^T S^-1`` (ByteTrack's form)."""
    H = np.eye(4, len(x))
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    return x + K @ (z - H @ x), P - K @ S @ K.T


def _bytetrack_reference(
    mode: str, r_scale: float = 1.0
) -> list[tuple[np.ndarray, np.ndarray]] | list[None]:
    """Expected (box, cov) of the single ByteTrack track per frame (None: not output).

    DeepSORT's filter as in ByteTrack's ``kalman_filter.py``; `mode` "fixed" is its
    height-proportional R (times `r_scale`: StrongSORT's NSA, tests/trackers/test_nsa.py),
    "jacobian"/"released" the detector's (SPEC 5), which also replaces the initial position
    covariance.
    """
    boxes, covs = _one_object()
    F = np.eye(8)
    F[:4, 4:] = np.eye(4)
    out: list = []
    x = P = None
    lost = False
    for f in range(N_FRAMES):
        if f == MISSED:  # no detection: predict (tracked: vh kept), then lost
            q = [WP * x[3], WP * x[3], 1e-2, WP * x[3], WV * x[3], WV * x[3], 1e-5, WV * x[3]]
            x, P = F @ x, F @ P @ F.T + np.diag(np.square(q))
            lost = True
            out.append(None)
            continue
        z = xyah_of(boxes[f])
        if x is None:
            h = z[3]
            std = [2 * WP * h, 2 * WP * h, 1e-2, 2 * WP * h,
                   10 * WV * h, 10 * WV * h, 1e-5, 10 * WV * h]
            x, P = np.concatenate([z, np.zeros(4)]), np.diag(np.square(std))
            if mode != "fixed":
                P[:4, :4] = measurement_noise(boxes[f], covs[f], "cxcyah", mode)
        else:
            if lost:
                x = x.copy()
                x[7] = 0.0  # ByteTrack: a track not in the Tracked state predicts vh = 0
            h = x[3]
            q = [WP * h, WP * h, 1e-2, WP * h, WV * h, WV * h, 1e-5, WV * h]
            x, P = F @ x, F @ P @ F.T + np.diag(np.square(q))
            if mode == "fixed":
                R = np.diag(np.square([WP * x[3], WP * x[3], 1e-1, WP * x[3]])) * r_scale
            else:
                R = measurement_noise(boxes[f], covs[f], "cxcyah", mode)
            x, P = _textbook_update(x, P, z, R)
            lost = False
        out.append((box_of_xyah(x), map_cov(jac_xyah_to_xyxy(x), P)))
    return out


BYTETRACK_CASES = [  # (tracker, variant, released, R of the filter)
    ("bytetrack", "paper", False, "fixed"),
    ("ut-bytetrack", "paper", False, "jacobian"),
    ("ut-bytetrack", "paper", True, "released"),
    ("ut-bytetrack", "calibrated", False, "jacobian"),
]


@pytest.mark.parametrize(("name", "variant", "released", "mode"), BYTETRACK_CASES)
def test_bytetrack_single_track_follows_the_textbook_filter(
    name: str, variant: str, released: bool, mode: str
) -> None:
    tracker = build_tracker(tracker_config(name, variant=variant, released=released))
    boxes, covs = _one_object()
    expected = _bytetrack_reference(mode)
    for f in range(N_FRAMES):
        dets = Detections.empty() if f == MISSED else _dets(boxes[f], covs[f])
        tracks = tracker.update(dets)
        if expected[f] is None:
            assert len(tracks) == 0
            continue
        box, cov = expected[f]
        assert tracks.ids.tolist() == [1] and tracks.detection_index.tolist() == [0], f
        np.testing.assert_allclose(tracks.boxes[0], box, rtol=1e-10, atol=1e-8)
        np.testing.assert_allclose(tracks.covariances[0], cov, rtol=1e-8, atol=1e-10)


def ocsort_filterpy(first_box: np.ndarray):  # type: ignore[no-untyped-def]
    """filterpy's ``KalmanFilter`` as OC-SORT's ``KalmanBoxTracker.__init__`` builds it."""
    kalman = pytest.importorskip("filterpy.kalman")
    kf = kalman.KalmanFilter(dim_x=7, dim_z=4)
    kf.F = np.eye(7)
    kf.F[[0, 1, 2], [4, 5, 6]] = 1.0
    kf.H = np.eye(4, 7)
    kf.R[2:, 2:] *= 10.0
    kf.P[4:, 4:] *= 1000.0
    kf.P *= 10.0
    kf.Q[-1, -1] *= 0.01
    kf.Q[4:, 4:] *= 0.01
    kf.x[:4, 0] = sr_of(first_box)
    return kf


OCSORT_CASES = [
    ("ocsort", "paper", "fixed"),
    ("ut-ocsort", "paper", "jacobian"),
    ("ut-ocsort", "calibrated", "fixed"),
]


@pytest.mark.parametrize(("name", "variant", "mode"), OCSORT_CASES)
def test_ocsort_single_track_follows_filterpy(name: str, variant: str, mode: str) -> None:
    """OC-SORT's ``KalmanBoxTracker`` built on filterpy, as the reference does."""
    tracker = build_tracker(tracker_config(name, variant=variant))
    boxes, covs = _one_object()
    kf = ocsort_filterpy(boxes[0])
    if mode == "jacobian":  # SPEC 5: the detector's R replaces the position block of P0
        kf.P[:4, :4] = measurement_noise(boxes[0], covs[0], "cxcysr", mode)
    for f in range(N_FRAMES):
        if f:
            if kf.x[6, 0] + kf.x[2, 0] <= 0:
                kf.x[6, 0] = 0.0
            kf.predict()
            R = measurement_noise(boxes[f], covs[f], "cxcysr", mode) if mode != "fixed" else None
            kf.update(sr_of(boxes[f])[:, None], R=R)
        tracks = tracker.update(_dets(boxes[f], covs[f]))
        assert tracks.ids.tolist() == [1] and tracks.detection_index.tolist() == [0], f
        np.testing.assert_allclose(tracks.boxes[0], boxes[f], rtol=1e-14)  # the observation
        state = kf.x[:, 0]
        expected = map_cov(jac_sr_to_xyxy(state), kf.P)
        np.testing.assert_allclose(tracks.covariances[0], expected, rtol=1e-8, atol=1e-10)


# ------------------------------------------------------ the NumPy kernels, one by one
def _random_xyah_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    mean = np.zeros((n, 8))
    mean[:, :2] = rng.uniform(0, 1000, (n, 2))
    mean[:, 2] = rng.uniform(0.2, 2.0, n)
    mean[:, 3] = rng.uniform(10, 400, n)
    a = rng.normal(size=(n, 8, 8))
    return mean, a @ a.swapaxes(1, 2) + np.eye(8)


def test_np_track_covariance_kernels_against_the_jacobians_here() -> None:
    rng = np.random.default_rng(3)
    mean, cov = _random_xyah_states(rng, 30)
    rows = np.array([4, 0, 29, 7])
    got = _np_track.xyah_cov_to_xyxy(mean, cov, rows)
    want = [map_cov(jac_xyah_to_xyxy(mean[r]), cov[r]) for r in rows]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    sort = np.zeros((30, 7))
    sort[:, :4] = [sr_of(box_of_xyah(m)) for m in mean]
    got = _np_track.sort_cov_to_xyxy(sort, cov[:, :7, :7], rows)
    want = [map_cov(jac_sr_to_xyxy(sort[r]), cov[r, :7, :7]) for r in rows]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("fmt", ["cxcyah", "cxcysr"])
@pytest.mark.parametrize("mode", ["jacobian", "released"])
def test_np_geom_det_noise_against_the_jacobians_here(fmt: str, mode: str) -> None:
    rng = np.random.default_rng(4)
    mean, _ = _random_xyah_states(rng, 12)
    boxes = np.array([box_of_xyah(m) for m in mean])
    a = rng.normal(size=(12, 4, 4))
    covs = a @ a.swapaxes(1, 2) + 0.1 * np.eye(4)
    covs = 0.5 * (covs + covs.swapaxes(1, 2))
    got = _np_geom.det_noise(boxes, covs, fmt, mode)  # type: ignore[arg-type]
    want = [measurement_noise(b, c, fmt, mode) for b, c in zip(boxes, covs, strict=True)]
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


def test_np_track_conversions_against_the_formulas_here() -> None:
    rng = np.random.default_rng(5)
    mean, _ = _random_xyah_states(rng, 10)
    boxes = np.array([box_of_xyah(m) for m in mean])
    np.testing.assert_allclose(_np_track.mean_to_xyxy(mean), boxes, rtol=1e-12)
    np.testing.assert_allclose(_np_track.det_xyah(boxes), mean[:, :4], rtol=1e-10)
    sr = np.array([sr_of(b) for b in boxes])
    np.testing.assert_allclose(_np_track.xyxy_to_z(boxes), sr, rtol=1e-12)
    np.testing.assert_allclose(_np_track.x_to_xyxy(np.pad(sr, ((0, 0), (0, 3)))), boxes,
                               rtol=1e-10)


def test_iou_dense_against_brute_force() -> None:
    rng = np.random.default_rng(6)
    xy = rng.uniform(0, 50, (13, 2))
    a = np.concatenate([xy[:6], xy[:6] + rng.uniform(0, 30, (6, 2))], axis=1)
    b = np.concatenate([xy[6:], xy[6:] + rng.uniform(0, 30, (7, 2))], axis=1)
    b[0] = a[2]  # identical pair: IoU 1
    for offset in (0.0, 1.0):
        want = np.zeros((6, 7))
        for i, j in itertools.product(range(6), range(7)):
            p, q = a[i], b[j]
            iw = max(0.0, min(p[2], q[2]) - max(p[0], q[0]) + offset)
            ih = max(0.0, min(p[3], q[3]) - max(p[1], q[1]) + offset)
            area = [(r[2] - r[0] + offset) * (r[3] - r[1] + offset) for r in (p, q)]
            want[i, j] = iw * ih / (area[0] + area[1] - iw * ih)
        np.testing.assert_allclose(_iou_trusted(a, b, offset), want, rtol=1e-12)
    assert _iou_trusted(a, b, 0.0)[2, 0] == 1.0


def test_kalman_kernels_against_the_textbook_filter() -> None:
    """``kalman.predict_xyah``/``predict_sort``/``update_rows``: F P F^T + Q, P - K S K^T."""
    from utrack_core import kalman as kf

    rng = np.random.default_rng(8)
    mean, cov = _random_xyah_states(rng, 5)
    mean[:, 4:] = rng.normal(0, 2, (5, 4))
    F = np.eye(8)
    F[:4, 4:] = np.eye(4)
    want = []
    for m, P in zip(mean, cov, strict=True):
        h = m[3]
        q = np.square([WP * h, WP * h, 1e-2, WP * h, WV * h, WV * h, 1e-5, WV * h])
        want.append((F @ m, F @ P @ F.T + np.diag(q)))
    m2, c2 = mean.copy(), cov.copy()
    kf.predict_xyah(m2, c2, WP, WV, 1e-2, 1e-5, 1, None)
    np.testing.assert_allclose(m2, [w[0] for w in want], rtol=1e-12)
    np.testing.assert_allclose(c2, [w[1] for w in want], rtol=1e-10, atol=1e-9)

    q_sort = np.array([1.0, 1, 1, 1, 1e-2, 1e-2, 1e-4])
    Fs = np.eye(7)
    Fs[[0, 1, 2], [4, 5, 6]] = 1.0
    ms, cs = mean[:, :7].copy(), cov[:, :7, :7].copy()
    ms[:, 2] = rng.uniform(100, 5000, 5)  # areas
    ms[0, 6] = -ms[0, 2] - 1.0  # would make the area negative: OC-SORT zeroes vs first
    want_m = ms.copy()
    want_m[0, 6] = 0.0
    want_m = want_m @ Fs.T
    want_c = Fs @ cs @ Fs.T + np.diag(q_sort)
    kf.predict_sort(ms, cs, q_sort, 1)
    np.testing.assert_allclose(ms, want_m, rtol=1e-12)
    np.testing.assert_allclose(cs, want_c, rtol=1e-10, atol=1e-9)

    rows = np.array([3, 1])
    z = mean[rows, :4] + rng.normal(0, 3, (2, 4))
    a = rng.normal(size=(2, 4, 4))
    R = a @ a.swapaxes(1, 2) + np.eye(4)
    m3, c3 = mean.copy(), cov.copy()
    kf.update_rows(m3, c3, rows, z, R)
    for k, r in enumerate(rows):
        x, P = _textbook_update(mean[r], cov[r], z[k], R[k])
        np.testing.assert_allclose(m3[r], x, rtol=1e-10)
        np.testing.assert_allclose(c3[r], P, rtol=1e-8, atol=1e-9)
    untouched = [0, 2, 4]
    np.testing.assert_array_equal(m3[untouched], mean[untouched])

