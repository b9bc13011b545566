"""The occlusion mechanisms (issue #27 part 2, docs/occlusion.md) on hand-built scenes."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.config import UncertaintyConfig
from utrack_core.costs import CHI2_4DOF_95
from utrack_core.errors import UtrackError
from utrack_core.presets import baseline, uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack

BOX = np.array([100.0, 100.0, 150.0, 250.0])  # w = 50, h = 150: the occluded person
FAR = np.array([600.0, 100.0, 650.0, 250.0])  # a second person, always visible


def tracker(kind: str, **unc: Any) -> ByteTrack | OCSORT:
    cfg = dataclasses.replace(baseline(kind), uncertainty=UncertaintyConfig(**unc))  # type: ignore[call-overload]
    if kind == "ocsort":
        return OCSORT(dataclasses.replace(cfg, min_hits=1))
    return ByteTrack(cfg)


def frame(*boxes: np.ndarray) -> Detections:
    return Detections(boxes=np.array(boxes), scores=np.full(len(boxes), 0.9))


def occlusion_ids(tr: ByteTrack | OCSORT, n_occluded: int, dx: float) -> list[int]:
    """Ids output two frames after a still person reappears `dx` px right of where it hid.

    The person is seen on 10 frames, hidden for `n_occluded` (the other person stays in
    view, so the frames are not empty), then seen twice at the new place.
    """
    for _ in range(10):
        tr.update(frame(BOX, FAR))
    for _ in range(n_occluded):
        tr.update(frame(FAR))
    back = BOX + np.array([dx, 0.0, dx, 0.0])
    tr.update(frame(back, FAR))
    return sorted(tr.update(frame(back, FAR)).ids.tolist())


# ------------------------------------------------------------ re-find stage


@pytest.mark.parametrize("n_occluded", [3, 8, 15])
def test_bytetrack_refinds_an_occluded_track_with_its_own_id(n_occluded: int) -> None:
    # 50 px: IoU 0 with the prediction, so BYTE's IoU rounds cannot re-find it
    assert occlusion_ids(tracker("bytetrack"), n_occluded, 50.0) == [2, 3]  # a new id
    refind = tracker("bytetrack", refind_gate=CHI2_4DOF_95)
    assert occlusion_ids(refind, n_occluded, 50.0) == [1, 2]


def test_refind_gate_still_rejects_what_lies_outside_the_ellipse() -> None:
    # 3 frames hidden: 80 px is beyond the grown covariance's 95 % gate
    refind = tracker("bytetrack", refind_gate=CHI2_4DOF_95)
    assert occlusion_ids(refind, 3, 80.0) == [2, 3]


def test_ocsort_refind_needs_a_covariance_in_pixels() -> None:
    # SORT's filter (R = 1 px^2) grows its P slowly: 30 px is re-found only after long
    assert occlusion_ids(tracker("ocsort", refind_gate=CHI2_4DOF_95), 8, 30.0) == [2, 3]
    assert occlusion_ids(tracker("ocsort", refind_gate=CHI2_4DOF_95), 25, 30.0) == [1, 2]
    assert occlusion_ids(tracker("ocsort"), 25, 30.0) == [2, 3]
    # ByteTrack's motion model in OC-SORT: re-found after 8 frames as in ByteTrack
    xyah = {"ocsort_motion_noise": "xyah"}
    assert occlusion_ids(tracker("ocsort", **xyah), 8, 30.0) == [2, 3]
    assert occlusion_ids(tracker("ocsort", refind_gate=CHI2_4DOF_95, **xyah), 8, 30.0) == [1, 2]


# ------------------------------------------------------------ birth hold-back


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_a_birth_inside_a_live_tracks_ellipse_is_held_back(kind: str) -> None:
    # A duplicate box, inside the ellipse: SORT's covariance (R = 1 px^2) is much tighter
    shift = 8.0 if kind == "bytetrack" else 1.5
    dup = BOX + np.array([shift, 0.0, shift, 0.0])
    plain, held = tracker(kind), tracker(kind, birth_suppression_gate=CHI2_4DOF_95)
    for tr in (plain, held):
        for _ in range(5):
            tr.update(frame(BOX, FAR))
    for _ in range(3):
        out_plain = plain.update(frame(BOX, FAR, dup))
        out_held = held.update(frame(BOX, FAR, dup))
    assert sorted(out_plain.ids.tolist()) == [1, 2, 3]  # the duplicate became a track
    assert sorted(out_held.ids.tolist()) == [1, 2]
    assert held.num_tracks == 2
    # away from every track the same detection is born as usual
    away = BOX + np.array([250.0, 0.0, 250.0, 0.0])
    held.update(frame(BOX, FAR, away))
    assert sorted(held.update(frame(BOX, FAR, away)).ids.tolist()) == [1, 2, 3]


def test_a_reappearing_person_is_not_reborn_inside_a_lost_tracks_ellipse() -> None:
    # Hidden 8 frames, back 50 px away: no IoU round re-finds it, and no new id is started
    held = tracker("bytetrack", birth_suppression_gate=CHI2_4DOF_95)
    assert occlusion_ids(held, 8, 50.0) == [2]


# ------------------------------------------------------------ off by default


def random_scene(seed: int = 0, frames: int = 40) -> list[Detections]:
    rng = np.random.default_rng(seed)
    start = rng.uniform(0, 800, (12, 2))
    vel = rng.normal(0, 3, (12, 2))
    out = []
    for f in range(frames):
        xy = start + f * vel
        keep = rng.random(12) > 0.25  # frequent misses: lost tracks, re-finds, births
        b = np.concatenate([xy, xy + np.array([40.0, 120.0])], axis=1)[keep]
        b += rng.normal(0, 2, b.shape)
        cov = np.tile(np.eye(4) * 9.0, (len(b), 1, 1))
        out.append(Detections(boxes=b, scores=rng.uniform(0.2, 1.0, len(b)), covariances=cov))
    return out


def test_new_fields_default_off() -> None:
    unc = UncertaintyConfig()
    assert (unc.refind_gate, unc.birth_suppression_gate) == (None, None)
    assert not unc.any_enabled
    assert UncertaintyConfig(refind_gate=9.0).any_enabled
    assert UncertaintyConfig(birth_suppression_gate=9.0).any_enabled
    assert uncertaintytrack("bytetrack", variant="calibrated").uncertainty.refind_gate is None
    # the calibrated OC-SORT re-finds since session 17, with SORT's own R
    oc = uncertaintytrack("ocsort", variant="calibrated").uncertainty
    assert (oc.refind_gate, oc.birth_suppression_gate, oc.gate_noise) == (
        CHI2_4DOF_95, None, "tracker")


def _with_covariances(dets: Detections, k: float) -> Detections:
    """`dets` with diagonal covariances of relative size 0.05 times sqrt(k)."""
    w = dets.boxes[:, 2] - dets.boxes[:, 0]
    h = dets.boxes[:, 3] - dets.boxes[:, 1]
    var = k * 0.05**2 * np.stack([w * w, h * h, w * w, h * h], axis=1)
    covs = np.zeros((len(dets), 4, 4))
    covs[:, np.arange(4), np.arange(4)] = var
    return dets.with_covariances(covs)


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_gate_noise_tracker_ignores_the_covariances_absolute_scale(kind: str) -> None:
    # gate_noise="tracker": the gates add the tracker's own R, so multiplying every
    # covariance by a constant changes nothing; with the detector's R (the default) it does.
    def run(gate_noise: str, k: float) -> list[list[int]]:
        tr = tracker(kind, refind_gate=CHI2_4DOF_95, birth_suppression_gate=CHI2_4DOF_95,
                     gate_noise=gate_noise)
        return [tr.update(_with_covariances(d, k)).ids.tolist() for d in random_scene()]

    assert run("tracker", 1 / 16) == run("tracker", 1.0) == run("tracker", 64.0)
    plain = tracker(kind, refind_gate=CHI2_4DOF_95, birth_suppression_gate=CHI2_4DOF_95)
    without = [plain.update(Detections(boxes=d.boxes, scores=d.scores)).ids.tolist()
               for d in random_scene()]  # no covariances: the tracker's R
    assert run("tracker", 1.0) == without  # the tracker's R, as without covariances
    assert run("detector", 1 / 16) != run("detector", 64.0)


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_inert_values_leave_the_outputs_bit_for_bit(kind: str) -> None:
    # Gates no pair passes run every hook and change nothing.
    plain = tracker(kind)
    inert = tracker(kind, refind_gate=1e-12, birth_suppression_gate=1e-12)
    live = tracker(kind, refind_gate=CHI2_4DOF_95, birth_suppression_gate=CHI2_4DOF_95)
    differs = False
    for d in random_scene():
        a, b, c = plain.update(d), inert.update(d), live.update(d)
        np.testing.assert_array_equal(a.ids, b.ids)
        np.testing.assert_array_equal(a.boxes, b.boxes)
        differs |= a.ids.tolist() != c.ids.tolist()
    assert differs  # the scene does exercise the mechanisms


# ------------------------------------------------------------ validation


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"refind_gate": 0.0}, "refind_gate must be a finite positive number or None, got 0.0"),
        ({"refind_gate": float("inf")}, "refind_gate must be a finite positive number"),
        ({"birth_suppression_gate": "9"}, "birth_suppression_gate must be a finite positive"),
        ({"gate_noise": "det"}, "gate_noise must be 'detector' or 'tracker', got 'det'"),
    ],
)
def test_bad_values_are_refused_with_the_field_named(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(UtrackError) as err:
        UncertaintyConfig(**kwargs)
    assert message in str(err.value)


def test_the_calibrated_ocsort_preset_does_not_depend_on_the_covariances_scale() -> None:
    # Its birth gate compares each box's spread with the running mean of the others', its
    # filter is SORT's and its occlusion gates add SORT's R: a common factor cancels.
    rng = np.random.default_rng(4)
    scene = [d.with_covariances(d.covariances * np.exp(rng.uniform(-3, 3, len(d)))[:, None, None])
             for d in random_scene(seed=2)]  # relative spreads that vary, so the gate fires
    tentative = 0

    def run(k: float) -> list[tuple[list[int], list[list[float]]]]:
        nonlocal tentative
        tr = OCSORT(uncertaintytrack("ocsort", variant="calibrated"))
        out = []
        for d in scene:
            out.append(tr.update(d.with_covariances(d.covariances * k)))
            tentative += int(tr._store.tentative.sum())
        return [(o.ids.tolist(), o.boxes.tolist()) for o in out]

    base = run(1.0)
    assert tentative > 0  # the gate's tentative births are exercised
    assert run(1 / 16) == base == run(64.0)
    plain = OCSORT(baseline("ocsort"))
    assert [plain.update(d).ids.tolist() for d in scene] != [ids for ids, _ in base]
