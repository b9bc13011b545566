"""The sparse association path gives the dense path's results.

Large frames use the list of overlapping pairs and split each assignment into its
components (the private kernels of ``utrack_core.matching``); small frames use dense
matrices. Forcing the sparse path on every frame must keep exact parity with the reference
trackers, and on a crowded synthetic stream both paths must agree frame by frame.
"""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.config import ByteTrackConfig, OCSORTConfig
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack, _common

from .test_parity import _frames, mot17_09  # noqa: F401  (fixture)


@pytest.fixture
def always_sparse(monkeypatch):
    monkeypatch.setattr(_common, "SPARSE_MIN_CELLS", 0)
    monkeypatch.setattr(_common, "RELAXATION_SPARSE_MIN_CELLS", 0)


@pytest.mark.parity
@pytest.mark.parametrize("solver", ["lap", "scipy", "numpy"])
@pytest.mark.parametrize("name", ["bytetrack", "ocsort"])
def test_sparse_path_keeps_reference_parity(mot17_09, always_sparse, solver, name):  # noqa: F811
    if solver in ("lap", "scipy"):
        pytest.importorskip(solver)
    frames, base = mot17_09
    if name == "bytetrack":
        tracker = ByteTrack(ByteTrackConfig(solver=solver))
        expected = _frames(base / "MOT17-09_bytetrack_plain_output.txt")
    else:
        tracker = OCSORT(OCSORTConfig(solver=solver, use_byte=False))
        expected = _frames(base / "MOT17-09_ocsort_plain_output.txt")
    for f, dets in enumerate(frames, start=1):
        got = tracker.update(dets)
        exp = expected.get(f, np.zeros((0, 7)))
        assert got.ids.tolist() == exp[:, 1].astype(int).tolist(), f"frame {f}"


def _crowd(n=160, frames=30, seed=3):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 900, size=(n, 2))
    wh = rng.uniform(20, 80, size=(n, 2)) * np.array([1.0, 2.0])
    vel = rng.normal(0, 3, size=(n, 2))
    out = []
    for f in range(frames):
        xy = xy + vel
        seen = rng.random(n) > 0.1
        boxes = np.column_stack([xy, xy + wh])[seen] + rng.normal(0, 1.0, size=(seen.sum(), 4))
        boxes[:, 2:] = np.maximum(boxes[:, 2:], boxes[:, :2] + 1.0)
        k = len(boxes)
        scores = np.where(rng.random(k) < 0.7, rng.uniform(0.6, 0.95, k), rng.uniform(0.12, 0.6, k))
        covs = np.zeros((k, 4, 4))
        covs[:, range(4), range(4)] = rng.uniform(1, 30, size=(k, 4))
        if f == 12:
            boxes, scores, covs = boxes[:0], scores[:0], covs[:0]
        out.append(Detections(boxes=boxes, scores=scores, covariances=covs))
    return out


MAKERS = {
    "bytetrack": lambda: ByteTrack(),
    "ut-bytetrack": lambda: ByteTrack(uncertaintytrack("bytetrack")),
    "ocsort-byte": lambda: OCSORT(OCSORTConfig(use_byte=True)),
    "ut-ocsort": lambda: OCSORT(uncertaintytrack("ocsort")),
}


@pytest.mark.parametrize("name", sorted(MAKERS))
def test_sparse_and_dense_paths_agree_on_a_crowd(monkeypatch, name):
    stream = _crowd()

    def run():
        tracker = MAKERS[name]()
        return [tracker.update(d) for d in stream]

    dense = run()
    monkeypatch.setattr(_common, "SPARSE_MIN_CELLS", 0)
    monkeypatch.setattr(_common, "RELAXATION_SPARSE_MIN_CELLS", 0)
    sparse = run()
    assert sum(len(t) for t in dense) > 1000
    for f, (a, b) in enumerate(zip(dense, sparse, strict=True)):
        assert a.ids.tolist() == b.ids.tolist(), f"frame {f}"
        np.testing.assert_array_equal(a.boxes, b.boxes)
        np.testing.assert_array_equal(a.detection_index, b.detection_index)
