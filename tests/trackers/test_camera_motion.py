"""Camera-motion compensation in the trackers: identity is bit for bit, warps are exact.

A scene filmed by a moving camera is the static scene warped by the camera's cumulative
affine ``C_k``. Given the frame-to-frame warps ``A_k = C_k C_{k-1}^-1``, a compensated
tracker must report the static tracker's tracks warped by ``C_k``: the same ids, and
boxes and covariances equal to rounding, for every warp the filter is equivariant under
(translations; for ByteTrack, whose noise is proportional to the box height, zooms too).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.camera_motion import warp_box_covariances, warp_boxes
from utrack_core.config import ByteTrackConfig, OCSORTConfig, UncertaintyConfig
from utrack_core.errors import UtrackError
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack


def _stream(frames: int = 40, n: int = 10, seed: int = 0) -> Iterator[Detections]:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(50.0, 600.0, (n, 2))
    wh = rng.uniform(20.0, 60.0, (n, 2)) * [1.0, 2.0]
    vel = rng.normal(0.0, 2.0, (n, 2))
    for f in range(frames):
        xy += vel
        seen = rng.random(n) > (1.0 if f == 7 else 0.15)  # frame 8 is empty
        boxes = np.concatenate([xy, xy + wh], axis=1)[seen] + rng.normal(0.0, 0.5, (seen.sum(), 4))
        k = len(boxes)
        scores = np.where(rng.random(k) < 0.7, rng.uniform(0.6, 0.95, k), rng.uniform(0.15, 0.6, k))
        a = rng.normal(0.0, 1.0, (k, 4, 4))
        covs = a @ a.swapaxes(1, 2) + np.eye(4) * rng.uniform(0.5, 30.0, (k, 1, 1))
        yield Detections(boxes=boxes, scores=scores, covariances=0.5 * (covs + covs.swapaxes(1, 2)))


def _camera(frames: int, zoom: bool, seed: int = 1) -> list[np.ndarray]:
    """Cumulative warps C_k (2, 3): a jerky pan, with a slow zoom when asked."""
    rng = np.random.default_rng(seed)
    out, t, s = [], np.zeros(2), 1.0
    for _ in range(frames):
        t = t + rng.normal(0.0, 8.0, 2)
        s = s * (1.0 + (rng.normal(0.0, 0.01) if zoom else 0.0))
        out.append(np.array([[s, 0.0, t[0]], [0.0, s, t[1]]]))
    return out


def _compose_step(prev: np.ndarray, cur: np.ndarray) -> np.ndarray:
    """A = C_cur C_prev^-1 as a (2, 3) affine."""
    P = np.vstack([prev, [0.0, 0.0, 1.0]])
    C = np.vstack([cur, [0.0, 0.0, 1.0]])
    out: np.ndarray = (C @ np.linalg.inv(P))[:2]
    return out


def _warped(d: Detections, C: np.ndarray) -> Detections:
    assert d.covariances is not None
    return Detections(boxes=warp_boxes(d.boxes, C), scores=d.scores,
                      covariances=warp_box_covariances(d.covariances, C))


CONFIGS = {
    "bytetrack": lambda: ByteTrack(ByteTrackConfig()),
    "ocsort": lambda: OCSORT(OCSORTConfig()),
    "ocsort-xyah": lambda: OCSORT(OCSORTConfig(
        uncertainty=UncertaintyConfig(measurement_noise="jacobian", ocsort_motion_noise="xyah"))),
    "ut-bytetrack": lambda: ByteTrack(uncertaintytrack("bytetrack")),
    "ut-ocsort": lambda: OCSORT(uncertaintytrack("ocsort")),
    "ut-bytetrack-calibrated": lambda: ByteTrack(uncertaintytrack("bytetrack",
                                                                  variant="calibrated")),
    "ut-ocsort-calibrated": lambda: OCSORT(uncertaintytrack("ocsort", variant="calibrated")),
}


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_identity_warp_is_bit_for_bit(name: str) -> None:
    plain, warped = CONFIGS[name](), CONFIGS[name]()
    for d in _stream():
        a = plain.update(d)
        b = warped.update(d, camera_motion=np.eye(2, 3))
        assert a.ids.tolist() == b.ids.tolist()
        assert a.boxes.tobytes() == b.boxes.tobytes()
        assert a.covariances.tobytes() == b.covariances.tobytes()


@pytest.mark.parametrize(
    ("name", "zoom"),
    [("bytetrack", True), ("bytetrack", False), ("ocsort", False), ("ocsort-xyah", False),
     ("ut-bytetrack", False), ("ut-ocsort", False)],
)
def test_moving_camera_equals_static_scene_warped(name: str, zoom: bool) -> None:
    frames = list(_stream())
    cams = _camera(len(frames), zoom)
    static, moving = CONFIGS[name](), CONFIGS[name]()
    n_out = 0
    for k, d in enumerate(frames):
        ref = static.update(d)
        A = None if k == 0 else _compose_step(cams[k - 1], cams[k])
        got = moving.update(_warped(d, cams[k]), camera_motion=A)
        assert got.ids.tolist() == ref.ids.tolist(), k
        np.testing.assert_allclose(got.boxes, warp_boxes(ref.boxes, cams[k]), rtol=1e-7,
                                   atol=1e-6)
        np.testing.assert_allclose(got.covariances,
                                   warp_box_covariances(ref.covariances, cams[k]),
                                   rtol=1e-6, atol=1e-6)
        n_out += len(ref)
    assert n_out > 50


@pytest.mark.parametrize("name", ["bytetrack", "ocsort"])
def test_without_compensation_a_jump_breaks_ids(name: str) -> None:
    # Six well separated, static objects; at frame 10 the camera jumps 60 px right.
    xy = np.stack([np.arange(6) * 120.0 + 20.0, np.full(6, 100.0)], axis=1)
    boxes = np.concatenate([xy, xy + np.array([40.0, 90.0])], axis=1)
    shift = np.array([[1.0, 0.0, -60.0], [0.0, 1.0, 0.0]])  # scene moves left on screen
    with_cmc, without = CONFIGS[name](), CONFIGS[name]()
    for f in range(20):
        b = boxes if f < 10 else warp_boxes(boxes, shift)
        d = Detections(boxes=b, scores=np.full(6, 0.9))
        A = shift if f == 10 else None
        a = with_cmc.update(d, camera_motion=A)
        c = without.update(d)
    assert sorted(a.ids.tolist()) == [1, 2, 3, 4, 5, 6]
    assert not set(c.ids.tolist()) <= {1, 2, 3, 4, 5, 6}


def test_innovations_estimate_follows_a_pan() -> None:
    xy = np.stack([np.arange(6) * 120.0 + 20.0, np.full(6, 100.0)], axis=1)
    boxes = np.concatenate([xy, xy + np.array([40.0, 90.0])], axis=1)
    tracker = ByteTrack()
    for f in range(20):
        # 15 px per frame from frame 5 on: a pan the velocities have not learnt yet
        d = Detections(boxes=boxes + [15.0 * max(f - 4, 0), 0.0] * 2, scores=np.full(6, 0.9))
        out = tracker.update(d, camera_motion="innovations")
    assert sorted(out.ids.tolist()) == [1, 2, 3, 4, 5, 6]
    np.testing.assert_allclose(out.boxes, d.boxes, atol=1.0)


@pytest.mark.parametrize("name", ["bytetrack", "ocsort"])
@pytest.mark.parametrize(
    ("value", "match"),
    [("median", "camera_motion must be a \\(2, 3\\) affine, 'innovations' or None"),
     (np.zeros((2, 3)), "not an orientation-keeping invertible warp")],
)
def test_bad_camera_motion(name: str, value: object, match: str) -> None:
    tracker = CONFIGS[name]()
    d = Detections(boxes=[[0.0, 0.0, 10.0, 20.0]], scores=[0.9])
    with pytest.raises(UtrackError, match=match):
        tracker.update(d, camera_motion=value)  # type: ignore[arg-type]
