"""The per-frame CLEAR matcher behind the error colouring."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from utrack_core.errors import UtrackError
from utrack_core.io import Annotations, read_mot_ground_truth, read_mot_results
from utrack_core.viz import ErrorCounts, clear_frame_errors, count_errors


def box(x: float, y: float = 0.0, w: float = 10.0, h: float = 20.0) -> list[float]:
    return [x, y, x + w, y + h]


def ann(ids: list[int], boxes: list[list[float]], **kw: object) -> Annotations:
    return Annotations(ids=ids, boxes=np.array(boxes, dtype=np.float64).reshape(-1, 4), **kw)


def test_hand_built_three_frames() -> None:
    g1, g2, g3 = box(0), box(100), box(200)
    gt = {f: ann([1, 2, 3], [g1, g2, g3]) for f in (1, 2)}
    gt[3] = ann([1, 2], [g1, g2])
    res = {
        1: ann([10, 20, 99], [g1, g2, box(400)]),  # gt 3 missed, track 99 on nothing
        2: ann([10, 30, 20], [g1, g2, g3]),  # gt 2: 20 -> 30 (IDSW); gt 3 first match
        3: ann([10, 11], [g2, g1]),  # gt 1: 10 -> 11, gt 2: 30 -> 10 (two IDSW)
    }
    frames = clear_frame_errors(gt, res)
    assert [f.frame for f in frames] == [1, 2, 3]
    assert [f.counts for f in frames] == [
        ErrorCounts(tp=2, fn=1, fp=1, idsw=0),
        ErrorCounts(tp=3, fn=0, fp=0, idsw=1),
        ErrorCounts(tp=2, fn=0, fp=0, idsw=2),
    ]
    assert count_errors(frames) == ErrorCounts(tp=7, fn=1, fp=1, idsw=3)
    f1, f2, f3 = frames
    assert f1.false_negative.tolist() == [False, False, True]
    assert f1.false_positive.tolist() == [False, False, True]
    np.testing.assert_array_equal(f2.matches, [[0, 0], [1, 1], [2, 2]])
    assert f2.id_switch.tolist() == [False, True, False]
    assert f2.previous_track_id.tolist() == [10, 20, -1]
    np.testing.assert_array_equal(f3.matches, [[0, 1], [1, 0]])  # (gt row, track row)
    assert f3.previous_track_id.tolist() == [10, 30]
    assert count_errors(frames).mota == pytest.approx(1 - 5 / 8)


def test_a_valid_previous_match_is_continued_over_a_better_iou() -> None:
    gt = {1: ann([1], [box(0)]), 2: ann([1], [box(0)])}
    res = {1: ann([5], [box(0)]), 2: ann([5, 6], [box(3.3), box(0.2)])}  # IoU 0.5 vs 0.96
    f2 = clear_frame_errors(gt, res)[1]
    assert f2.matches.tolist() == [[0, 0]] and f2.false_positive.tolist() == [False, True]
    assert f2.counts.idsw == 0


def test_id_switch_counts_after_a_gap() -> None:
    gt = {f: ann([1], [box(0)]) for f in (1, 2, 3, 4)}
    res = {1: ann([5], [box(0)]), 2: ann([5], [box(50)]), 3: ann([6], [box(0)]),
           4: ann([6], [box(0)])}
    counts = [f.counts for f in clear_frame_errors(gt, res)]
    assert [c.fn for c in counts] == [0, 1, 0, 0]
    assert [c.idsw for c in counts] == [0, 0, 1, 0]  # 5 ... gap ... 6 is a switch


def test_returning_to_the_same_id_after_a_gap_is_not_a_switch() -> None:
    gt = {f: ann([1], [box(0)]) for f in (1, 2, 3)}
    res = {1: ann([5], [box(0)]), 3: ann([5], [box(0)])}
    assert count_errors(clear_frame_errors(gt, res)) == ErrorCounts(tp=2, fn=1, fp=0, idsw=0)


def test_continuation_looks_past_frames_without_tracks_as_trackeval() -> None:
    # frame 2 has no tracks: TrackEval keeps frame 1's matches for the continuation bonus
    gt = {f: ann([1], [box(0)]) for f in (1, 2, 3)}
    res = {1: ann([5], [box(0)]), 3: ann([5, 6], [box(3.3), box(0.2)])}
    f3 = clear_frame_errors(gt, res)[2]
    assert f3.matches.tolist() == [[0, 0]] and f3.counts.idsw == 0


def test_iou_threshold_is_inclusive() -> None:
    gt = {1: ann([1], [box(0)])}
    res = {1: ann([1], [box(10 / 3)])}  # IoU = (20/3) / (40/3) = 0.5
    assert clear_frame_errors(gt, res)[0].counts.tp == 1
    assert clear_frame_errors(gt, res, iou_threshold=0.6)[0].counts.tp == 0


def test_mot17_preprocessing() -> None:
    labels = [1, 7, 3, 1]  # pedestrian, static person (distractor), car, pedestrian
    g = ann([1, 2, 3, 4], [box(0), box(100), box(200), box(300)], labels=labels,
            ignore=[False, False, False, True])
    r = ann([10, 20, 30], [box(0), box(100), box(200)])
    (f,) = clear_frame_errors({1: g}, {1: r})
    assert f.track_ignored.tolist() == [False, True, False]  # on the distractor
    assert f.gt_ignored.tolist() == [False, True, True, True]
    assert f.counts == ErrorCounts(tp=1, fn=0, fp=1, idsw=0)  # the car's track is an FP
    (raw,) = clear_frame_errors({1: g}, {1: r}, preprocess=False)
    assert raw.counts == ErrorCounts(tp=3, fn=0, fp=0, idsw=0)  # only conf == 0 is ignored
    (none,) = clear_frame_errors({1: g}, {1: r}, target_classes=None, distractor_classes=())
    assert none.counts == ErrorCounts(tp=3, fn=0, fp=0, idsw=0)


def test_unknown_classes_are_targets() -> None:  # MOT15 gt: label -1
    (f,) = clear_frame_errors({1: ann([1], [box(0)])}, {1: ann([4], [box(60)])})
    assert f.counts == ErrorCounts(tp=0, fn=1, fp=1, idsw=0)


def test_one_sided_and_empty_frames() -> None:
    gt = {1: ann([1, 2], [box(0), box(50)]), 3: ann([], [])}
    res = {2: ann([7], [box(0)]), 3: ann([8], [box(9)])}
    frames = clear_frame_errors(gt, res)
    assert [f.frame for f in frames] == [1, 2, 3]
    assert [f.counts for f in frames] == [
        ErrorCounts(fn=2), ErrorCounts(fp=1), ErrorCounts(fp=1)
    ]
    assert frames[0].matches.shape == (0, 2) and frames[0].id_switch.shape == (0,)
    assert clear_frame_errors({}, {}) == []
    assert count_errors([]).mota == 1.0


def test_accepts_reader_lists() -> None:
    pairs = [(1, ann([1], [box(0)])), (2, ann([1], [box(0)]))]
    assert count_errors(clear_frame_errors(pairs, pairs)).tp == 2


def test_errors() -> None:
    with pytest.raises(UtrackError, match=r"iou_threshold must lie in \(0, 1\]"):
        clear_frame_errors({}, {}, iou_threshold=0.0)
    with pytest.raises(UtrackError, match="Annotations"):
        clear_frame_errors({1: np.zeros((1, 4))}, {})  # type: ignore[dict-item]
    with pytest.raises(UtrackError, match="frame 1 appears twice"):
        clear_frame_errors([(1, ann([], [])), (1, ann([], []))], {})


@pytest.mark.parity
def test_totals_equal_trackeval_on_the_bundled_sample(tmp_path: Path, sample_dir: Path) -> None:
    pytest.importorskip("trackeval", reason="needs TrackEval (pip install 'utrack-core[eval]')")
    pytest.importorskip("scipy", reason="TrackEval needs SciPy")
    from utrack_core.eval import evaluate_mot_challenge
    from utrack_core.io.runner import build_tracker, track_file, tracker_config

    seq = sample_dir / "MOT17-09-FRCNN"
    out = tmp_path / "MOT17-09-FRCNN.txt"
    track_file(build_tracker(tracker_config("bytetrack")), seq / "det.txt", out)
    ours = count_errors(clear_frame_errors(read_mot_ground_truth(seq / "gt" / "gt.txt"),
                                           read_mot_results(out)))
    ref = evaluate_mot_challenge(sample_dir, tmp_path, sequences=["MOT17-09-FRCNN"]).combined
    assert (ours.tp, ours.fn, ours.fp, ours.idsw) == (ref.TP, ref.FN, ref.FP, ref.IDs)
    assert ours.idsw > 0 and ours.fp > 0  # the comparison exercises every kind
