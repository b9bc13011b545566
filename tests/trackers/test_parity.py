"""Frame-by-frame parity with the official ByteTrack and OC-SORT (shared/reference/parity).

The reference dumps hold every row the official trackers returned on MOT17-09 (val half),
at full float64 precision; see shared/reference/README.md for how they were produced.
Our trackers must return the same ids (exactly), boxes within 1e-6 px, the same scores,
in the same order.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.boxes import box_iou
from utrack_core.config import ByteTrackConfig, OCSORTConfig
from utrack_core.trackers import OCSORT, ByteTrack

from ..conftest import shared_path

pytestmark = pytest.mark.parity


def _frames(path):
    rows = np.loadtxt(path, delimiter=",", comments="#")
    by_frame = defaultdict(list)
    for r in rows:
        by_frame[int(r[0])].append(r)
    return {f: np.array(v) for f, v in by_frame.items()}


@pytest.fixture(scope="module")
def mot17_09():
    base = shared_path("reference", "parity")
    dets = _frames(base / "MOT17-09_input_dets.txt")
    n = max(dets)
    frames = [
        Detections(boxes=dets[f][:, 2:6], scores=dets[f][:, 6]) if f in dets else Detections.empty()
        for f in range(1, n + 1)
    ]
    return frames, base


SOLVERS = ["lap", "scipy", "numpy"]


@pytest.mark.parametrize("solver", SOLVERS)
def test_bytetrack_matches_reference(mot17_09, solver):
    if solver in ("lap", "scipy"):
        pytest.importorskip(solver)
    frames, base = mot17_09
    expected = _frames(base / "MOT17-09_bytetrack_plain_output.txt")
    tracker = ByteTrack(ByteTrackConfig(solver=solver))
    n_rows = 0
    for f, dets in enumerate(frames, start=1):
        got = tracker.update(dets)
        exp = expected.get(f, np.zeros((0, 7)))
        assert got.ids.tolist() == exp[:, 1].astype(int).tolist(), f"frame {f}"
        tlwh = np.column_stack([got.boxes[:, :2], got.boxes[:, 2:] - got.boxes[:, :2]])
        np.testing.assert_allclose(tlwh, exp[:, 2:6], atol=1e-6, rtol=0, err_msg=f"frame {f}")
        np.testing.assert_array_equal(got.scores, exp[:, 6])
        assert (got.detection_index >= 0).all()
        n_rows += len(got)
    assert n_rows == sum(len(v) for v in expected.values()) > 2000


@pytest.mark.parametrize("solver", SOLVERS)
def test_ocsort_matches_reference(mot17_09, solver):
    if solver in ("lap", "scipy"):
        pytest.importorskip(solver)
    frames, base = mot17_09
    expected = _frames(base / "MOT17-09_ocsort_plain_output.txt")
    tracker = OCSORT(OCSORTConfig(solver=solver))
    n_rows = 0
    for f, dets in enumerate(frames, start=1):
        got = tracker.update(dets)
        exp = expected.get(f, np.zeros((0, 7)))
        assert got.ids.tolist() == exp[:, 1].astype(int).tolist(), f"frame {f}"
        np.testing.assert_allclose(got.boxes, exp[:, 2:6], atol=1e-6, rtol=0, err_msg=f"frame {f}")
        np.testing.assert_array_equal(got.scores, exp[:, 6])
        n_rows += len(got)
    assert n_rows == sum(len(v) for v in expected.values()) > 1000


def test_detection_index_points_at_the_updating_detection(mot17_09):
    frames, _ = mot17_09
    tracker = ByteTrack()
    for dets in frames[:50]:
        got = tracker.update(dets)
        # ByteTrack reports posterior boxes, which lie close to the detection that updated them
        assert (got.detection_index < len(dets)).all()
        if len(got):
            iou = np.diag(box_iou(got.boxes, dets.boxes[got.detection_index]))
            assert (iou > 0.5).all()
