"""Issue #27 part 3: the offline paths write each refined box's covariance (native format).

``utrack track --results-format native`` (with and without ``--offline``) and ``utrack
refine --format native`` from a native file: covariances are the tracker's, the smoother's
or interpolation's, and the ``filled`` column says which rows refinement added.
"""

from __future__ import annotations

import numpy as np
import pytest

from utrack_core.errors import UtrackError
from utrack_core.io import iter_frames, read_detections, read_mot_results
from utrack_core.io.runner import build_tracker, track_file, track_frames
from utrack_core.presets import baseline, uncertaintytrack
from utrack_core.refine import ORIGIN_FILLED, TrackResults, refine_tracks
from utrack_core.refine.native import read_track_results

from ..cli.test_conventions import det_file, one_error_line, run
from ..cli.test_offline import gap_det_file

TRACK = ["track", "--tracker", "bytetrack", "--quiet"]


def _raw(dets) -> TrackResults:
    """ByteTrack's own output on the file, every frame fed as the runner does."""
    pairs = iter_frames(read_detections(dets), 1, None)
    return TrackResults.from_frames(track_frames(build_tracker(baseline("bytetrack")), pairs))


def test_native_without_offline_is_the_trackers_output(tmp_path, capsys):
    dets = gap_det_file(tmp_path / "MOT17-09.txt")
    out = tmp_path / "n.txt"
    assert run(capsys, *TRACK, "--detections", dets, "--output", out,
               "--results-format", "native")[0] == 0
    back = read_track_results(out)
    want = _raw(dets)
    assert back.covariances is not None and want.covariances is not None
    np.testing.assert_array_equal(back.boxes, want.boxes)
    np.testing.assert_array_equal(back.covariances, want.covariances)
    assert back.ids.tolist() == want.ids.tolist()
    assert not (back.origin == ORIGIN_FILLED).any()


@pytest.mark.parametrize("steps", ["interpolate", "smooth", "stitch,interpolate,smooth"])
def test_native_offline_keeps_refined_covariances_and_filled_rows(tmp_path, capsys, steps):
    dets = gap_det_file(tmp_path / "MOT17-09.txt")
    common = [*TRACK, "--detections", dets, "--offline-steps", steps]
    native = ["--results-format", "native"]
    assert run(capsys, *common, "--output", tmp_path / "n.txt", *native)[0] == 0
    assert run(capsys, *common, "--output", tmp_path / "m.txt", "--decimals", "full")[0] == 0
    back = read_track_results(tmp_path / "n.txt")
    assert back.covariances is not None
    # every box has a positive-definite covariance, the four filled ones included
    assert (np.linalg.eigvalsh(back.covariances).min(axis=1) > 0).all()
    assert sorted(back.frames[back.origin == ORIGIN_FILLED].tolist()) == [12, 13, 14, 15]
    # the same rows as the MOTChallenge output of the same run
    mot = dict(read_mot_results(tmp_path / "m.txt"))
    for f in (12, 13, 14, 15):
        rows = np.sort(back.boxes[back.frames == f], axis=0)
        np.testing.assert_allclose(rows, np.sort(mot[f].boxes, axis=0), atol=1e-6)
    # and what the library computes from the tracker's own output
    want = refine_tracks(_raw(dets), steps=steps)
    order = np.lexsort((want.ids, want.frames))
    got_order = np.lexsort((back.ids, back.frames))
    assert want.covariances is not None
    np.testing.assert_array_equal(back.covariances[got_order], want.covariances[order])


def test_interpolated_covariance_is_the_documented_blend(tmp_path, capsys):
    dets = gap_det_file(tmp_path / "MOT17-09.txt")
    out = tmp_path / "n.txt"
    assert run(capsys, *TRACK, "--detections", dets, "--output", out, "--results-format",
               "native", "--offline-steps", "interpolate")[0] == 0
    r = read_track_results(out)
    assert r.covariances is not None
    filled = np.flatnonzero(r.origin == ORIGIN_FILLED)
    tid = int(r.ids[filled[0]])
    mine = r.ids == tid
    c11 = r.covariances[mine & (r.frames == 11)][0]
    c16 = r.covariances[mine & (r.frames == 16)][0]
    for f in (12, 13, 14, 15):  # (1 - t)^2 C1 + t^2 C2, t = (f - 11) / 5
        t = (f - 11) / 5
        np.testing.assert_allclose(r.covariances[mine & (r.frames == f)][0],
                                   (1 - t) ** 2 * c11 + t**2 * c16, rtol=1e-12)


def test_refine_from_a_native_file_keeps_the_trackers_covariances(tmp_path, capsys):
    dets = gap_det_file(tmp_path / "MOT17-09.txt")
    src = tmp_path / "res" / "MOT17-09.txt"
    assert run(capsys, "track", "--tracker", "ut-bytetrack", "--quiet", "--detections", dets,
               "--output", src, "--results-format", "native")[0] == 0
    out = tmp_path / "ref.txt"
    assert run(capsys, "refine", "--results", src, "--output", out, "--steps", "interpolate",
               "--format", "native", "--quiet")[0] == 0
    before, after = read_track_results(src), read_track_results(out)
    assert before.covariances is not None and after.covariances is not None
    kept = after.origin != ORIGIN_FILLED
    np.testing.assert_array_equal(np.sort(after.covariances[kept].ravel()),
                                  np.sort(before.covariances.ravel()))
    assert int((~kept).sum()) == 4


def test_native_respects_min_box_area_and_renumbering(tmp_path):
    dets = det_file(tmp_path / "MOT17-09.txt", range(1, 21))
    out = tmp_path / "n.txt"
    tracker = build_tracker(uncertaintytrack("bytetrack"))
    result = track_file(tracker, dets, out, first_frame=5, last_frame=20, renumber=True,
                        min_box_area=1e9, results_format="native")
    assert result.rows == 0 and len(read_track_results(out)) == 0
    track_file(build_tracker(uncertaintytrack("bytetrack")), dets, out, first_frame=5,
               last_frame=20, renumber=True, results_format="native")
    assert read_track_results(out).frames.min() == 1


def test_library_mistakes(tmp_path):
    dets = det_file(tmp_path / "MOT17-09.txt", range(1, 4))
    tracker = build_tracker(baseline("bytetrack"))
    with pytest.raises(UtrackError, match="give refine or offline_steps, not both"):
        track_file(tracker, dets, tmp_path / "o.txt", refine=list, offline_steps=["smooth"])
    with pytest.raises(UtrackError, match="results_format must be 'mot' or 'native', got 'csv'"):
        track_file(tracker, dets, tmp_path / "o.txt", results_format="csv")  # type: ignore[arg-type]


def test_native_with_bdd100k_is_refused(tmp_path, capsys):
    src = tmp_path / "d.json"
    src.write_text("[]")
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--format", "bdd100k",
                       "--detections", src, "--output", tmp_path / "o.json",
                       "--results-format", "native")
    assert code == 2
    assert ("--results-format native writes MOT sequences; --format bdd100k writes one "
            "Scalabel JSON") in one_error_line(err, "track")
    assert not (tmp_path / "o.json").exists()
