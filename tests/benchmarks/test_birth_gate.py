"""benchmarks/birth_gate.py: the persistent-births subclass measured in docs/results_mot17.md.

The row "calibrated + persistent births" comes from a subclass that wraps the library's
birth gate; these tests keep it honest if the tracker's internals move: an uncertain
detection held back on ``min_hits`` consecutive, overlapping frames is born, a transient one
never, and a certain one exactly as the plain tracker does.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from utrack_core import Detections
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT

from . import bench_module

PERSON = np.array([100.0, 100.0, 150.0, 250.0])  # w 50, h 150
FAR = PERSON + np.array([600.0, 0.0, 600.0, 0.0])  # no overlap with PERSON


def _bench() -> ModuleType:
    return bench_module("birth_gate")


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


def _tracks_after(tracker: OCSORT, frames: list[np.ndarray | None]) -> list[int]:
    counts = []
    for f in frames:
        tracker.update(_frame(f))
        counts.append(tracker.num_tracks)
    return counts


def test_an_uncertain_box_that_persists_for_min_hits_frames_is_born() -> None:
    gate = _bench()
    cfg = uncertaintytrack("ocsort", variant="calibrated")  # gate 1.5: u 0.09 is 3x
    assert cfg.min_hits == 3
    wobble = [FAR + np.array([2.0 * i, 0.0, 2.0 * i, 0.0]) for i in range(5)]  # IoU > 0.3
    frames = [None, *wobble]
    plain = _tracks_after(OCSORT(cfg), frames)
    persistent = _tracks_after(gate.PersistentBirthsOCSORT(cfg), frames)
    assert plain == [1, 1, 1, 1, 1, 1]  # the plain gate never lets it start a track
    assert persistent == [1, 1, 1, 2, 2, 2]  # held back twice, born on the third frame


def test_a_transient_or_jumping_uncertain_box_is_never_born() -> None:
    gate = _bench()
    cfg = uncertaintytrack("ocsort", variant="calibrated")
    # held back twice, gone for a frame (the run restarts), twice again; then three times,
    # but each far from the last (no overlap): never three consecutive overlapping frames
    jumps = [FAR + np.array([0.0, 400.0 * (i % 2), 0.0, 400.0 * (i % 2)]) for i in range(3)]
    frames = [None, FAR, FAR, None, FAR, FAR, None, *jumps]
    assert _tracks_after(gate.PersistentBirthsOCSORT(cfg), frames) == [1] * len(frames)


def test_certain_boxes_are_born_as_by_the_plain_tracker() -> None:
    gate = _bench()
    cfg = uncertaintytrack("ocsort", variant="calibrated")
    frames: list[np.ndarray | None] = [None, FAR, FAR, None, FAR]
    plain, persistent = OCSORT(cfg), gate.PersistentBirthsOCSORT(cfg)
    for f in frames:
        d = _frame(f, u_far=0.03)  # as certain as the reference
        a, b = plain.update(d), persistent.update(d)
        assert a.ids.tolist() == b.ids.tolist()
        np.testing.assert_array_equal(a.boxes, b.boxes)
    assert plain.num_tracks == persistent.num_tracks == 2
