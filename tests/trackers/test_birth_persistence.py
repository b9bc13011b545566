"""``birth_persistence``: an uncertain detection the birth gate holds back on that many
consecutive, overlapping frames starts a track (the calibrated OC-SORT's births, session 16).

A person a crowd keeps partly hidden is detected frame after frame; the false boxes the gate
is for come and go. These tests pin the rule: held back ``birth_persistence - 1`` times and
born on the next overlapping frame; a transient or jumping box never; a frame without
detections breaks the run; a certain box exactly as without the field; the memory forgotten
with the tracker.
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
WOBBLE = [FAR + np.array([2.0 * i, 0.0, 2.0 * i, 0.0]) for i in range(5)]  # IoU > 0.3


def _cov(u: float, box: np.ndarray) -> np.ndarray:
    """Diagonal covariance whose relative uncertainty is exactly `u`."""
    w, h = box[2] - box[0], box[3] - box[1]
    return np.diag([(u * w) ** 2, (u * h) ** 2, (u * w) ** 2, (u * h) ** 2])


def _frame(far: np.ndarray | None, u_far: float = 0.09) -> Detections:
    """The confident PERSON (u 0.03: the reference), and an uncertain box at `far`."""
    boxes, covs = [PERSON], [_cov(0.03, PERSON)]
    if far is not None:
        boxes.append(far)
        covs.append(_cov(u_far, far))
    return Detections(boxes=np.array(boxes), scores=np.full(len(boxes), 0.9),
                      covariances=np.array(covs))


def _tracks_after(tracker, frames: list[np.ndarray | None], u_far: float = 0.09) -> list[int]:
    counts = []
    for f in frames:
        tracker.update(_frame(f, u_far))
        counts.append(tracker.num_tracks)
    return counts


def _without(cfg):
    return dataclasses.replace(cfg, uncertainty=dataclasses.replace(
        cfg.uncertainty, birth_persistence=None))


def test_the_calibrated_ocsort_releases_after_min_hits_frames() -> None:
    cfg = uncertaintytrack("ocsort", variant="calibrated")  # gate 1.5: u 0.09 is 3x
    assert cfg.uncertainty.birth_persistence == cfg.min_hits == 3
    frames = [None, *WOBBLE]
    assert _tracks_after(OCSORT(_without(cfg)), frames) == [1, 1, 1, 1, 1, 1]  # never born
    assert _tracks_after(OCSORT(cfg), frames) == [1, 1, 1, 2, 2, 2]  # born on the third


def test_a_transient_or_jumping_uncertain_box_is_never_born() -> None:
    cfg = uncertaintytrack("ocsort", variant="calibrated")
    # held back twice, gone for a frame (the run restarts), twice again; then three times,
    # but each far from the last (no overlap): never three consecutive overlapping frames
    jumps = [FAR + np.array([0.0, 400.0 * (i % 2), 0.0, 400.0 * (i % 2)]) for i in range(3)]
    frames = [None, FAR, FAR, None, FAR, FAR, None, *jumps]
    assert _tracks_after(OCSORT(cfg), frames) == [1] * len(frames)


def test_certain_boxes_are_born_as_without_the_field() -> None:
    cfg = uncertaintytrack("ocsort", variant="calibrated")
    plain, persistent = OCSORT(_without(cfg)), OCSORT(cfg)
    for f in [None, FAR, FAR, None, FAR]:
        d = _frame(f, u_far=0.03)  # as certain as the reference
        a, b = plain.update(d), persistent.update(d)
        assert a.ids.tolist() == b.ids.tolist()
        np.testing.assert_array_equal(a.boxes, b.boxes)
    assert plain.num_tracks == persistent.num_tracks == 2


def test_a_frame_without_detections_breaks_the_run() -> None:
    tracker = OCSORT(uncertaintytrack("ocsort", variant="calibrated"))
    _tracks_after(tracker, [None, WOBBLE[0], WOBBLE[1]])  # held back twice
    tracker.update(Detections.empty())  # no detection at all (no covariances either)
    assert _tracks_after(tracker, [WOBBLE[2], WOBBLE[3]]) == [1, 1]  # a new run: 1, 2
    assert _tracks_after(tracker, [WOBBLE[4]]) == [2]  # ... born on its third frame


def test_reset_forgets_the_held_back_runs() -> None:
    tracker = OCSORT(uncertaintytrack("ocsort", variant="calibrated"))
    _tracks_after(tracker, [None, WOBBLE[0], WOBBLE[1]])  # held back twice
    tracker.reset()
    # a third overlapping frame right after the reset starts a new run, not a birth
    assert _tracks_after(tracker, [None, WOBBLE[2]]) == [1, 1]
    assert _tracks_after(tracker, [WOBBLE[3], WOBBLE[4]]) == [1, 2]


@pytest.mark.parametrize("persistence", [1, 2])
def test_bytetrack_takes_the_field_too(persistence: int) -> None:
    unc = UncertaintyConfig(birth_max_uncertainty=2.0, birth_persistence=persistence)
    tracker = ByteTrack(ByteTrackConfig(uncertainty=unc))  # fixed R, the gate only
    counts = _tracks_after(tracker, [None, *WOBBLE[:3]], u_far=0.3)  # far above 2x
    assert counts == [1, *[1] * (persistence - 1), *[2] * (4 - persistence)]
    plain = ByteTrack(ByteTrackConfig(uncertainty=dataclasses.replace(
        unc, birth_persistence=None)))
    assert _tracks_after(plain, [None, *WOBBLE[:3]], u_far=0.3) == [1, 1, 1, 1]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "3"])
def test_bad_values_are_refused(bad) -> None:
    with pytest.raises(UtrackError, match="birth_persistence must be an integer >= 1"):
        UncertaintyConfig(birth_max_uncertainty=1.5, birth_persistence=bad)


def test_without_the_gate_the_field_is_inactive() -> None:
    assert "birth_persistence" in UncertaintyConfig(birth_persistence=3).inactive_fields("ocsort")
    assert "birth_persistence" not in UncertaintyConfig(
        birth_max_uncertainty=1.5, birth_persistence=3).inactive_fields("ocsort")
