"""The four UncertaintyTrack extensions on hand-built scenes where the answer is known."""

from __future__ import annotations

import dataclasses
from collections import defaultdict

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.config import ByteTrackConfig, OCSORTConfig, UncertaintyConfig
from utrack_core.ellipse import CHI2_2DOF_95, gaussian_entropy
from utrack_core.presets import PAPER_THRESHOLDS, baseline, uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack

from ..conftest import shared_path

BOX = np.array([100.0, 100.0, 150.0, 250.0])  # w = 50, h = 150
# x-variance whose 95 % semi-axis is 14.9 px < tau2 * w = 15 px, so it passes both filters
VX = 14.9**2 / CHI2_2DOF_95
PRECISE = np.diag([VX, 1.0, VX, 1.0])


def one(box, score, cov):
    return Detections(boxes=[box], scores=[score], covariances=[cov])


def shifted(dx):
    return BOX + np.array([dx, 0.0, dx, 0.0])


def ut_bytetrack(**changes):
    cfg = uncertaintytrack("bytetrack", "mot17")
    return ByteTrack(
        dataclasses.replace(cfg, uncertainty=dataclasses.replace(cfg.uncertainty, **changes))
    )


def ut_ocsort(**changes):
    cfg = uncertaintytrack("ocsort", "mot17")
    return OCSORT(
        dataclasses.replace(cfg, uncertainty=dataclasses.replace(cfg.uncertainty, **changes))
    )


# ------------------------------------------------------------ 2. ellipse filtering


def test_huge_covariance_detection_is_dropped_before_birth():
    huge = np.eye(4) * 1e4  # semi-axes 245 px >> tau * w
    far = shifted(400)
    d = Detections(boxes=[BOX, far], scores=[0.9, 0.9], covariances=[PRECISE, huge])
    assert ut_bytetrack().update(d).ids.tolist() == [1]  # tau1 on the empty tracker
    assert sorted(ByteTrack().update(d).ids.tolist()) == [1, 2]  # baseline keeps both
    # on a running tracker the huge one fails tau2 and starts no track
    t = ut_bytetrack()
    t.update(one(BOX, 0.9, PRECISE))
    t.update(d)
    assert t.num_tracks == 1


def test_huge_covariance_low_score_detection_does_not_update_a_track():
    huge = np.eye(4) * 1e4
    t, b = ut_bytetrack(), ByteTrack()
    for tr in (t, b):
        tr.update(one(BOX, 0.9, PRECISE))
    assert len(b.update(one(BOX, 0.3, huge))) == 1  # baseline: second round matches it
    assert len(t.update(one(BOX, 0.3, huge))) == 0  # UT: tau1 removed it from the low set


def test_ocsort_tau1_filters_every_detection():
    huge = np.eye(4) * 1e4
    t = ut_ocsort()
    t.update(one(BOX, 0.9, huge))
    assert t.num_tracks == 0
    t.update(one(BOX, 0.9, PRECISE))
    assert t.num_tracks == 1


# ------------------------------------------------------------ 3. relaxation


@pytest.mark.parametrize("make", [ut_bytetrack, ut_ocsort])
def test_relaxation_matches_what_the_earlier_stages_miss(make):
    # IoU(BOX, shifted 40) = 10/90 = 0.11: too small for IoU*score >= 0.1 (ByteTrack) or
    # IoU >= 0.3 (OC-SORT). Enlarged by 14.9 px per side: GIoU = (80-40)/(80+40) ~ 0.33 >= 0.3.
    t = make()
    b = ByteTrack() if make is ut_bytetrack else OCSORT()
    for tr in (t, b):
        for _ in range(4):
            tr.update(one(BOX, 0.8, PRECISE))
    got = t.update(one(shifted(40), 0.8, PRECISE))
    base = b.update(one(shifted(40), 0.8, PRECISE))
    assert t.num_tracks == 1 and got.ids.tolist() == [1]
    assert b.num_tracks == 2 and 1 not in base.ids.tolist()
    # the relaxed match updated the track with the original (not enlarged) box
    np.testing.assert_allclose(got.boxes[0, [1, 3]], [100.0, 250.0], atol=5.0)


def test_relaxation_updates_with_the_original_detection_box():
    t = ut_ocsort()
    for _ in range(4):
        t.update(one(BOX, 0.8, PRECISE))
    out = t.update(one(shifted(40), 0.8, PRECISE))
    np.testing.assert_array_equal(out.boxes[0], shifted(40))  # OC-SORT reports the observation


def test_relaxation_without_covariances_is_a_plain_giou_stage():
    # no covariances: nothing is enlarged; GIoU of the raw boxes (10/90 = 0.11) fails 0.3
    t = ut_bytetrack()
    for _ in range(4):
        t.update(Detections(boxes=[BOX], scores=[0.8]))
    t.update(Detections(boxes=[shifted(40)], scores=[0.8]))
    assert t.num_tracks == 2
    # low-score detections never start tracks, with or without the extensions
    t2 = ut_bytetrack()
    for _ in range(4):
        t2.update(Detections(boxes=[BOX], scores=[0.15]))
    assert t2.num_tracks == 0  # low scores never start tracks


# ------------------------------------------------------------ 4. entropy-greedy


def _competition(greedy_matching, greedy_order="entropy", swap=False):
    # A: shift 38, better GIoU, higher entropy. B: shift 42, x1-x2 correlated -> lower entropy.
    cov_a = PRECISE.copy()
    cov_b = PRECISE.copy()
    cov_b[0, 2] = cov_b[2, 0] = 0.9 * VX
    assert gaussian_entropy(np.stack([cov_b]))[0] < gaussian_entropy(np.stack([cov_a]))[0]
    t = ut_bytetrack(greedy_matching=greedy_matching, greedy_order=greedy_order)
    for _ in range(4):
        t.update(one(BOX, 0.7, PRECISE))
    boxes = [shifted(38), shifted(42)]
    covs = [cov_a, cov_b]
    if swap:
        boxes, covs = boxes[::-1], covs[::-1]
    # A at 0.65: with the +1-pixel IoU of the reference, 13/89 * 0.65 < 0.1 misses stage 1
    scores = [0.65, 0.7][::-1] if swap else [0.65, 0.7]
    out = t.update(Detections(boxes=boxes, scores=scores, covariances=covs))
    row = out.ids.tolist().index(1)
    return int(out.detection_index[row]), swap


def test_greedy_takes_the_lower_entropy_detection_first():
    idx, _ = _competition(True)
    assert idx == 1  # B (lower entropy) wins though A has the lower cost
    idx, _ = _competition(True, swap=True)
    assert idx == 0  # order of the input does not matter


def test_hungarian_and_input_order_take_the_cheaper_detection():
    assert _competition(False)[0] == 0  # Hungarian: A, the lower relaxed cost
    assert _competition(True, greedy_order="input")[0] == 0  # released order: first in input


# ------------------------------------------------------------ 1. covariance-aware KF


@pytest.mark.parametrize("make", [ut_bytetrack, ut_ocsort])
def test_noisy_detection_moves_the_state_less(make):
    moved = {}
    for name, scale in (("precise", 0.01), ("noisy", 1e4)):
        t = make(ellipse_filter=False, relaxation=False)
        for _ in range(5):
            t.update(one(BOX, 0.9, PRECISE))
        before = t._store.mean[0, :2].copy()
        t.update(one(BOX + np.array([6.0, 0, 6.0, 0]), 0.9, np.eye(4) * scale))
        moved[name] = abs(t._store.mean[0, 0] - before[0])
    assert moved["noisy"] < 0.5 * moved["precise"]


def test_released_noise_mode_runs_and_differs_from_jacobian():
    out = {}
    for mode in ("jacobian", "released"):
        t = ut_bytetrack(measurement_noise=mode, ellipse_filter=False, relaxation=False)
        for k in range(5):
            t.update(one(BOX + k, 0.9, PRECISE))
        out[mode] = t._store.cov[0].copy()
    assert not np.allclose(out["jacobian"], out["released"])


# ------------------------------------------------------------ gating, presets, parity


def test_mahalanobis_gate_forbids_far_pairs():
    cfg = dataclasses.replace(
        ByteTrackConfig(), uncertainty=UncertaintyConfig(mahalanobis_gate=1e-9)
    )
    t = ByteTrack(cfg)
    t.update(one(BOX, 0.9, PRECISE))
    # stage 1 forbidden: track 1 is lost; the new track is the younger duplicate and dropped
    assert len(t.update(one(BOX + 2, 0.9, PRECISE))) == 0
    t = ByteTrack(dataclasses.replace(cfg, uncertainty=UncertaintyConfig(mahalanobis_gate=9.49)))
    t.update(one(BOX, 0.9, PRECISE))
    assert t.update(one(BOX + 2, 0.9, PRECISE)).ids.tolist() == [1]


def test_presets_have_the_paper_thresholds():
    for (tracker, dataset), (tau1, tau2) in PAPER_THRESHOLDS.items():
        cfg = uncertaintytrack(tracker, dataset)
        assert (cfg.uncertainty.tau1, cfg.uncertainty.tau2) == (tau1, tau2)
        assert cfg.uncertainty.measurement_noise == "jacobian"
        assert cfg.uncertainty.greedy_order == "entropy"
        assert cfg.class_aware == (dataset == "bdd100k")
    rel = uncertaintytrack("ocsort", "mot17", released=True).uncertainty
    assert rel.births_from_relaxed_boxes and not rel.relaxation and rel.relaxation_score_weighted
    assert rel.ellipse_rule == "released" and rel.greedy_order == "input"
    assert baseline("ocsort") == OCSORTConfig()


def _mot17_09_with_covariances():
    path = shared_path("reference", "parity", "MOT17-09_input_dets.txt")
    rows = np.loadtxt(path, delimiter=",", comments="#")
    rng = np.random.default_rng(7)
    by_frame = defaultdict(list)
    for r in rows:
        by_frame[int(r[0])].append(r)
    frames = []
    for f in range(1, max(by_frame) + 1):
        a = np.array(by_frame[f])
        w = a[:, 4] - a[:, 2]
        h = a[:, 5] - a[:, 3]
        # a size-proportional covariance with random correlation, scaled by (1 - score)
        scale = (0.05 + 0.3 * (1 - a[:, 6]))[:, None] * np.column_stack([w, h, w, h])
        L = rng.normal(size=(len(a), 4, 4)) * 0.2 + np.eye(4)
        covs = (L @ L.transpose(0, 2, 1)) * (scale[:, :, None] * scale[:, None, :])
        frames.append(Detections(boxes=a[:, 2:6], scores=a[:, 6], covariances=covs))
    return frames


@pytest.mark.parity
@pytest.mark.parametrize("tracker", ["bytetrack", "ocsort"])
def test_extensions_off_is_exactly_the_baseline_on_a_real_sequence(tracker):
    frames = _mot17_09_with_covariances()
    Tracker = ByteTrack if tracker == "bytetrack" else OCSORT
    base = Tracker(baseline(tracker))
    off = uncertaintytrack(tracker)
    off = dataclasses.replace(off, uncertainty=UncertaintyConfig())  # every switch off
    ext_off = Tracker(off)
    plain = Tracker(baseline(tracker))
    full = Tracker(uncertaintytrack(tracker))
    differ = 0
    for d in frames:
        a = base.update(d)
        b = ext_off.update(d)
        c = plain.update(d.with_covariances(None))
        u = full.update(d)
        for other in (b, c):
            assert a.ids.tolist() == other.ids.tolist()
            np.testing.assert_array_equal(a.boxes, other.boxes)
            np.testing.assert_array_equal(a.scores, other.scores)
        differ += a.ids.tolist() != u.ids.tolist()
    assert differ > 0  # the extensions do change the output on real data


@pytest.mark.parametrize("tracker", ["bytetrack", "ocsort"])
def test_extensions_degrade_gracefully_without_covariances(tracker):
    frames = [d.with_covariances(None) for d in _mot17_09_with_covariances()[:80]]
    Tracker = ByteTrack if tracker == "bytetrack" else OCSORT
    cfg = uncertaintytrack(tracker)
    no_relax = dataclasses.replace(
        cfg, uncertainty=dataclasses.replace(cfg.uncertainty, relaxation=False)
    )
    a, b = Tracker(baseline(tracker)), Tracker(no_relax)
    full = Tracker(cfg)
    for d in frames:
        x, y = a.update(d), b.update(d)
        assert x.ids.tolist() == y.ids.tolist()  # KF, filter and greedy order fall back exactly
        z = full.update(d)
        assert np.isfinite(z.boxes).all()


def test_released_ocsort_births_from_relaxed_boxes():
    t = OCSORT(uncertaintytrack("ocsort", "mot17", released=True))
    out = t.update(one(BOX, 0.9, PRECISE))
    # the new track's KF state is the enlarged box: 14.9 px wider on each side
    assert out.boxes[0, 2] - out.boxes[0, 0] == pytest.approx(50 + 2 * 14.9, abs=1e-6)
