"""Issue #27: ``UncertaintyConfig.warp_uncertainty`` adds the warp's own error to each track.

Off (the default) nothing changes bit for bit, a covariance passed or not; on, a zero
covariance changes nothing bit for bit and a translation covariance ``v I`` widens every
track's centre covariance, so the posterior widens too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

from utrack_core import Detections, Tracks
from utrack_core.config import ByteTrackConfig, OCSORTConfig
from utrack_core.errors import UtrackError
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack

from .test_camera_motion import _stream

PAN = np.array([[1.0, 0.0, 3.0], [0.0, 1.0, -2.0]])
TRANSLATION_COV = np.diag([0.0, 0.0, 4.0, 4.0])  # 2 px per axis, nothing on (a, b)


def _run(tracker: ByteTrack | OCSORT, cov: np.ndarray | None) -> list[Tracks]:
    out = []
    for k, d in enumerate(_stream()):
        A = None if k == 0 else PAN
        out.append(tracker.update(d, camera_motion=A, camera_motion_covariance=cov))
    return out


def _same(a: list[Tracks], b: list[Tracks]) -> bool:
    return all(x.ids.tolist() == y.ids.tolist() and x.boxes.tobytes() == y.boxes.tobytes()
               and x.covariances.tobytes() == y.covariances.tobytes()
               for x, y in zip(a, b, strict=True))


NAMES = ["bytetrack", "ocsort", "ut-bytetrack", "ut-ocsort"]


def _with(name: str, on: bool) -> Callable[[], ByteTrack | OCSORT]:
    if name.endswith("bytetrack"):
        def make() -> ByteTrack | OCSORT:
            cfg = ByteTrackConfig() if name == "bytetrack" else uncertaintytrack("bytetrack")
            return ByteTrack(dataclasses.replace(
                cfg, uncertainty=dataclasses.replace(cfg.uncertainty, warp_uncertainty=on)))
        return make

    def make_oc() -> ByteTrack | OCSORT:
        cfg = OCSORTConfig() if name == "ocsort" else uncertaintytrack("ocsort")
        return OCSORT(dataclasses.replace(
            cfg, uncertainty=dataclasses.replace(cfg.uncertainty, warp_uncertainty=on)))
    return make_oc


@pytest.mark.parametrize("name", NAMES)
def test_off_ignores_the_covariance_bit_for_bit(name: str) -> None:
    assert _same(_run(_with(name, False)(), None), _run(_with(name, False)(), TRANSLATION_COV))


@pytest.mark.parametrize("name", NAMES)
def test_on_with_a_zero_covariance_is_bit_for_bit(name: str) -> None:
    assert _same(_run(_with(name, False)(), None), _run(_with(name, True)(), np.zeros((4, 4))))


@pytest.mark.parametrize("name", NAMES)
def test_on_widens_the_centre_covariance(name: str) -> None:
    off, on = _run(_with(name, False)(), None), _run(_with(name, True)(), TRANSLATION_COV)
    widened = 0
    for a, b in zip(off, on, strict=True):
        same = np.intersect1d(a.ids, b.ids)
        for i in same:
            ca = a.covariances[a.ids == i][0]
            cb = b.covariances[b.ids == i][0]
            # the centre x of an xyxy box is (x1 + x2) / 2: its variance must not shrink
            u = np.array([0.5, 0.0, 0.5, 0.0])
            assert u @ cb @ u >= u @ ca @ u - 1e-9
            widened += int(u @ cb @ u > u @ ca @ u + 1e-6)
    assert widened > 20


@pytest.mark.parametrize("name", ["bytetrack", "ocsort"])
def test_on_without_a_covariance_is_a_clear_error(name: str) -> None:
    tracker = _with(name, True)()
    frames = list(_stream(frames=3))
    tracker.update(frames[0])
    tracker.update(frames[1])  # no warp: nothing to add, no error
    with pytest.raises(UtrackError, match=r"warp_uncertainty needs update\(camera_motion_cov"):
        tracker.update(frames[2], camera_motion=PAN)


@pytest.mark.parametrize("bad", [np.eye(3), np.full((4, 4), np.nan), np.triu(np.ones((4, 4)))])
def test_bad_covariance_is_refused(bad: np.ndarray) -> None:
    tracker = _with("bytetrack", True)()
    frames = list(_stream(frames=2))
    tracker.update(frames[0])
    with pytest.raises(UtrackError, match=r"camera_motion_covariance must be a finite symmetric"):
        tracker.update(frames[1], camera_motion=PAN, camera_motion_covariance=bad)


def test_identity_warp_adds_nothing() -> None:
    # an identity warp is skipped, so its covariance is not added either (documented)
    d = Detections(boxes=np.array([[10.0, 10.0, 50.0, 90.0]]), scores=np.array([0.9]))
    a, b = _with("bytetrack", True)(), _with("bytetrack", False)()
    for _ in range(4):
        x = a.update(d, camera_motion=np.eye(2, 3), camera_motion_covariance=TRANSLATION_COV)
        y = b.update(d)
    assert x.covariances.tobytes() == y.covariances.tobytes()
