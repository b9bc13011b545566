"""utrack_core.io.adapters against the real supervision package and the ultralytics layout."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from utrack_core import OCSORT, ByteTrack, Detections, Tracks, UtrackError
from utrack_core.io.adapters import (
    COVARIANCE_KEY,
    from_numpy,
    from_supervision,
    from_ultralytics,
    to_supervision,
)
from utrack_core.presets import uncertaintytrack

sv = pytest.importorskip("supervision", reason="the adapters are tested against supervision")

START = np.array([[50.0, 60.0, 90.0, 160.0], [300.0, 80.0, 340.0, 200.0]])
STEP = np.array([[3.0, 1.0, 3.0, 1.0], [-2.0, 0.0, -2.0, 0.0]])  # px per frame, per object


def _sv_frame(f: int) -> sv.Detections:
    covs = np.stack([np.diag([4.0, 4.0, 9.0, 9.0])] * 2)
    return sv.Detections(
        xyxy=(START + STEP * f).astype(np.float32),  # supervision's usual dtype
        confidence=np.array([0.9, 0.8], dtype=np.float32),
        class_id=np.array([0, 2]),
        data={COVARIANCE_KEY: covs},
    )


@pytest.mark.parametrize(
    "make",
    [
        lambda: ByteTrack(),
        lambda: OCSORT(),
        lambda: ByteTrack(uncertaintytrack("bytetrack")),
        lambda: OCSORT(uncertaintytrack("ocsort")),
    ],
    ids=["bytetrack", "ocsort", "ut-bytetrack", "ut-ocsort"],
)
def test_five_frames_of_two_moving_boxes_round_trip(make):
    tracker = make()
    for f in range(5):
        out = to_supervision(tracker.update(from_supervision(_sv_frame(f))))
        assert isinstance(out, sv.Detections)
        assert len(out) == 2
        assert sorted(out.tracker_id.tolist()) == [1, 2]
        order = np.argsort(out.tracker_id)
        # track 1 follows object 0 and track 2 object 1, within a pixel of the input
        np.testing.assert_allclose(out.xyxy[order], START + STEP * f, atol=1.0)
        assert out.class_id[order].tolist() == [0, 2]
        assert out.data[COVARIANCE_KEY].shape == (2, 4, 4)
        assert out.data["detection_index"][order].tolist() == [0, 1]


def test_from_supervision_fields():
    d = from_supervision(_sv_frame(0))
    assert d.boxes.dtype == np.float64 and d.boxes.shape == (2, 4)
    np.testing.assert_allclose(d.scores, [0.9, 0.8], rtol=1e-6)  # float32 input
    assert d.labels.tolist() == [0, 2]
    np.testing.assert_array_equal(d.covariances[1], np.diag([4.0, 4.0, 9.0, 9.0]))


def test_from_supervision_explicit_covariances_win_over_data():
    d = from_supervision(_sv_frame(0), covariances=np.ones((2, 4)))
    np.testing.assert_array_equal(d.covariances[0], np.eye(4))


def test_from_supervision_without_class_or_covariance():
    d = from_supervision(sv.Detections(xyxy=START.copy(), confidence=np.array([0.5, 0.6])))
    assert d.labels.tolist() == [0, 0] and d.covariances is None


def test_from_supervision_empty():
    d = from_supervision(sv.Detections.empty())
    assert len(d) == 0 and d.boxes.shape == (0, 4)


def test_from_supervision_needs_confidence():
    with pytest.raises(UtrackError, match=r"detections\.confidence is None"):
        from_supervision(sv.Detections(xyxy=START.copy()))


def test_from_supervision_rejects_bad_boxes_naming_the_field():
    bad = sv.Detections(xyxy=START[:, [2, 1, 0, 3]].copy(), confidence=np.array([0.5, 0.6]))
    with pytest.raises(UtrackError, match="boxes"):
        from_supervision(bad)


def test_from_supervision_rejects_other_objects():
    with pytest.raises(UtrackError, match=r"needs an sv\.Detections"):
        from_supervision([1, 2, 3])


def test_to_supervision_empty_and_type_check():
    out = to_supervision(Tracks.empty())
    assert isinstance(out, sv.Detections) and len(out) == 0
    assert out.tracker_id.shape == (0,)
    with pytest.raises(TypeError, match=r"expects utrack_core\.Tracks"):
        to_supervision(_sv_frame(0))


def test_to_supervision_arrays_are_writable_copies():
    tracker = ByteTrack()
    tracks = tracker.update(from_supervision(_sv_frame(0)))
    out = to_supervision(tracks)
    out.xyxy[0, 0] = -5.0  # supervision code may write in place
    assert tracks.boxes[0, 0] != -5.0


def test_supervision_round_trip_keeps_covariances():
    tracks = ByteTrack(uncertaintytrack("bytetrack")).update(from_supervision(_sv_frame(0)))
    back = from_supervision(to_supervision(tracks))
    np.testing.assert_allclose(back.covariances, tracks.covariances)
    np.testing.assert_allclose(back.boxes, tracks.boxes)


# --- ultralytics: the layout of ultralytics.engine.results.Results / Boxes ----------------
# ultralytics is not a test dependency (a plain `pip install ultralytics` next to
# torch==2.13.0 pulls another torch); these fakes carry the same attributes as the real
# classes (`Results.boxes` -> `Boxes` with `.xyxy`, `.conf`, `.cls` tensors and `.cpu()`),
# and test_real_ultralytics_results runs wherever ultralytics is installed.
class _FakeBoxes:
    def __init__(self, data):
        self.data = data  # (N, 6) x1, y1, x2, y2, conf, cls

    @property
    def xyxy(self):
        return self.data[:, :4]

    @property
    def conf(self):
        return self.data[:, 4]

    @property
    def cls(self):
        return self.data[:, 5]


def test_from_ultralytics_torch_layout():
    torch = pytest.importorskip("torch")
    data = torch.tensor([[5.0, 5.0, 20.0, 40.0, 0.8, 0.0], [30.0, 8.0, 50.0, 60.0, 0.6, 3.0]])
    result = SimpleNamespace(boxes=_FakeBoxes(data))
    d = from_ultralytics(result)
    np.testing.assert_allclose(d.boxes, data[:, :4].numpy())
    np.testing.assert_allclose(d.scores, [0.8, 0.6], rtol=1e-6)
    assert d.labels.tolist() == [0, 3] and d.labels.dtype == np.int64
    assert len(from_ultralytics(SimpleNamespace(boxes=_FakeBoxes(torch.zeros((0, 6)))))) == 0
    # the Boxes object itself is accepted too
    assert len(from_ultralytics(result.boxes)) == 2


def test_from_ultralytics_without_boxes():
    with pytest.raises(UtrackError, match="needs a Results with detection boxes"):
        from_ultralytics(SimpleNamespace(boxes=None, probs=np.ones(3)))


def test_real_ultralytics_results():
    torch = pytest.importorskip("torch")
    results = pytest.importorskip(
        "ultralytics.engine.results", reason="ultralytics is optional (see the note above)"
    )
    boxes = torch.tensor([[5.0, 5.0, 20.0, 40.0, 0.8, 0.0], [30.0, 8.0, 50.0, 60.0, 0.6, 3.0]])
    r = results.Results(np.zeros((64, 64, 3), np.uint8), path="x.jpg",
                        names={i: str(i) for i in range(4)}, boxes=boxes)
    d = from_ultralytics(r)
    np.testing.assert_allclose(d.boxes, boxes[:, :4].numpy())
    assert d.labels.tolist() == [0, 3]


# --- boxmot-style arrays -------------------------------------------------------------------
def test_from_numpy_rows():
    d = from_numpy(np.array([[10, 20, 30, 40, 0.8, 2], [0, 0, 5, 5, 0.3, 0]]))
    assert d.boxes.tolist() == [[10, 20, 30, 40], [0, 0, 5, 5]]
    assert d.scores.tolist() == [0.8, 0.3] and d.labels.tolist() == [2, 0]
    assert from_numpy([[1, 2, 3, 4, 0.5]]).labels.tolist() == [0]
    assert len(from_numpy(np.zeros((0, 6)))) == 0


def test_from_numpy_covariances():
    d = from_numpy([[10, 20, 30, 40, 0.8, 2]], covariances=np.full((1, 4), 2.0))
    np.testing.assert_array_equal(d.covariances[0], 2.0 * np.eye(4))


def test_from_numpy_errors():
    with pytest.raises(UtrackError, match=r"shape \(N, 5\) or \(N, 6\)"):
        from_numpy(np.zeros((2, 4)))
    with pytest.raises(UtrackError, match="labels"):
        from_numpy([[10, 20, 30, 40, 0.8, 2.5]])


def test_detections_type_is_the_core_one():
    assert isinstance(from_numpy([[1, 2, 3, 4, 0.5, 1]]), Detections)
