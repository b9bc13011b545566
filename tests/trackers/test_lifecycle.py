"""Track life cycle of ByteTrack and OC-SORT on hand-built scenes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.config import ByteTrackConfig, OCSORTConfig
from utrack_core.errors import UtrackError
from utrack_core.trackers import OCSORT, ByteTrack

BOX = np.array([100.0, 100.0, 150.0, 250.0])


def dets(*rows, labels=None):
    """Detections from (box, score) pairs."""
    if not rows:
        return Detections.empty()
    return Detections(boxes=[r[0] for r in rows], scores=[r[1] for r in rows], labels=labels)


def shifted(dx=0.0, dy=0.0):
    return BOX + np.array([dx, dy, dx, dy])


# ---------------------------------------------------------------- ByteTrack


def test_bytetrack_birth_threshold_and_first_frame_activation():
    t = ByteTrack()
    # 0.65 is high (> 0.6) but below det_thresh 0.7: no track; 0.7 is born and output at frame 1
    out = t.update(dets((BOX, 0.65), (shifted(300), 0.7)))
    assert out.ids.tolist() == [1]
    np.testing.assert_allclose(out.boxes[0], shifted(300))


def test_bytetrack_score_exactly_on_threshold_is_dropped():
    # reference: high is score > 0.6 and low is 0.1 < score < 0.6, so 0.6 is in neither set
    t = ByteTrack()
    t.update(dets((BOX, 0.9)))
    out = t.update(dets((BOX, 0.6)))
    assert len(out) == 0  # track not updated -> lost, not output


def test_bytetrack_new_track_needs_confirmation_after_frame_one():
    t = ByteTrack()
    t.update(dets((BOX, 0.9)))
    out = t.update(dets((BOX, 0.9), (shifted(400), 0.9)))
    assert out.ids.tolist() == [1]  # id 2 is born unconfirmed and not output yet
    out = t.update(dets((BOX, 0.9), (shifted(400), 0.9)))
    assert sorted(out.ids.tolist()) == [1, 2]


def test_bytetrack_unconfirmed_track_is_removed_and_its_id_not_reused():
    t = ByteTrack()
    t.update(dets((BOX, 0.9)))
    t.update(dets((BOX, 0.9), (shifted(400), 0.9)))  # id 2 unconfirmed
    t.update(dets((BOX, 0.9)))  # id 2 unmatched -> removed
    t.update(dets((BOX, 0.9), (shifted(400), 0.9)))  # new unconfirmed id 3
    out = t.update(dets((BOX, 0.9), (shifted(400), 0.9)))
    assert sorted(out.ids.tolist()) == [1, 3]


@pytest.mark.parametrize(("missing", "same_id"), [(30, True), (31, False)])
def test_bytetrack_lost_buffer_and_reactivation(missing, same_id):
    t = ByteTrack()
    for _ in range(5):
        t.update(dets((BOX, 0.9)))
    for _ in range(missing):
        assert len(t.update(Detections.empty())) == 0
    t.update(dets((BOX, 0.9)))
    out = t.update(dets((BOX, 0.9)))
    assert (out.ids.tolist() == [1]) is same_id


def test_bytetrack_buffer_scales_with_frame_rate():
    assert ByteTrackConfig(frame_rate=15).max_time_lost == 15
    assert ByteTrackConfig(frame_rate=60, track_buffer=30).max_time_lost == 60


def test_bytetrack_low_score_detection_keeps_a_tracked_track_alive():
    t = ByteTrack()
    t.update(dets((BOX, 0.9)))
    out = t.update(dets((BOX, 0.3)))  # second round (0.1 < s < 0.6) updates the track
    assert out.ids.tolist() == [1]
    assert out.scores.tolist() == [0.3]


def test_bytetrack_removes_the_younger_of_duplicate_tracked_and_lost_tracks():
    from utrack_core.trackers._store import TrackStore

    t = ByteTrack()
    t.update(dets((BOX, 0.9)))
    s = t._store
    # craft: row 0 tracked (age 9), row 1 lost (age 2) on the same box -> the lost one goes
    two = s.concat(s)
    two["start_frame"] = np.array([1, 8])
    two["end_frame"] = np.array([10, 10])
    two["id"] = np.array([1, 2])
    tracked, lost = t._remove_duplicates(two, np.array([0]), np.array([1]))
    assert tracked.tolist() == [0] and lost.tolist() == []
    # on a tie the tracked one goes
    two["start_frame"] = np.array([1, 1])
    tracked, lost = t._remove_duplicates(two, np.array([0]), np.array([1]))
    assert tracked.tolist() == [] and lost.tolist() == [1]
    assert isinstance(two, TrackStore)


def test_bytetrack_duplicates_are_found_with_either_list_the_longer():
    # The IoU runs with the shorter list as its rows: both orientations find the same pairs.
    t = ByteTrack()
    t.update(dets(*[(shifted(200 * i), 0.9) for i in range(4)]))
    s = t._store.concat(t._store.take(np.array([1, 2])))  # rows 4, 5 copy rows 1, 2
    s["start_frame"] = np.array([1, 1, 1, 1, 5, 5])
    s["end_frame"] = np.full(6, 9)
    tracked, lost = t._remove_duplicates(s, np.array([0, 1, 2, 3]), np.array([4]))
    assert tracked.tolist() == [0, 1, 2, 3] and lost.tolist() == []  # the younger lost goes
    tracked, lost = t._remove_duplicates(s, np.array([4]), np.array([0, 1, 2, 3]))
    assert tracked.tolist() == [] and lost.tolist() == [0, 1, 2, 3]  # the younger tracked
    tracked, lost = t._remove_duplicates(s, np.array([5, 0]), np.array([3, 2, 1]))
    assert tracked.tolist() == [0] and lost.tolist() == [3, 2, 1]


def test_track_store_take_by_index_mask_or_list():
    t = ByteTrack()
    t.update(dets(*[(shifted(200 * i), 0.9) for i in range(4)]))
    s = t._store
    want = s.id[[2, 0]].tolist()
    for index in (np.array([2, 0]), np.array([2, 0], dtype=np.int32), [2, 0]):
        assert s.take(index).id.tolist() == want
    mask = np.array([True, False, True, False])
    assert s.take(mask).id.tolist() == s.id[[0, 2]].tolist()
    taken = s.take(np.array([3]))
    assert taken.cov.shape == (1, 8, 8) and np.array_equal(taken.mean[0], s.mean[3])
    with pytest.raises(IndexError):
        s.take(np.array([4]))  # out of range, as fancy indexing
    with pytest.raises(IndexError):
        s.take(np.array([True, False]))  # a mask of the wrong length is refused, not cut


@pytest.mark.parametrize("old_pickle", [False, True])
def test_bytetrack_observed_covariance_reset_without_covariances(old_pickle):
    # The last observation's covariance is the detection's, or zero for a frame without
    # covariances: zeros are skipped only while no covariance has been written.
    cov = np.diag([4.0, 4.0, 9.0, 9.0])[None]
    t = ByteTrack()
    t.update(dets((BOX, 0.9)))
    assert not t._store.obs_cov.any()
    t.update(Detections(boxes=[shifted(1)], scores=[0.9], covariances=cov))
    assert np.array_equal(t._store.obs_cov[0], cov[0])
    if old_pickle:  # a tracker pickled before the flag existed reads the class's False
        del t.__dict__["_obs_cov_zero"]
    t.update(dets((shifted(2), 0.9)))
    assert not t._store.obs_cov.any()
    fresh = ByteTrack()
    fresh.update(Detections(boxes=[BOX], scores=[0.9], covariances=cov))  # a birth
    fresh.update(dets((shifted(1), 0.9)))
    assert not fresh._store.obs_cov.any()


def test_bytetrack_class_aware_association():
    boxes = [BOX, BOX + 2]
    cfg = ByteTrackConfig(class_aware=True)
    t = ByteTrack(cfg)
    t.update(dets((boxes[0], 0.9), labels=[0]))
    out = t.update(dets((boxes[1], 0.9), labels=[1]))
    assert len(out) == 0  # a class-1 detection never updates the class-0 track
    plain = ByteTrack()
    plain.update(dets((boxes[0], 0.9), labels=[0]))
    out = plain.update(dets((boxes[1], 0.9), labels=[1]))
    assert out.ids.tolist() == [1] and out.labels.tolist() == [0]  # label stays the birth label


def test_bytetrack_frame_gap_predicts_across_skipped_frames():
    step = np.array([6.0, 0.0, 6.0, 0.0])
    seq = [BOX + k * step for k in range(40)]
    t = ByteTrack()
    for k in range(10):
        t.update(dets((seq[k], 0.9)))
    out = t.update(dets((seq[14], 0.9)), frame_gap=5)
    assert out.ids.tolist() == [1]
    assert t.frame_id == 15
    # the prediction over 5 frames moved the state: the posterior lies near the detection
    assert abs(out.boxes[0, 0] - seq[14][0]) < 3.0
    with pytest.raises(UtrackError, match="frame_gap must be an integer >= 1"):
        t.update(Detections.empty(), frame_gap=0)


def test_bytetrack_reset_and_independent_counters():
    a, b = ByteTrack(), ByteTrack()
    a.update(dets((BOX, 0.9)))
    a.update(dets((BOX, 0.9), (shifted(300), 0.9)))
    assert b.update(dets((BOX, 0.9))).ids.tolist() == [1]  # no shared class-level counter
    a.reset()
    assert a.num_tracks == 0 and a.update(dets((BOX, 0.9))).ids.tolist() == [1]


@pytest.mark.parametrize("backend", ["numpy", "auto"])
def test_bytetrack_output_covariances_are_those_of_their_frame(backend):
    # The NumPy path maps covariances on first read, from the store the frame discarded:
    # reading them frames later (births, losses, reorderings in between) gives the values
    # read at once.
    rng = np.random.default_rng(3)
    pos = rng.uniform(0.0, 800.0, (12, 2))
    vel = rng.normal(0.0, 4.0, (12, 2))
    config = ByteTrackConfig(backend=backend)
    now, later = ByteTrack(config), ByteTrack(config)
    kept, read = [], []
    for _ in range(40):
        pos += vel
        seen = rng.random(12) > 0.2
        boxes = np.concatenate([pos, pos + np.array([40.0, 90.0])], axis=1)[seen]
        boxes += rng.normal(0.0, 1.5, boxes.shape)
        frame = Detections(boxes=boxes, scores=rng.uniform(0.3, 0.95, len(boxes)))
        out = now.update(frame)
        read.append(out.covariances.copy())
        kept.append(later.update(frame))
    assert sum(len(c) for c in read) > 100
    for out, want in zip(kept, read, strict=True):
        np.testing.assert_array_equal(out.covariances, want)
        assert np.all(np.linalg.eigvalsh(want) > 0)


def test_update_rejects_non_detections():
    with pytest.raises(UtrackError, match="update\\(\\) takes a Detections"):
        ByteTrack().update(np.zeros((0, 5)))
    with pytest.raises(UtrackError, match="update\\(\\) takes a Detections"):
        OCSORT().update([[0, 0, 1, 1, 0.9]])


def test_zero_area_detections_are_ignored():
    for tracker in (ByteTrack(), OCSORT()):
        out = tracker.update(dets((np.array([5.0, 5.0, 5.0, 30.0]), 0.9)))
        assert len(out) == 0 and tracker.num_tracks == 0


# ---------------------------------------------------------------- OC-SORT


def test_ocsort_min_hits_and_first_frames():
    t = OCSORT()
    assert t.update(dets((BOX, 0.9))).ids.tolist() == [1]  # frame_count <= min_hits
    for _ in range(4):
        t.update(dets((BOX, 0.9)))
    # a track born at frame 6 is output once its hit_streak reaches 3
    shown = [t.update(dets((BOX, 0.9), (shifted(300), 0.9))).ids.tolist() for _ in range(4)]
    assert shown == [[1], [1], [1], [2, 1]]


def test_ocsort_max_age_and_reidentification():
    t = OCSORT()
    for _ in range(5):
        t.update(dets((BOX, 0.9)))
    for _ in range(30):
        t.update(Detections.empty())
    assert t.num_tracks == 1  # time_since_update == 30 is still kept
    out = t.update(dets((BOX, 0.9)))
    assert t.num_tracks == 1 and len(out) == 0  # re-found (hit_streak restarts) but not yet shown
    t2 = OCSORT()
    for _ in range(5):
        t2.update(dets((BOX, 0.9)))
    for _ in range(31):
        t2.update(Detections.empty())
    assert t2.num_tracks == 0


def test_ocsort_oru_replays_a_linear_path():
    # constant velocity, then a 5-frame occlusion: ORU brings the velocity back in line
    step = np.array([4.0, 0.0, 4.0, 0.0])
    t = OCSORT()
    for k in range(10):
        t.update(dets((BOX + k * step, 0.9)))
    for _ in range(5):
        t.update(Detections.empty())
    t.update(dets((BOX + 15 * step, 0.9)))
    # after the re-update the velocity estimate is close to 4 px/frame
    assert abs(t._store.mean[0, 4] - 4.0) < 0.5


def test_ocsort_class_aware_and_byte_stage():
    cfg = OCSORTConfig(class_aware=True)
    t = OCSORT(cfg)
    t.update(dets((BOX, 0.9), labels=[0]))
    t.update(dets((BOX + 1, 0.9), labels=[1]))
    assert t.num_tracks == 2  # the class-1 detection started its own track
    byte = OCSORT(dataclasses.replace(OCSORTConfig(), use_byte=True))
    plain = OCSORT()
    for tr in (byte, plain):
        for _ in range(3):
            tr.update(dets((BOX, 0.9)))
        tr.update(dets((BOX, 0.3)))  # low-score detection
    assert byte._store.time_since_update.tolist() == [0]
    assert plain._store.time_since_update.tolist() == [1]
