"""``birth_persistence``: a detection the birth gate holds back starts a *tentative* track
(the calibrated OC-SORT's births, session 17; session 16 held the box back instead).

A tentative track is what ByteTrack makes of every birth, an unconfirmed track: on the
frame after its birth matched only after the other tracks (a last IoU stage), in every stage
once matched (session 18), never output, removed at its first miss, and confirmed once
matched ``birth_persistence`` times after its birth frame. These tests pin that: an
uncertain person is shown on the frame a certain one would be (after the first ``min_hits``
frames, in which OC-SORT shows every confirmed track at once); a transient box never, and
its track is gone at its first miss (a frame without detections included); a confirmed track
keeps a detection a tentative one born last frame overlaps more, and loses it to one matched
since; certain boxes as without the field; OC-SORT only (ByteTrack's births are unconfirmed
tracks already).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.config import ByteTrackConfig, UncertaintyConfig
from utrack_core.errors import UtrackError
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack

PERSON = np.array([100.0, 100.0, 150.0, 250.0])  # w 50, h 150
FAR = PERSON + np.array([600.0, 0.0, 600.0, 0.0])  # no overlap with PERSON
WOBBLE = [FAR + np.array([2.0 * i, 0.0, 2.0 * i, 0.0]) for i in range(6)]  # IoU > 0.3
WARM = [None] * 3  # OC-SORT shows every track while frame_count <= min_hits (3)


def _cov(u: float, box: np.ndarray) -> np.ndarray:
    """Diagonal covariance whose relative uncertainty is exactly `u`."""
    w, h = box[2] - box[0], box[3] - box[1]
    return np.diag([(u * w) ** 2, (u * h) ** 2, (u * w) ** 2, (u * h) ** 2])


def _frame(others: list[np.ndarray], u: float = 0.09, person: bool = True) -> Detections:
    """The confident PERSON (u 0.03: the reference) and boxes `others` of uncertainty `u`."""
    boxes = ([PERSON] if person else []) + list(others)
    covs = ([_cov(0.03, PERSON)] if person else []) + [_cov(u, b) for b in others]
    return Detections(boxes=np.array(boxes).reshape(-1, 4), scores=np.full(len(boxes), 0.9),
                      covariances=np.array(covs).reshape(-1, 4, 4))


def _run(tracker, frames: list[np.ndarray | None], u: float = 0.09):
    """Per frame: (ids output, live tracks)."""
    out = []
    for f in frames:
        t = tracker.update(_frame([] if f is None else [f], u))
        out.append((sorted(t.ids.tolist()), tracker.num_tracks))
    return out


def _without(cfg):
    return dataclasses.replace(cfg, uncertainty=dataclasses.replace(
        cfg.uncertainty, birth_persistence=None))


def _calibrated_ocsort():
    cfg = uncertaintytrack("ocsort", variant="calibrated")  # gate 1.5: u 0.09 is 3x
    assert cfg.uncertainty.birth_persistence == cfg.min_hits == 3
    return cfg


def test_an_uncertain_person_is_shown_when_a_certain_one_would_be() -> None:
    cfg = _calibrated_ocsort()
    frames = [*WARM, *WOBBLE]
    certain = [ids for ids, _ in _run(OCSORT(cfg), frames, u=0.03)]
    tentative = _run(OCSORT(cfg), frames)
    assert [ids for ids, _ in tentative] == certain  # the same ids on the same frames
    assert certain[-1] == [1, 2] and certain[3] == [1]  # born on WOBBLE[0], shown later
    assert [n for _, n in tentative][3:] == [2] * len(WOBBLE)  # a live track from its birth
    # without persistence the gate holds it back for as long as it is uncertain
    assert _run(OCSORT(_without(cfg)), frames) == [([1], 1)] * len(frames)


def test_a_transient_uncertain_box_is_never_shown_and_removed_at_its_first_miss() -> None:
    cfg = _calibrated_ocsort()
    tracker = OCSORT(cfg)
    got = _run(tracker, [*WARM, FAR, FAR, None, FAR, FAR])
    assert [ids for ids, _ in got] == [[1]] * 8  # never output
    assert [n for _, n in got] == [1, 1, 1, 2, 2, 1, 2, 2]  # gone at the miss, born again
    # a frame without any detection is a miss too; reset forgets what is left
    tracker.update(Detections.empty())
    assert tracker.num_tracks == 1  # PERSON (lost, kept); the tentative track removed
    tracker.reset()
    assert tracker.num_tracks == 0


def test_a_confirmed_track_keeps_a_detection_a_tentative_one_overlaps_more() -> None:
    cfg = _calibrated_ocsort()
    tracker = OCSORT(cfg)
    _run(tracker, WARM)  # PERSON: track 1, confirmed
    beside = PERSON + np.array([25.0, 0.0, 25.0, 0.0])  # IoU 1/3 with PERSON
    tracker.update(_frame([beside]))  # PERSON matched; `beside` starts tentative track 2
    assert tracker.num_tracks == 2
    # only `beside` is detected: IoU 1 with track 2's box, 1/3 with track 1's. A tentative
    # track born last frame takes what the others leave, so track 1 keeps it, track 2 goes.
    out = tracker.update(_frame([beside], u=0.03, person=False))
    assert out.ids.tolist() == [1] and tracker.num_tracks == 1
    np.testing.assert_allclose(out.boxes[0], beside)


def test_matched_once_a_tentative_track_competes_from_the_first_round_on() -> None:
    # ByteTrack's rule for its unconfirmed tracks: only a track born last frame is matched
    # after the others; from its first match on it competes (and still waits for
    # birth_persistence matches to be shown, and dies at its first miss).
    cfg = _calibrated_ocsort()
    tracker = OCSORT(cfg)
    _run(tracker, WARM)  # PERSON: track 1, confirmed
    beside = PERSON + np.array([25.0, 0.0, 25.0, 0.0])  # IoU 1/3 with PERSON
    tracker.update(_frame([beside]))  # `beside` starts tentative track 2
    tracker.update(_frame([beside]))  # both matched: track 2's first match
    # only `beside`: track 2 overlaps it most and now competes in the first round, so it
    # takes it; track 1 is missed (kept, lost) and track 2, matched twice, is not shown yet
    out = tracker.update(_frame([beside], u=0.03, person=False))
    assert out.ids.tolist() == [] and tracker.num_tracks == 2
    s = tracker._store
    assert s.time_since_update[s.id == 2].tolist() == [0]
    assert s.time_since_update[s.id == 1].tolist() == [1]
    out = tracker.update(_frame([beside], u=0.03, person=False))  # its third match
    assert out.ids.tolist() == [2]


def test_certain_boxes_are_born_as_without_the_field() -> None:
    cfg = _calibrated_ocsort()
    plain, persistent = OCSORT(_without(cfg)), OCSORT(cfg)
    for f in [None, FAR, FAR, None, FAR]:
        d = _frame([] if f is None else [f], u=0.03)  # as certain as the reference
        a, b = plain.update(d), persistent.update(d)
        assert a.ids.tolist() == b.ids.tolist()
        np.testing.assert_array_equal(a.boxes, b.boxes)
    assert plain.num_tracks == persistent.num_tracks == 2


def test_bytetrack_does_not_read_the_field() -> None:
    # ByteTrack's births are unconfirmed tracks already; longer confirmation paid nowhere
    # there (issue #28's uncertain_birth_hits, docs/trackers.md), so only OC-SORT takes it.
    unc = UncertaintyConfig(birth_max_uncertainty=2.0, birth_persistence=3)
    assert "birth_persistence" in unc.inactive_fields("bytetrack")
    assert "birth_persistence" not in unc.inactive_fields("ocsort")
    frames = [None, *WOBBLE[:4]]
    with_field = _run(ByteTrack(ByteTrackConfig(uncertainty=unc)), frames, u=0.3)
    plain = ByteTrack(ByteTrackConfig(uncertainty=dataclasses.replace(
        unc, birth_persistence=None)))
    assert with_field == _run(plain, frames, u=0.3) == [([1], 1)] * 5  # held back


def test_tentative_tracks_are_not_shown_while_every_track_is() -> None:
    # OC-SORT shows every track while frame_count <= min_hits; not a tentative one.
    cfg = _calibrated_ocsort()
    got = _run(OCSORT(cfg), [FAR, FAR, FAR])
    certain = _run(OCSORT(cfg), [FAR, FAR, FAR], u=0.03)
    assert [ids for ids, _ in certain] == [[1, 2]] * 3
    assert [ids for ids, _ in got] == [[1]] * 3 and [n for _, n in got] == [2] * 3


def test_the_count_is_the_fields_not_min_hits() -> None:
    cfg = _calibrated_ocsort()
    five = dataclasses.replace(cfg, uncertainty=dataclasses.replace(
        cfg.uncertainty, birth_persistence=5))
    frames = [*WARM, *WOBBLE]  # the uncertain box on 6 frames: born, then 5 matches
    shown = [ids for ids, _ in _run(OCSORT(five), frames)]
    assert shown[3:] == [[1]] * 5 + [[1, 2]]  # confirmed by its 5th match, not its 3rd
    assert [ids for ids, _ in _run(OCSORT(cfg), frames)][3:] == [[1]] * 3 + [[1, 2]] * 3


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "3"])
def test_bad_values_are_refused(bad) -> None:
    with pytest.raises(UtrackError, match="birth_persistence must be an integer >= 1"):
        UncertaintyConfig(birth_max_uncertainty=1.5, birth_persistence=bad)


def test_without_the_gate_the_field_is_inactive() -> None:
    assert "birth_persistence" in UncertaintyConfig(birth_persistence=3).inactive_fields("ocsort")
    assert "birth_persistence" not in UncertaintyConfig(
        birth_max_uncertainty=1.5, birth_persistence=3).inactive_fields("ocsort")
