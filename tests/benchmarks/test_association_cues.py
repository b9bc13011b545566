"""benchmarks/association_cues.py: the cues' definitions, and trackers that stay wired.

The measured rows (docs/occlusion.md "Association cues") come from the script's subclasses
of the library's trackers; these tests keep them honest if the trackers' internals move:
each cue is checked on a case whose answer is known by hand, and each is shown to leave the
outputs unchanged where the cue cannot tell the candidates apart.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.presets import baseline, uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack

from . import bench_module


def _bench() -> ModuleType:
    return bench_module("association_cues")


def test_height_iou_is_the_vertical_overlap_over_the_vertical_union() -> None:
    cues = _bench()
    track = np.array([[0.0, 0.0, 10.0, 20.0]])
    dets = np.array([[2.0, 0.0, 12.0, 20.0],    # same rows of pixels
                     [0.0, 4.0, 10.0, 24.0],    # 16 shared of 24
                     [50.0, 30.0, 60.0, 40.0]])  # no vertical overlap
    np.testing.assert_allclose(cues.height_iou(track, dets), [[1.0, 16.0 / 24.0, 0.0]])


def test_height_iou_within_lets_each_edge_move_by_its_standard_deviation() -> None:
    cues = _bench()
    track = np.array([[0.0, 0.0, 10.0, 20.0]])
    det = np.array([[0.0, 4.0, 10.0, 24.0]])  # 4 px low
    cov = np.diag([1.0, 4.0, 1.0, 4.0])[None]  # edges' std 2 px
    np.testing.assert_allclose(cues.height_iou_within(track, det, cov, 0.0),
                               cues.height_iou(track, det))
    np.testing.assert_allclose(cues.height_iou_within(track, det, cov, 1.0), [[18.0 / 22.0]])
    np.testing.assert_allclose(cues.height_iou_within(track, det, cov, 2.0), [[1.0]])
    np.testing.assert_allclose(cues.height_iou_within(track, det, cov, 5.0), [[1.0]])


def test_depth_levels_cut_near_to_far_as_sparsetrack() -> None:
    cues = _bench()
    # pseudo-depth -y2: -100, -90, -50, -10; step (90 + 1) / 3 = 30.33 from the nearest
    np.testing.assert_array_equal(cues.depth_levels(np.array([100.0, 90.0, 50.0, 10.0]), 3),
                                  [0, 0, 1, 2])
    np.testing.assert_array_equal(cues.depth_levels(np.array([7.0, 7.0]), 8), [0, 0])
    np.testing.assert_array_equal(cues.depth_levels(np.array([1.0, 90.0]), 1), [0, 0])


def _contest() -> list[Detections]:
    """A standing person, then two candidates: A shifted 2 px sideways (on the same rows),
    B 3 px down. B has the larger IoU (0.739 against 0.667; with ByteTrack's +1 px boxes
    0.750 against 0.692), A the larger IoU x HIoU (B's HIoU is 17 / 23)."""
    still = Detections(boxes=np.array([[100.0, 100.0, 110.0, 120.0]]), scores=np.array([0.9]))
    a = [102.0, 100.0, 112.0, 120.0]
    b = [100.0, 103.0, 110.0, 123.0]
    pair = Detections(boxes=np.array([b, a]), scores=np.array([0.9, 0.9]))
    return [still, still, still, pair]


def _kept_box(tracker) -> np.ndarray:  # type: ignore[no-untyped-def]
    for d in _contest():
        out = tracker.update(d)
    return out.boxes[out.ids == 1][0]


def test_hmiou_keeps_the_candidate_on_the_same_rows() -> None:
    cues = _bench()
    cfg = baseline("bytetrack")
    plain = _kept_box(ByteTrack(cfg))
    assert plain[1] > 100.5  # IoU alone follows B down
    for rank_only in (False, True):
        assert _kept_box(cues.HMIoUByteTrack(cfg, rank_only=rank_only))[1] < 100.01
    for setting in ("hmiou", "hmiou+tcm"):  # (one score for all: the combination as hmiou)
        make, context = cues.maker(setting)
        with context:
            assert _kept_box(make(baseline("ocsort")))[1] < 100.01
    assert _kept_box(cues.HybridCuesByteTrack(cfg))[1] < 100.01
    assert _kept_box(OCSORT(baseline("ocsort")))[1] > 100.5


def _walkers(frames: int = 30) -> list[Detections]:
    """People on one row of the image (equal vertical extents): HIoU is 1 for every pair,
    and the depth levels hold everybody in one level. Misses make lost tracks and births."""
    rng = np.random.default_rng(3)
    x0 = np.arange(8) * 35.0
    out = []
    for f in range(frames):
        x = x0 + f * rng.normal(2.0, 0.5, 8)
        keep = rng.random(8) > 0.2
        b = np.stack([x, np.full(8, 200.0), x + 40.0, np.full(8, 320.0)], axis=1)[keep]
        cov = np.tile(np.eye(4) * 4.0, (len(b), 1, 1))
        out.append(Detections(boxes=b, scores=rng.uniform(0.2, 1.0, len(b)), covariances=cov))
    return out


@pytest.mark.parametrize("setting", ["dcm-val", "dcm-test", "hmiou", "hmiou-rank", "hmiou-cov1"])
@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_a_cue_that_cannot_tell_leaves_the_outputs_unchanged(kind: str, setting: str) -> None:
    cues = _bench()
    for cfg in (baseline(kind), uncertaintytrack(kind, variant="paper")):
        make, context = cues.maker(setting)  # (a context runs once)
        if setting in cues.BYTETRACK_ONLY and kind == "ocsort":
            with pytest.raises(ValueError, match="ByteTrack only"):
                make(cfg)
            continue
        plain = ByteTrack(cfg) if kind == "bytetrack" else OCSORT(cfg)
        with context:
            cue = make(cfg)
            for d in _walkers():
                a, b = plain.update(d), cue.update(d)
                np.testing.assert_array_equal(a.ids, b.ids)
                np.testing.assert_array_equal(a.boxes, b.boxes)


def test_the_depth_cascade_matches_near_before_far() -> None:
    cues = _bench()
    cfg = baseline("bytetrack")
    # Two standing people, one behind the other (the far one 30 px higher), then one
    # detection between them that overlaps both; the near track is matched first and takes
    # it even though the far track's IoU with it is the larger.
    near0, far0 = [100.0, 200.0, 140.0, 320.0], [100.0, 170.0, 140.0, 290.0]
    first = Detections(boxes=np.array([near0, far0]), scores=np.array([0.9, 0.9]))
    between = Detections(boxes=np.array([[100.0, 176.0, 140.0, 296.0]]), scores=np.array([0.9]))
    plain, cascade = ByteTrack(cfg), cues.DepthCascadeByteTrack(cfg, (3, 3))
    for d in (first, first, first):
        plain.update(d)
        cascade.update(d)
    assert plain.update(between).ids.tolist() == [2]
    assert cascade.update(between).ids.tolist() == [1]


def test_continuation_hiou_measures_one_persons_consecutive_detections(tmp_path: Path) -> None:
    from utrack_core.io import write_detections

    cues = _bench()
    seq = tmp_path / "gt" / "SEQ" / "gt"
    seq.mkdir(parents=True)
    # one pedestrian (class 1) standing; an ignored row and a car (class 3) are left out
    rows = [f"{f},1,100,100,40,100,1,1,1.0" for f in (1, 2, 3)]
    rows += [f"{f},{pid},{x},100,40,100,{conf},{cls},1.0"
             for f in (2, 3) for pid, x, conf, cls in ((7, 500, 0, 1), (8, 800, 1, 3))]
    (seq / "gt.txt").write_text("\n".join(rows) + "\n")
    person = [[100.0, 100.0, 140.0, 200.0], [100.0, 102.0, 140.0, 202.0],
              [100.0, 102.0, 140.0, 202.0]]
    other = np.array([[500.0, 110.0, 540.0, 210.0], [800.0, 130.0, 840.0, 230.0]])
    frames = [(f, Detections(boxes=np.vstack([[b], other]), scores=np.array([s, 0.9, 0.9])))
              for f, b, s in zip((1, 2, 3), person, (0.9, 0.8, 0.75), strict=True)]
    (tmp_path / "dets").mkdir()
    write_detections(tmp_path / "dets" / "SEQ.txt", frames)
    out = cues.continuation_hiou({"names": ["SEQ"], "plain": tmp_path / "dets",
                                  "gt": tmp_path / "gt"})
    # frames 1 -> 2 and 2 -> 3 of the pedestrian only (the others' boxes overlap theirs)
    assert out["pairs"] == 2
    assert out["hiou_median"] == pytest.approx((98 / 102 + 1.0) / 2)  # 2 px down, then level
    assert out["score_change_median"] == pytest.approx((0.1 + 0.05) / 2)
    assert out["confusers"] == 0  # nobody else stands near the pedestrian


def test_the_score_kalman_is_hybrid_sorts_slow_smoother() -> None:
    cues = _bench()
    kf = cues.ScoreKalman()
    kf.grow(3)
    ids = np.array([1, 2])
    kf.initiate(ids, np.array([0.9, 0.8]))
    for _ in range(200):
        kf.predict(ids)
        kf.update(ids, np.array([0.9, 0.3]))
    assert kf.mean[1, 0] == pytest.approx(0.9)  # a constant score stays put
    assert kf.mean[2, 0] == pytest.approx(0.3, abs=1e-3)  # and a changed one is followed
    # Steady-state gain of the score: q / r = 0.01 gives K = 0.095 (scalar Riccati), and
    # one step from the steady state moves the estimate by that share of the innovation.
    before = kf.mean[2, 0]
    kf.predict(ids[1:])
    kf.update(ids[1:], np.array([before + 1.0]))
    assert kf.mean[2, 0] - before == pytest.approx(0.095, abs=0.003)


def _kept_after_pair(tracker, a: list[float], b: list[float]) -> np.ndarray:  # type: ignore[no-untyped-def]
    """Track id 1's box after three frames of one box of score 0.72, then B (score 0.97) and
    A (score 0.72)."""
    still = Detections(boxes=np.array([[100.0, 100.0, 110.0, 120.0]]), scores=np.array([0.72]))
    pair = Detections(boxes=np.array([b, a]), scores=np.array([0.97, 0.72]))
    for d in (still, still, still, pair):
        out = tracker.update(d)
    return out.boxes[out.ids == 1][0]


def test_tcm_prefers_the_detection_whose_score_continues_the_tracks() -> None:
    """ByteTrack: B 2 px left (IoU 0.692 with ByteTrack's +1 px boxes), A 1 px right (IoU
    0.833). The fused cost prefers B (1 - 0.692 * 0.97 = 0.328 < 1 - 0.833 * 0.72 = 0.400);
    the confidence term adds 0.6 * 0.25 to B's and keeps A."""
    cues = _bench()
    cfg = baseline("bytetrack")
    a, b = [101.0, 100.0, 111.0, 120.0], [98.0, 100.0, 108.0, 120.0]
    assert _kept_after_pair(ByteTrack(cfg), a, b)[0] < 100.0
    assert _kept_after_pair(cues.TCMByteTrack(cfg), a, b)[0] > 100.0
    # (all on the same rows: the height factor is 1 and the combination decides as TCM)
    assert _kept_after_pair(cues.HybridCuesByteTrack(cfg), a, b)[0] > 100.0


def test_tcm_on_ocsort_prefers_the_detection_whose_score_continues_the_tracks() -> None:
    """OC-SORT (no pixel offset): B 1 px left (IoU 0.818), A 2 px right (IoU 0.667): IoU
    takes B; the confidence term (weight 1) lowers B's to 0.818 - 0.25 = 0.568 and keeps A."""
    cues = _bench()
    cfg = baseline("ocsort")
    a, b = [102.0, 100.0, 112.0, 120.0], [99.0, 100.0, 109.0, 120.0]
    assert _kept_after_pair(OCSORT(cfg), a, b)[0] == 99.0
    assert _kept_after_pair(cues.TCMOCSORT(cfg), a, b)[0] == 102.0
    assert _kept_after_pair(cues.HybridCuesOCSORT(cfg), a, b)[0] == 102.0  # (same rows)


def test_tcm_on_ocsorts_byte_round_prefers_the_continued_low_score() -> None:
    """The BYTE round: a track last matched with 0.5 after 0.5 (predicted 0.5), then two
    low-score candidates, B (IoU 0.818, score 0.15) and A (IoU 0.667, score 0.5): IoU
    takes B; with the term, B's 0.818 - 0.35 falls below A's 0.667. (The MOT17 presets
    run without BYTE: ``use_byte=True`` here.)"""
    import dataclasses

    cues = _bench()
    cfg = dataclasses.replace(baseline("ocsort"), use_byte=True)
    high = Detections(boxes=np.array([[100.0, 100.0, 110.0, 120.0]]), scores=np.array([0.9]))
    low = Detections(boxes=np.array([[100.0, 100.0, 110.0, 120.0]]), scores=np.array([0.5]))
    a, b = [102.0, 100.0, 112.0, 120.0], [99.0, 100.0, 109.0, 120.0]
    pair = Detections(boxes=np.array([b, a]), scores=np.array([0.15, 0.5]))

    def last_box(tracker) -> np.ndarray:  # type: ignore[no-untyped-def]
        for d in (high, high, high, low, low, pair):
            tracker.update(d)
        return tracker._store.last_obs[0, :4]

    assert last_box(OCSORT(cfg))[0] == 99.0
    assert last_box(cues.TCMOCSORT(cfg))[0] == 102.0


@pytest.mark.parametrize("setting", ["tcm", "hmiou+tcm"])
@pytest.mark.parametrize("kind", ["bytetrack", "ocsort"])
def test_tcm_with_one_score_for_everybody_changes_nothing(kind: str, setting: str) -> None:
    # (_walkers stand on one row: the height factor cannot tell them apart either)
    cues = _bench()
    for cfg in (baseline(kind), uncertaintytrack(kind, variant="calibrated")):
        plain = ByteTrack(cfg) if kind == "bytetrack" else OCSORT(cfg)
        make, context = cues.maker(setting)
        with context:
            cue = make(cfg)
            for d in _walkers():
                d = Detections(boxes=d.boxes, scores=np.full(len(d), 0.85),
                               covariances=d.covariances)
                x, y = plain.update(d), cue.update(d)
                np.testing.assert_array_equal(x.ids, y.ids)
                np.testing.assert_array_equal(x.boxes, y.boxes)


def test_continuation_hiou_scores_the_cues_on_a_confuser(tmp_path: Path) -> None:
    """Two pedestrians side by side; in frame 2 the second one's detection overlaps the
    first one's frame-1 box (IoU 0.6), is level with it (HIoU 1 against the continuation's
    90 / 110) and has a closer score (0.88 against the continuation's 0.7, from 0.9)."""
    from utrack_core.io import write_detections

    cues = _bench()
    seq = tmp_path / "gt" / "SEQ" / "gt"
    seq.mkdir(parents=True)
    p1 = [[100, 100, 40, 100], [100, 110, 40, 100]]   # person 1 (x, y, w, h), frames 1-2
    p2 = [[300, 100, 40, 100], [110, 100, 40, 100]]   # person 2 walks next to person 1
    rows = [f"{f},{pid},{x},{y},{w},{h},1,1,1.0" for pid, track in ((1, p1), (2, p2))
            for f, (x, y, w, h) in zip((1, 2), track, strict=True)]
    (seq / "gt.txt").write_text("\n".join(rows) + "\n")

    def xyxy(b: list[int]) -> list[float]:
        return [b[0], b[1], b[0] + b[2], b[1] + b[3]]

    frames = [(1, Detections(boxes=np.array([xyxy(p1[0]), xyxy(p2[0])], dtype=float),
                             scores=np.array([0.9, 0.9]))),
              (2, Detections(boxes=np.array([xyxy(p1[1]), xyxy(p2[1])], dtype=float),
                             scores=np.array([0.7, 0.88])))]
    (tmp_path / "dets").mkdir()
    write_detections(tmp_path / "dets" / "SEQ.txt", frames)
    out = cues.continuation_hiou({"names": ["SEQ"], "plain": tmp_path / "dets",
                                  "gt": tmp_path / "gt"})
    assert out["pairs"] == 2 and out["confusers"] == 1
    assert out["hiou_right"] == 0.0 and out["score_right"] == 0.0


@pytest.mark.parametrize("setting", ["tcm", "hmiou+tcm"])
def test_tcm_on_ocsort_follows_tentative_tracks_that_compete(setting: str) -> None:
    """The calibrated OC-SORT's tentative track skips the first round only on the frame
    after its birth (session 18): once matched it competes, and the confidence term must
    cover it (the subclass raised on such a track). One score for everybody: no change."""
    cues = _bench()
    cfg = uncertaintytrack("ocsort", variant="calibrated")  # birth gate 1.5

    def cov(u: float, b: list[float]) -> np.ndarray:
        w, h = b[2] - b[0], b[3] - b[1]
        return np.diag([(u * w) ** 2, (u * h) ** 2, (u * w) ** 2, (u * h) ** 2])

    person, far = [100.0, 100.0, 150.0, 250.0], [700.0, 100.0, 750.0, 250.0]
    other = [400.0, 100.0, 450.0, 250.0]

    def at(b: list[float], i: int) -> list[float]:
        return [b[0] + 2 * i, b[1], b[2] + 2 * i, b[3]]

    # two uncertain boxes (3 x the reference) start tentative tracks one frame apart, so
    # a fresh one and one matched since its birth meet in the same frame
    frames = [([person], [0.03])] * 3 + [([person, at(far, 0)], [0.03, 0.09])] + [
        ([person, at(far, i), at(other, i)], [0.03, 0.09, 0.09]) for i in range(1, 6)
    ]
    plain = OCSORT(cfg)
    make, context = cues.maker(setting)
    with context:
        cue = make(cfg)
        competed = False
        for boxes, us in frames:
            covs = np.array([cov(u, b) for u, b in zip(us, boxes, strict=True)])
            d = Detections(boxes=np.array(boxes), scores=np.full(len(boxes), 0.85),
                           covariances=covs)
            s = plain._store
            competed |= bool((s.tentative & (s.hit_streak > 0)).any())
            x, y = plain.update(d), cue.update(d)
            np.testing.assert_array_equal(x.ids, y.ids)
            np.testing.assert_array_equal(x.boxes, y.boxes)
        assert competed  # a tentative track matched once took part in the first round
        assert sorted(x.ids.tolist()) == [1, 2, 3]  # both confirmed by their third match
