"""TrackResults, RefineConfig and the native track results format: round trips and errors."""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core.errors import FormatError, UtrackError
from utrack_core.io import write_detections
from utrack_core.io.runner import build_tracker, track_frames
from utrack_core.presets import baseline
from utrack_core.refine import (
    ORIGIN_FILLED,
    RefineConfig,
    TrackResults,
    parse_steps,
    refine_frames,
    refine_tracks,
)
from utrack_core.refine.native import read_track_results, write_track_results


def some_results(rng: np.random.Generator, with_covs: bool = True) -> TrackResults:
    frames = np.repeat(np.arange(1, 11), 2)
    ids = np.tile([3, 8], 10)
    xy = rng.uniform(0, 500, (20, 2))
    boxes = np.column_stack([xy, xy + rng.uniform(10, 80, (20, 2))])
    a = rng.normal(size=(20, 4, 4))
    covs = a @ a.transpose(0, 2, 1) + np.eye(4) if with_covs else None
    return TrackResults.from_arrays(frames, ids, boxes, scores=rng.uniform(0, 1, 20),
                                    covariances=covs, origin=(np.arange(20) % 7 == 0) * 1,
                                    labels=np.tile([0, 2], 10))


@pytest.mark.parametrize("with_covs", [True, False])
def test_native_round_trip_is_exact(tmp_path, with_covs):
    r = some_results(np.random.default_rng(0), with_covs)
    r = r.replace_columns(scores=np.where(np.arange(20) == 4, -1.0, r.scores))
    write_track_results(tmp_path / "t.txt", r)
    back = read_track_results(tmp_path / "t.txt")
    for name in ("frames", "ids", "boxes", "scores", "labels", "origin"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name), err_msg=name)
    if with_covs:  # the file stores the upper triangle of symmetric matrices
        np.testing.assert_array_equal(back.covariances, r.covariances)
    else:
        assert back.covariances is None
    assert back.scores[4] == -1.0 and (back.origin == ORIGIN_FILLED).sum() == 3


def test_a_detection_file_is_not_track_results(tmp_path):
    from utrack_core import Detections

    write_detections(tmp_path / "d.txt", [(1, Detections(boxes=[[0, 0, 1, 1]], scores=[0.5]))])
    with pytest.raises(FormatError, match=r"d.txt:2: a native results file needs the column "
                       r"'extra:id' \(a detections file has none: track it with utrack track\)"):
        read_track_results(tmp_path / "d.txt")


def test_tracker_output_through_refine_frames_keeps_shapes():
    rng = np.random.default_rng(3)
    from utrack_core import Detections

    frames = [(f, Detections(boxes=[[10 + 3 * f, 20, 50 + 3 * f, 120]], scores=[0.9],
                             covariances=[np.eye(4) * rng.uniform(1, 4)]))
              for f in range(1, 21) if f not in (8, 9)]
    pairs = list(track_frames(build_tracker(baseline("bytetrack")), frames))
    out = refine_frames(pairs, steps="smooth")
    assert [f for f, _ in out] == list(range(1, 21))  # frames 8 and 9 filled
    filled = [t for f, t in out if f in (8, 9)]
    assert all(t.detection_index.tolist() == [-1] for t in filled)
    assert all(np.linalg.eigvalsh(t.covariances[0]).min() > 0 for _, t in out)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"interpolate_min_rows": -1}, r"RefineConfig.interpolate_min_rows must be an int >= 0"),
        ({"stitch_max_gap": 2.5}, r"RefineConfig.stitch_max_gap must be an int >= 0, got 2.5"),
        ({"stitch_gate": 0.0}, r"RefineConfig.stitch_gate must be > 0, got 0.0"),
        ({"smooth_measurement_noise": "jacobian"},
         r"smooth_measurement_noise must be 'fixed' or 'covariance', got 'jacobian'"),
    ],
)
def test_config_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        RefineConfig(**kwargs)


def test_results_errors():
    with pytest.raises(UtrackError, match=r"a track id appears twice in one frame"):
        TrackResults.from_arrays([1, 1], [5, 5], [[0, 0, 1, 1]] * 2)
    with pytest.raises(UtrackError, match=r"TrackResults.boxes contains NaN or inf"):
        TrackResults.from_arrays([1], [5], [[0, 0, np.nan, 1]])
    with pytest.raises(UtrackError, match=r"TrackResults.ids must have shape \(2,\)"):
        TrackResults.from_arrays([1, 2], [5], [[0, 0, 1, 1]] * 2)


def test_steps_errors_and_recommended():
    assert parse_steps("recommended") == ("smooth",)
    assert parse_steps(["stitch", "interpolate", "smooth"]) == ("stitch", "interpolate", "smooth")
    with pytest.raises(UtrackError, match=r"no offline step given"):
        parse_steps([])
    with pytest.raises(UtrackError, match=r"out of order"):
        refine_tracks(some_results(np.random.default_rng(1)), steps=("smooth", "stitch"))
