"""Trackers survive anything valid: property-based streams with per-frame invariants.

Streams mix empty frames, identical duplicate boxes, zero-area and tiny/huge boxes,
degenerate and near-singular covariances, long frame gaps and class churn. Every frame we
check: no exception, finite outputs, unique ids, ids never reused, symmetric PSD state
covariances; and the same stream gives the same output twice.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from utrack_core import Detections
from utrack_core.config import ByteTrackConfig, OCSORTConfig
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack
from utrack_core.tracks import Tracks

CONFIGS = {
    "bytetrack": lambda: ByteTrack(),
    "ocsort": lambda: OCSORT(),
    "ut-bytetrack": lambda: ByteTrack(uncertaintytrack("bytetrack")),
    "ut-ocsort": lambda: OCSORT(uncertaintytrack("ocsort")),
    "ut-bytetrack-classes": lambda: ByteTrack(
        __import__("dataclasses").replace(
            uncertaintytrack("bytetrack", "bdd100k"), class_aware=True
        )
    ),
    "ocsort-byte": lambda: OCSORT(OCSORTConfig(use_byte=True)),
    "bytetrack-numpy": lambda: ByteTrack(ByteTrackConfig(solver="numpy")),
}


def _covariance(rng, kind, n, scale):
    if kind == "none":
        return None
    if kind == "zero":
        return np.zeros((n, 4, 4))
    if kind == "rank1":
        v = rng.normal(size=(n, 4, 1)) * scale[:, None, None]
        return v @ v.transpose(0, 2, 1)
    a = rng.normal(size=(n, 4, 4)) * 0.3 + np.eye(4)
    return (a @ a.transpose(0, 2, 1)) * (scale[:, None, None] ** 2) * 0.01


@st.composite
def streams(draw):
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    n_frames = draw(st.integers(1, 25))
    cov_kind = draw(st.sampled_from(["none", "zero", "rank1", "full"]))
    coord_scale = draw(st.sampled_from([1e-3, 1.0, 1e3, 1e6]))
    frames = []
    base = rng.uniform(0, 100, size=(6, 2)) * coord_scale
    size = rng.uniform(1, 30, size=(6, 2)) * coord_scale
    for f in range(n_frames):
        kind = draw(st.sampled_from(["normal", "normal", "empty", "duplicates", "degenerate"]))
        gap = draw(st.sampled_from([1, 1, 1, 2, 40]))
        if kind == "empty":
            frames.append((Detections.empty(with_covariances=cov_kind != "none"), gap))
            continue
        k = int(rng.integers(1, 7))
        xy = base[:k] + rng.normal(0, 0.5 * coord_scale, size=(k, 2)) + f * coord_scale
        wh = size[:k] * rng.uniform(0.8, 1.2, size=(k, 2))
        boxes = np.column_stack([xy, xy + wh])
        if kind == "duplicates":
            boxes = np.repeat(boxes[:1], k, axis=0)
        if kind == "degenerate":
            boxes[0, 2] = boxes[0, 0]  # zero width
        scores = rng.choice([0.05, 0.1, 0.3, 0.6, 0.65, 0.7, 0.95, 1.0], size=k)
        labels = rng.integers(0, 3, size=k)
        covs = _covariance(rng, cov_kind, k, wh.mean(axis=1))
        frames.append(
            (Detections(boxes=boxes, scores=scores, labels=labels, covariances=covs), gap)
        )
    return frames


def _run(make, stream):
    tracker = make()
    outputs = []
    ever = set()
    max_id = 0
    for dets, gap in stream:
        out = tracker.update(dets, frame_gap=gap)
        # the trackers build Tracks without its checks: every field must pass them anyway
        rebuilt = Tracks(**{f.name: np.array(getattr(out, f.name)) for f in fields(Tracks)})
        for f in fields(Tracks):
            got = getattr(out, f.name)
            assert got.dtype == getattr(rebuilt, f.name).dtype and not got.flags.writeable
        assert out.ids.dtype == np.int64 and out.labels.dtype == np.int64
        assert out.detection_index.dtype == np.int64
        assert out.boxes.dtype == out.covariances.dtype == out.scores.dtype == np.float64
        assert np.isfinite(out.boxes).all() and np.isfinite(out.covariances).all()
        assert np.isfinite(out.scores).all()
        assert len(np.unique(out.ids)) == len(out.ids)
        assert ((out.detection_index >= -1) & (out.detection_index < len(dets))).all()
        store = tracker._store
        ids = store.id
        assert len(np.unique(ids)) == len(ids)
        new = set(ids.tolist()) - ever
        if new:
            assert min(new) > max_id  # an id is never given to a second track
            max_id = max(new)
            ever |= new
        cov = store.cov
        assert np.isfinite(cov).all()
        np.testing.assert_array_equal(cov, cov.swapaxes(1, 2))
        if len(cov):
            ev = np.linalg.eigvalsh(cov)
            assert (ev[:, 0] >= -1e-9 * np.maximum(ev[:, -1], 1.0)).all()
        outputs.append((out.ids.copy(), out.boxes.copy(), out.scores.copy()))
    return outputs


@pytest.mark.parametrize("name", sorted(CONFIGS))
@settings(
    derandomize=True,
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(stream=streams())
def test_trackers_survive_random_valid_streams(name, stream):
    make = CONFIGS[name]
    first = _run(make, stream)
    second = _run(make, stream)
    for (a_ids, a_boxes, a_scores), (b_ids, b_boxes, b_scores) in zip(first, second, strict=True):
        np.testing.assert_array_equal(a_ids, b_ids)
        np.testing.assert_array_equal(a_boxes, b_boxes)
        np.testing.assert_array_equal(a_scores, b_scores)


@pytest.mark.parametrize("name", ["ut-bytetrack", "ut-ocsort", "bytetrack-numpy"])
def test_bursts_of_2000_detections(name):
    rng = np.random.default_rng(11)
    tracker = CONFIGS[name]()
    for f in range(4):
        n = 2000 if f % 2 == 0 else 3
        xy = rng.uniform(0, 4000, size=(n, 2))
        boxes = np.column_stack([xy, xy + rng.uniform(5, 60, size=(n, 2))])
        covs = np.broadcast_to(np.eye(4) * 4.0, (n, 4, 4))
        out = tracker.update(
            Detections(boxes=boxes, scores=rng.uniform(0.1, 1, n), covariances=covs)
        )
        assert len(np.unique(out.ids)) == len(out.ids)
        assert np.isfinite(out.boxes).all()
