"""Interpolation against a plain re-statement of ByteTrack's ``tools/interpolation.py`` ``dti``."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core.io import read_mot_results
from utrack_core.refine import ORIGIN_FILLED, RefineConfig, TrackResults, interpolate_tracks

from ..conftest import shared_path


def dti_restated(table: np.ndarray, n_min: int, n_dti: int) -> np.ndarray:
    """The rules of the official dti(), one loop per track, on (R, 10) rows frame,id,x,y,w,h,s..."""
    out = [np.zeros((0, 10))]
    for track_id in range(int(table[:, 1].min()), int(table[:, 1].max()) + 1):
        rows = table[table[:, 1] == track_id]
        if not len(rows):
            continue
        added = []
        if len(rows) > n_min:
            for i in range(1, len(rows)):
                f1, f2 = rows[i - 1, 0], rows[i, 0]
                if 1 < f2 - f1 < n_dti:
                    for j in range(1, int(f2 - f1 - 1) + 1):
                        f = j + f1
                        box = (f - f1) * (rows[i, 2:6] - rows[i - 1, 2:6]) / (f2 - f1) + rows[
                            i - 1, 2:6
                        ]
                        added.append([f, track_id, *box, 1, -1, -1, -1])
        out.append(rows)
        if added:
            out.append(np.array(added))
    stacked = np.vstack(out)
    return stacked[stacked[:, 0].argsort()]


def results_of(path) -> TrackResults:
    return TrackResults.from_frames(read_mot_results(path))


def xywh(boxes: np.ndarray) -> np.ndarray:
    return np.column_stack([boxes[:, :2], boxes[:, 2:] - boxes[:, :2]])


@pytest.mark.parametrize("variant", ["bytetrack_plain", "bytetrack_official", "ocsort_plain"])
@pytest.mark.parametrize("seq", ["MOT17-02-FRCNN", "MOT17-09-FRCNN", "MOT17-13-FRCNN"])
@pytest.mark.parametrize(("n_min", "n_dti"), [(5, 20), (25, 20), (5, 5)])
def test_matches_the_reference_rules_on_real_results(variant, seq, n_min, n_dti):
    path = shared_path("reference", variant, f"{seq}.txt")
    table = np.loadtxt(path, delimiter=",", dtype=np.float64)
    want = dti_restated(table, n_min, n_dti)
    cfg = RefineConfig(interpolate_min_rows=n_min, interpolate_max_step=n_dti)
    got = interpolate_tracks(results_of(path), config=cfg)
    assert len(want) > len(table)  # something was filled
    np.testing.assert_array_equal(got.frames, want[:, 0])  # same rows in the same order
    np.testing.assert_array_equal(got.ids, want[:, 1])
    np.testing.assert_array_equal(got.scores, want[:, 6])
    # x + w and back loses at most an ulp or two of the file's xywh
    np.testing.assert_allclose(xywh(got.boxes), want[:, 2:6], rtol=0, atol=1e-9)
    tracked = {(f, i) for f, i in table[:, :2].astype(int).tolist()}
    is_new = [(f, i) not in tracked for f, i in want[:, :2].astype(int).tolist()]
    np.testing.assert_array_equal(got.origin == ORIGIN_FILLED, is_new)


def test_golden_gap_and_covariance():
    # 6 rows at frames 1-6, then frame 10: step 4 fills 7, 8, 9 at t = 1/4, 2/4, 3/4
    frames = [1, 2, 3, 4, 5, 6, 10]
    boxes = [[0, 0, 10, 10]] * 6 + [[8, 4, 20, 14]]
    covs = [np.eye(4) * 4.0] * 6 + [np.eye(4) * 8.0]
    r = TrackResults.from_arrays(frames, [1] * 7, boxes, scores=[0.9] * 7, covariances=covs)
    out = interpolate_tracks(r)
    assert out.frames.tolist() == list(range(1, 11))
    filled = out.take(out.origin == ORIGIN_FILLED)
    # x: 0 + t * 8; w: 10 + t * 2 -> x2 = 2 * 1 + 10.5 = 12.5 at t = 1/4
    assert filled.boxes[0].tolist() == [2.0, 1.0, 12.5, 11.0]
    assert filled.scores.tolist() == [1.0, 1.0, 1.0]
    # (1 - t)^2 * 4 + t^2 * 8 at t = 1/2 = 1 + 2
    assert filled.covariances[1, 0, 0] == pytest.approx(3.0)
    assert (filled.detection_index == -1).all()


def test_short_tracks_and_long_gaps_are_left_alone():
    # 5 rows is not more than n_min = 5; a step of 20 is not < n_dti = 20
    short = TrackResults.from_arrays([1, 2, 3, 4, 8], [1] * 5, [[0, 0, 1, 1]] * 5)
    assert len(interpolate_tracks(short)) == 5
    long_gap = TrackResults.from_arrays([1, 2, 3, 4, 5, 6, 26], [1] * 7, [[0, 0, 1, 1]] * 7)
    assert len(interpolate_tracks(long_gap)) == 7
    just = TrackResults.from_arrays([1, 2, 3, 4, 5, 6, 25], [1] * 7, [[0, 0, 1, 1]] * 7)
    assert len(interpolate_tracks(just)) == 7 + 18


def test_empty():
    empty = TrackResults.from_arrays([], [], np.zeros((0, 4)))
    assert len(interpolate_tracks(empty)) == 0
