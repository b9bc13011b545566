"""The calibrated UncertaintyTrack mechanisms on hand-built scenes, and the tau2 births fix."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.boxes import convert_boxes
from utrack_core.config import UncertaintyConfig
from utrack_core.ellipse import CHI2_2DOF_95
from utrack_core.errors import UtrackError
from utrack_core.kalman import Gaussian, XYAHMotionModel, detection_measurement_noise
from utrack_core.presets import CALIBRATED_BIRTH_MAX_UNCERTAINTY, baseline, uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack
from utrack_core.trackers._relative import (
    RATIO_RANGE,
    UncertaintyReference,
    noise_factor,
    relative_uncertainty,
)

BOX = np.array([100.0, 100.0, 150.0, 250.0])  # w = 50, h = 150


def cov_rel(u: float, box: np.ndarray = BOX) -> np.ndarray:
    """Diagonal covariance whose relative uncertainty is exactly `u`."""
    w, h = box[2] - box[0], box[3] - box[1]
    return np.diag([(u * w) ** 2, (u * h) ** 2, (u * w) ** 2, (u * h) ** 2])


def at(dx: float, dy: float = 0.0) -> np.ndarray:
    return BOX + np.array([dx, dy, dx, dy])


def dets(boxes, scores, covs) -> Detections:
    return Detections(boxes=np.asarray(boxes, float), scores=scores, covariances=covs)


def tracker(kind: str, **unc) -> ByteTrack | OCSORT:
    base = baseline(kind)  # type: ignore[call-overload]
    cfg = dataclasses.replace(base, uncertainty=UncertaintyConfig(**unc))
    if kind == "ocsort":
        cfg = dataclasses.replace(cfg, min_hits=1)
        return OCSORT(cfg)
    return ByteTrack(cfg)


# ------------------------------------------------------------ relative uncertainty


def test_relative_uncertainty_is_the_rms_corner_std_in_box_units():
    boxes = np.array([BOX, [0.0, 0.0, 10.0, 40.0]])
    covs = np.stack([cov_rel(0.05), np.diag([1.0, 16.0, 4.0, 64.0])])
    u = relative_uncertainty(boxes, covs)
    expected = np.sqrt(np.mean([1 / 100, 16 / 1600, 4 / 100, 64 / 1600]))
    np.testing.assert_allclose(u, [0.05, expected], rtol=1e-12)
    assert relative_uncertainty(np.zeros((0, 4)), np.zeros((0, 4, 4))).shape == (0,)


def test_reference_is_a_causal_geometric_mean_of_the_masked_detections():
    ref = UncertaintyReference()
    u = np.array([0.02, 0.08, 1.0])
    r1 = ref.ratios(u, np.array([True, True, False]))
    np.testing.assert_allclose(r1, u / 0.04)  # geometric mean of 0.02 and 0.08
    r2 = ref.ratios(np.array([0.04]), np.array([False]))  # nothing new enters
    np.testing.assert_allclose(r2, [1.0])
    ref.reset()
    np.testing.assert_allclose(ref.ratios(u, np.zeros(3, bool)), np.ones(3))  # no reference
    # zero covariance (u = 0) does not enter the reference
    np.testing.assert_allclose(ref.ratios(np.array([0.0, 0.1]), np.ones(2, bool)), [0.0, 1.0])


def test_noise_factor_is_clipped_squared_ratio():
    np.testing.assert_allclose(
        noise_factor(np.array([0.01, 1.0, 2.0, 100.0])),
        [RATIO_RANGE[0] ** 2, 1.0, 4.0, RATIO_RANGE[1] ** 2],
    )


# ------------------------------------------------------------ birth gate


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_uncertain_detection_updates_a_track_but_does_not_start_one(kind):
    t = tracker(kind, birth_max_uncertainty=2.0)
    t.update(dets([BOX], [0.9], [cov_rel(0.03)]))
    assert t.num_tracks == 1
    # far away and 3x as uncertain as the reference: no new track
    far = at(600)
    out = t.update(dets([at(2), far], [0.9, 0.9], [cov_rel(0.03), cov_rel(0.09, far)]))
    assert t.num_tracks == 1 and out.detection_index.tolist() == [0]
    # the same uncertain detection where the track is: it updates the track
    out = t.update(dets([at(4)], [0.9], [cov_rel(0.09)]))
    assert out.detection_index.tolist() == [0] and out.ids.tolist() == [1]
    # without the gate both are born
    b = tracker(kind)
    b.update(dets([BOX], [0.9], [cov_rel(0.03)]))
    b.update(dets([at(2), far], [0.9, 0.9], [cov_rel(0.03), cov_rel(0.09, far)]))
    assert b.num_tracks == 2


# ------------------------------------------------------------ relaxation options


def _lose_track(kind: str, **unc):
    """A track observed at BOX, then missing for `gap` frames."""
    t = tracker(kind, measurement_noise="fixed", relaxation=True, greedy_matching=True, **unc)
    for _ in range(3):
        t.update(dets([BOX], [0.9], [cov_rel(0.05)]))
    return t


def _no_iou_box() -> np.ndarray:
    # IoU with BOX is 0 (no association); enlarged by a wide covariance, GIoU > 0.
    return at(52)


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_relaxation_high_only_ignores_low_score_detections(kind):
    for which, expected in (("all", 1), ("high", 0)):
        t = _lose_track(kind, relaxation_detections=which)
        t.update(Detections.empty())  # the track is lost: BYTE's low-score round skips it
        out = t.update(dets([at(20)], [0.3], [cov_rel(0.05, at(20))]))
        if kind == "bytetrack":
            assert len(out) == expected, which
        else:  # OC-SORT needs use_byte for low-score detections in relaxation
            assert len(out) == 0


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_relaxation_max_age_skips_stale_tracks(kind):
    wide = cov_rel(0.25)
    for max_age, expected_ids in ((None, [1]), (2, None)):
        t = _lose_track(kind, relaxation_max_age=max_age, relaxation_min_giou=0.0)
        for _ in range(4):
            t.update(Detections.empty())
        out = t.update(dets([_no_iou_box()], [0.9], [wide]))
        if expected_ids is None:
            assert 1 not in out.ids.tolist()  # a new track (or nothing) instead
        else:
            assert out.ids.tolist() == expected_ids


def test_relaxation_from_prediction_follows_the_motion():
    """A walker lost for three frames reappears where it walked to, far from its last box."""
    step = 12.0
    results = {}
    for box_from in ("observation", "prediction"):
        t = tracker("bytetrack", measurement_noise="fixed", relaxation=True,
                    greedy_matching=True, relaxation_track_box=box_from,
                    relaxation_min_giou=0.0)
        for i in range(12):
            t.update(dets([at(step * i)], [0.9], [cov_rel(0.02, at(step * i))]))
        for _ in range(3):
            t.update(Detections.empty())
        # 15 frames after the start: predicted x1 ~ 100 + 15 * 12 = 280; last obs x1 = 232
        target = at(step * 15 + 40)  # no IoU with the prediction either
        out = t.update(dets([target], [0.9], [cov_rel(0.01, target)]))
        results[box_from] = out.ids.tolist()
    assert results["prediction"] == [1]
    assert results["observation"] != [1]


# ------------------------------------------------------------ noise modes


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_scaled_noise_moves_the_state_less_for_uncertain_detections(kind):
    moved = {}
    for u in (0.02, 0.2):
        t = tracker(kind, measurement_noise="scaled")
        for _ in range(5):  # the reference settles at 0.02 (the confident detections)
            t.update(dets([BOX], [0.9], [cov_rel(0.02)]))
        # the shifted detection is also high-score: it enters the reference, so compare
        # the two runs rather than an absolute gain
        t.update(dets([at(10)], [0.95], [cov_rel(u)]))
        mean = t._store.mean[0]
        moved[u] = float(mean[0] - (BOX[0] + BOX[2]) / 2)
    assert 0 < moved[0.2] < moved[0.02]


# ------------------------------------------------------------ tau2 on an empty tracker


@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_births_on_an_empty_tracker_pass_tau1_alone(kind):
    """SPEC 2: tau2 filters what is left after association; an empty tracker associated nothing."""
    cfg = uncertaintytrack(kind, "mot17")  # type: ignore[call-overload]
    tau1, tau2 = cfg.uncertainty.tau1, cfg.uncertainty.tau2
    # x semi-axis halfway between tau2 * w and tau1 * w: passes tau1, fails tau2
    w = BOX[2] - BOX[0]
    vx = (0.5 * (tau1 + tau2) * w) ** 2 / CHI2_2DOF_95
    mid = np.diag([vx, 1.0, vx, 1.0])
    t = ByteTrack(cfg) if kind == "bytetrack" else OCSORT(cfg)
    t.update(dets([BOX], [0.9], [mid]))
    assert t.num_tracks == 1
    # once tracks exist, the same kind of detection elsewhere fails tau2 and is dropped
    t.update(dets([BOX, at(600)], [0.9, 0.9], [np.diag([1.0, 1.0, 1.0, 1.0]), mid]))
    assert t.num_tracks == 1


# ------------------------------------------------------------ presets


def test_calibrated_presets():
    b = uncertaintytrack("bytetrack", variant="calibrated")
    assert b.uncertainty.measurement_noise == "jacobian"
    assert not b.uncertainty.ellipse_filter
    assert not b.uncertainty.relaxation
    assert b.uncertainty.birth_max_uncertainty == CALIBRATED_BIRTH_MAX_UNCERTAINTY["bytetrack"]
    assert b.uncertainty.covariance_scale == "guarded"  # session 19 (see test_selfcal.py)
    o = uncertaintytrack("ocsort", variant="calibrated")
    assert o.uncertainty.measurement_noise == "fixed"
    assert o.uncertainty.birth_max_uncertainty == CALIBRATED_BIRTH_MAX_UNCERTAINTY["ocsort"]
    # everything but the uncertainty block is the baseline's
    assert dataclasses.replace(o, uncertainty=UncertaintyConfig()) == baseline("ocsort")
    assert uncertaintytrack("ocsort") == uncertaintytrack("ocsort", variant="paper")
    with pytest.raises(UtrackError, match="variant must be one of"):
        uncertaintytrack("ocsort", variant="tuned")  # type: ignore[call-overload]
    with pytest.raises(UtrackError, match="released=True"):
        uncertaintytrack("ocsort", variant="calibrated", released=True)


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"relaxation_detections": "low"}, "relaxation_detections must be 'all' or 'high'"),
        ({"relaxation_max_age": 0}, "relaxation_max_age must be an integer >= 1"),
        ({"relaxation_max_age": 2.5}, "relaxation_max_age must be an integer >= 1"),
        ({"relaxation_track_box": "kf"}, "relaxation_track_box must be 'observation' or"),
        ({"birth_max_uncertainty": -1.0}, "birth_max_uncertainty must be positive"),
        ({"birth_max_uncertainty": float("inf")}, "birth_max_uncertainty must be positive"),
        ({"ocsort_motion_noise": "rescaled"}, "ocsort_motion_noise must be 'sort' or 'xyah'"),
    ],
)
def test_new_fields_are_validated(kwargs, pattern):
    with pytest.raises(UtrackError, match=pattern):
        UncertaintyConfig(**kwargs)


# ------------------------------------------------------------ the birth gate


def _scene(i: int, uncertain: bool = True) -> Detections:
    """Frame `i`: four confident people (they hold the reference), and from frame 1 on
    one 3x as uncertain far away (its ratio to the reference stays above 2)."""
    boxes = [at(200 * k + 2 * i) for k in range(4)]
    covs = [cov_rel(0.03)] * 4
    if uncertain and i >= 1:
        boxes.append(at(1000 + i))
        covs.append(cov_rel(0.09))
    return dets(boxes, [0.9] * len(boxes), np.stack(covs))


def _reported(t: ByteTrack, n: int = 6) -> list[int]:
    """How many tracks are reported on each of frames 0..n-1."""
    return [len(t.update(_scene(i))) for i in range(n)]


def test_the_gate_refuses_an_uncertain_birth():
    # plain gate: the uncertain person never gets a track
    assert _reported(tracker("bytetrack", birth_max_uncertainty=2.0)) == [4] * 6
    # without the gate: born on frame 1, reported from frame 2 (one further match)
    assert _reported(tracker("bytetrack")) == [4, 4, 5, 5, 5, 5]


# ------------------------------------------------------------ OC-SORT in [cx, cy, a, h]


def _oc_xyah(**unc) -> OCSORT:
    t = tracker("ocsort", ocsort_motion_noise="xyah", **unc)
    assert isinstance(t, OCSORT)
    return t


@pytest.mark.parametrize("noise", ["fixed", "jacobian"])
def test_ocsort_xyah_filter_tracks_through_a_gap_with_oru(noise):
    t = _oc_xyah(measurement_noise=noise)
    for i in range(12):
        out = t.update(dets([at(5 * i)], [0.9], [cov_rel(0.03)]))
    assert out.ids.tolist() == [1]
    assert t._store.mean.shape == (1, 8)  # [cx, cy, a, h, vcx, vcy, va, vh]
    np.testing.assert_allclose(t._store.mean[0, 4], 5.0, atol=0.75)  # learned velocity
    for _ in range(3):
        assert len(t.update(Detections.empty())) == 0
    # re-found 4 frames later where constant velocity puts it: same id, ORU replayed
    out = t.update(dets([at(75)], [0.9], [cov_rel(0.03)]))
    assert out.ids.tolist() == [1]
    assert not t._store.frozen[0]
    assert out.covariances.shape == (1, 4, 4)
    np.testing.assert_allclose(t._store.mean[0, 4], 5.0, atol=0.75)


def test_ocsort_xyah_replay_equals_step_by_step_filtering():
    t = _oc_xyah(measurement_noise="jacobian")
    boxes = [at(5 * i) for i in range(4)]
    for b in boxes:
        t.update(dets([b], [0.9], [cov_rel(0.03)]))
    saved_mean, saved_cov = t._store.mean.copy(), t._store.cov.copy()  # posterior, frame 4
    t.update(Detections.empty())
    t.update(Detections.empty())
    new = at(30)
    t.update(dets([new], [0.9], [cov_rel(0.03)]))
    # by hand: predict into frame 5 (the saved prior), then virtual boxes of frames 5, 6
    # (linear in centre, width and height from frame 4's box to frame 7's), each followed
    # by a prediction, the last virtual box (frame 7 = the new one), then the real update.
    m = XYAHMotionModel()
    g = m.predict(Gaussian(saved_mean, saved_cov))
    R = detection_measurement_noise(new[None], cov_rel(0.03)[None], fmt="cxcyah")
    z1 = convert_boxes(boxes[-1][None], "xyxy", "cxcyah")[0]
    z2 = convert_boxes(new[None], "xyxy", "cxcyah")[0]
    w1, w2 = z1[2] * z1[3], z2[2] * z2[3]
    for step in (1, 2, 3):
        f = step / 3
        h = z1[3] + f * (z2[3] - z1[3])
        z = np.array([z1[0] + f * (z2[0] - z1[0]), z1[1] + f * (z2[1] - z1[1]),
                      (w1 + f * (w2 - w1)) / h, h])
        g = m.update(g, z[None], R)
        if step < 3:
            g = m.predict(g)
    g = m.update(g, z2[None], R)
    np.testing.assert_allclose(t._store.mean, g.mean, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(t._store.cov, g.cov, rtol=1e-9, atol=1e-9)


def test_ocsort_default_filter_is_unchanged_by_the_xyah_option():
    assert OCSORT(baseline("ocsort"))._store.mean.shape == (0, 7)
    assert UncertaintyConfig(ocsort_motion_noise="xyah").any_enabled


# ------------------------------------------------------------ measurement_noise_scale


def _posterior_shift(kind: str, scale: float, **unc) -> float:
    """How far (px) one update pulls the state's centre x towards a detection 10 px away."""
    t = tracker(kind, measurement_noise="jacobian", measurement_noise_scale=scale, **unc)
    for _ in range(3):
        t.update(dets([BOX], [0.9], [cov_rel(0.05)]))
    before = t._store.mean[0, 0]
    t.update(dets([at(10)], [0.9], [cov_rel(0.05)]))
    return float(t._store.mean[0, 0] - before)


@pytest.mark.parametrize(("kind", "unc"), [
    ("bytetrack", {}), ("ocsort", {}), ("ocsort", {"ocsort_motion_noise": "xyah"}),
])
def test_smaller_noise_scale_follows_the_detection_more(kind, unc):
    full = _posterior_shift(kind, 1.0, **unc)
    quarter = _posterior_shift(kind, 0.25, **unc)
    assert 0.0 < full < quarter <= 10.0 + 1e-9


def test_noise_scale_leaves_births_and_fixed_noise_alone():
    a = tracker("bytetrack", measurement_noise="jacobian", measurement_noise_scale=0.25)
    b = tracker("bytetrack", measurement_noise="jacobian")
    a.update(dets([BOX], [0.9], [cov_rel(0.05)]))
    b.update(dets([BOX], [0.9], [cov_rel(0.05)]))
    np.testing.assert_array_equal(a._store.cov, b._store.cov)  # P0 = the detection's S
    # without the detector's covariance in the filter the scale has nothing to scale
    c = tracker("ocsort", measurement_noise_scale=0.25)
    d = tracker("ocsort")
    for i in range(4):
        c.update(dets([at(3 * i)], [0.9], [cov_rel(0.05)]))
        d.update(dets([at(3 * i)], [0.9], [cov_rel(0.05)]))
    np.testing.assert_array_equal(c._store.mean, d._store.mean)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan"), "0.5", True])
def test_noise_scale_is_validated(bad):
    with pytest.raises(UtrackError, match="measurement_noise_scale must be a finite positive"):
        UncertaintyConfig(measurement_noise_scale=bad)
