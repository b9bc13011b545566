"""benchmarks/birth_gate.py --in-sequence: each sequence's covariances from its own first half.

The protocol of issue #29's held-out crowd (docs/results_mot17.md, "Births in crowds"). What
must hold for its numbers to mean what the docs say: the ground truth and the detections
are the second half only, and the covariance model never sees a label of that half.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from utrack_core.calibration import DomainShiftWarning
from utrack_core.io import read_detections, read_mot_ground_truth, read_seqinfo
from utrack_core.trackers._relative import relative_uncertainty

from ..conftest import shared_path
from . import bench_module


def _sequence(root, wild: bool, n: int = 40):
    """Four people walking right; detections are the boxes plus score-dependent noise. With
    `wild`, the second half's ground truth (never the detections) is moved 20 px."""
    rng = np.random.default_rng(7)
    seq = root / "gt" / "SEQ-01"
    (seq / "gt").mkdir(parents=True)
    (seq / "seqinfo.ini").write_text(
        f"[Sequence]\nname=SEQ-01\nframeRate=30\nseqLength={n}\nimWidth=640\nimHeight=480\n")
    gt, det = [], []
    for f in range(1, n + 1):
        for k in range(4):
            x, y, w, h = 40.0 + 140 * k + f, 100.0 + 10 * k, 40.0 + 5 * k, 110.0 + 10 * k
            shift = 20.0 if wild and f > n // 2 + 1 else 0.0
            gt.append(f"{f},{k + 1},{x + shift},{y},{w},{h},1,1,1.0")
            score = 0.5 + 0.12 * k
            e = rng.normal(0.0, 0.01 + 0.08 * (1 - score), 4) * np.array([w, h, w, h])
            det.append(f"{f},-1,{x + e[0]:.4f},{y + e[1]:.4f},{w + e[2] - e[0]:.4f},"
                       f"{h + e[3] - e[1]:.4f},{score:.2f},-1,-1,-1")
    (seq / "gt" / "gt.txt").write_text("\n".join(gt) + "\n")
    (root / "dets").mkdir()
    (root / "dets" / "SEQ-01.txt").write_text("\n".join(det) + "\n")
    return root / "dets", root / "gt"


def _build(tmp_path, wild: bool):
    root = tmp_path / ("wild" if wild else "plain")
    dets, gt = _sequence(root, wild)
    # the people walk right: the second half lies beyond the first half's border features
    with pytest.warns(DomainShiftWarning, match="near_right"):
        return bench_module("birth_gate")._in_sequence(root / "built", dets, gt)


def test_the_second_half_is_scored_with_a_model_of_the_first(tmp_path) -> None:
    dets, gt, names = _build(tmp_path, wild=False)
    assert names == ["SEQ-01"]
    frames = [f for f, _ in read_mot_ground_truth(gt / "SEQ-01" / "gt" / "gt.txt")]
    assert (min(frames), max(frames)) == (1, 40 - (40 // 2 + 1))  # renumbered second half
    pairs = list(read_detections(dets / "SEQ-01.txt"))
    assert pairs[0][0] == 1 and pairs[-1][0] == 19
    assert all(d.covariances is not None and len(d) == 4 for _, d in pairs)


def test_no_label_of_the_scored_half_reaches_the_model(tmp_path) -> None:
    # the same detections; the second half's ground truth moved far away in one copy
    plain, _, _ = _build(tmp_path, wild=False)
    wild, gt_wild, _ = _build(tmp_path, wild=True)
    a = [d.covariances for _, d in read_detections(plain / "SEQ-01.txt")]
    b = [d.covariances for _, d in read_detections(wild / "SEQ-01.txt")]
    np.testing.assert_array_equal(np.concatenate(a), np.concatenate(b))
    # ... while the scored ground truth does differ
    ga = dict(read_mot_ground_truth(tmp_path / "plain" / "built" / "gt_second_half" / "SEQ-01"
                                    / "gt" / "gt.txt"))
    gb = dict(read_mot_ground_truth(gt_wild / "SEQ-01" / "gt" / "gt.txt"))
    assert not np.array_equal(ga[1].boxes, gb[1].boxes)


def test_the_reverse_transfer_set_carries_a_mot15_model_to_mot17(tmp_path) -> None:
    """Session 19's transfer set: the val halves' own YOLOX-X boxes and scores, with the
    covariances of a model that saw MOT15 only (another detector), so neither the boxes nor
    a MOT17 label shaped them."""
    data = shared_path("data")
    shared_path("data", "MOT15", "train")
    shared_path("data", "MOT17", "train")
    bg = bench_module("birth_gate")
    cv = bench_module("calibrated_variant")
    with pytest.warns(DomainShiftWarning):  # YOLOX-X scores lie below MOT15's fit range
        dets, gt, names = bg._mot17_mot15_model(tmp_path / "t", data)
    assert len(names) == 7 and all(n.startswith("MOT17-") for n in names)
    src = {s.name: s for s in cv.find_sequences(data / "MOT17" / "detections" / "yolox_x_ablation",
                                                data / "MOT17" / "train")}
    seq = names[0]
    raw = cv.second_half_detections(src[seq], tmp_path)
    plain = [d for _, d in read_detections(raw)]
    built = [d for _, d in read_detections(dets / f"{seq}.txt")]
    keep = [d.scores >= 0.1 for d in plain]  # apply's --min-score
    assert len(built) == len(plain)
    for p, b, k in zip(plain, built, keep, strict=True):
        np.testing.assert_array_equal(p.boxes[k], b.boxes)
        np.testing.assert_array_equal(p.scores[k], b.scores)
        assert b.covariances is not None
    frames = [f for f, _ in read_mot_ground_truth(gt / seq / "gt" / "gt.txt")]
    n = read_seqinfo(data / "MOT17" / "train" / seq / "seqinfo.ini").seq_length
    assert (min(frames), max(frames)) == (1, n - (n // 2 + 1))  # the val half, renumbered
    # the model is MOT15's: a MOT17-fitted (LOO) model gives other covariances
    with pytest.warns(DomainShiftWarning):
        loo, _, _ = cv._mot17_data(data, tmp_path / "loo")
    other = [d for _, d in read_detections(loo / f"{seq}.txt")]

    def spread(frames):  # geometric mean of the relative corner std of confident boxes
        u = np.concatenate([relative_uncertainty(d.boxes[d.scores > 0.6],
                                                 d.covariances[d.scores > 0.6]) for d in frames])
        return float(np.exp(np.log(u).mean()))

    # MOT15's Faster R-CNN boxes are looser: its model is the too-cautious one the docs say
    # (measured on MOT17-02: 2.8 times the LOO models' spread)
    assert spread(built) > 2.0 * spread(other)


def test_rows_named_r_as_given_take_the_detector_r_unscaled() -> None:
    """Since session 19 the calibrated ByteTrack preset guards its scale: the benchmark rows
    that compare with the detector's R as given must say covariance_scale="fixed"."""
    rows = dict(bench_module("birth_gate")._configs("bytetrack"))
    assert rows["calibrated preset"].uncertainty.covariance_scale == "guarded"
    given = rows["calibrated, R as given (before session 19)"]
    assert given.uncertainty.covariance_scale == "fixed"
    assert given == dataclasses.replace(rows["calibrated preset"], uncertainty=dataclasses.replace(
        rows["calibrated preset"].uncertainty, covariance_scale="fixed"))
    assert bench_module("self_calibration")._as_given() == given
