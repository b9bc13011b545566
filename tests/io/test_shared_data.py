"""The readers on the real MOTChallenge and BDD100K files in ``../shared/data``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.errors import FormatError
from utrack_core.io import (
    iter_frames,
    read_bdd100k,
    read_detections,
    read_mot_detections,
    read_mot_ground_truth,
    read_mot_results,
    read_seqinfo,
    write_bdd100k,
    write_detections,
    write_mot_results,
)

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
pytestmark = pytest.mark.skipif(
    not DATA.is_dir(), reason=f"shared data folder {DATA} not present (see shared/data/SOURCES.md)"
)


def _lines(path: Path) -> list[list[float]]:
    return [[float(x) for x in line.split(",")] for line in path.read_text().splitlines() if line]


def test_mot17_yolox_detections_match_a_plain_parse() -> None:
    path = DATA / "MOT17/detections/yolox_x_ablation/MOT17-09-SDP.txt"
    rows = np.array(_lines(path))
    got = list(read_detections(path))
    assert [f for f, _ in got] == sorted(set(rows[:, 0].astype(int)))
    assert sum(len(d) for _, d in got) == len(rows) == 10184
    first = rows[rows[:, 0] == 1]
    np.testing.assert_array_equal(got[0][1].boxes[:, :2], first[:, 2:4])
    np.testing.assert_array_equal(got[0][1].boxes[:, 2:], first[:, 2:4] + first[:, 4:6])
    np.testing.assert_array_equal(got[0][1].scores, first[:, 6])


def test_mot17_det_round_trips_through_our_format(tmp_path: Path) -> None:
    rng = np.random.default_rng(17)
    pairs = []
    for frame, dets in read_detections(DATA / "MOT17/detections/yolox_x_ablation/MOT17-05-SDP.txt"):
        a = rng.normal(size=(len(dets), 4, 4))
        c = a @ a.transpose(0, 2, 1) + np.eye(4)
        pairs.append((frame, dets.with_covariances(0.5 * (c + c.transpose(0, 2, 1)))))
    path = tmp_path / "MOT17-05.utrack.txt"
    write_detections(path, pairs)
    back = list(read_detections(path))
    assert len(back) == len(pairs) == 837
    assert all(f == g and a.equals(b) for (f, a), (g, b) in zip(pairs, back, strict=True))


def test_mot15_public_acf_scores_need_a_score_mode() -> None:
    path = DATA / "MOT15/train/PETS09-S2L1/det/det.txt"
    with pytest.raises(FormatError, match=r"det.txt:1: score must lie in \[0, 1\]"):
        list(read_detections(path))
    got = list(read_mot_detections(path, scores="rescale"))
    scores = np.concatenate([d.scores for _, d in got])
    assert scores.min() == 0.0 and scores.max() == 1.0


@pytest.mark.parametrize("seq", ["ADL-Rundle-6", "TUD-Campus", "Venice-2"])
def test_mot15_sort_detections(seq: str) -> None:
    path = DATA / f"MOT15/detections/sort_frcnn/{seq}/det.txt"
    info = read_seqinfo(DATA / f"MOT15/train/{seq}/seqinfo.ini")
    frames = list(iter_frames(read_detections(path), 1, info.seq_length))
    assert [f for f, _ in frames] == list(range(1, info.seq_length + 1))
    assert sum(len(d) for _, d in frames) == len(_lines(path))


def test_mot17_ground_truth() -> None:
    path = DATA / "MOT17/train/MOT17-02-FRCNN/gt/gt.txt"
    rows = np.array(_lines(path))
    gt = read_mot_ground_truth(path)
    info = read_seqinfo(DATA / "MOT17/train/MOT17-02-FRCNN/seqinfo.ini")
    assert (info.name, info.seq_length, info.frame_rate) == ("MOT17-02-FRCNN", 600, 30.0)
    assert gt[-1][0] <= info.seq_length
    assert sum(len(a) for _, a in gt) == len(rows)
    assert sum(int(a.ignore.sum()) for _, a in gt) == int((rows[:, 6] == 0).sum())
    # pedestrians to evaluate (class 1, conf 1), TrackEval's per-frame gt count
    assert sum(int(((a.labels == 1) & ~a.ignore).sum()) for _, a in gt) == int(
        ((rows[:, 7] == 1) & (rows[:, 6] == 1)).sum()
    )
    vis = np.concatenate([a.visibility for _, a in gt])
    assert 0 <= vis.min() and vis.max() <= 1


def test_mot15_ground_truth() -> None:
    gt = read_mot_ground_truth(DATA / "MOT15/train/ETH-Sunnyday/gt/gt.txt")
    assert len(gt) > 0
    assert all((a.labels == -1).all() and (a.visibility == -1).all() for _, a in gt)


def test_all_seqinfo_files() -> None:
    files = sorted(DATA.glob("MOT1[57]/train/*/seqinfo.ini"))
    assert len(files) == 18
    for path in files:
        info = read_seqinfo(path)
        assert info.name == path.parent.name
        assert info.seq_length > 0 and info.im_width > 0


def test_motmetrics_result_file_round_trip(tmp_path: Path) -> None:
    path = DATA / "MOT15/trackers/motmetrics_test/TUD-Campus.txt"
    res = read_mot_results(path)
    assert sum(len(r) for _, r in res) == len(_lines(path))
    out = tmp_path / "TUD-Campus.txt"
    write_mot_results(out, res)
    back = read_mot_results(out)
    for (f, a), (g, b) in zip(res, back, strict=True):
        assert f == g
        assert a.ids.tolist() == b.ids.tolist()
        np.testing.assert_allclose(b.boxes, a.boxes, rtol=1e-15, atol=1e-12)  # xywh rounding
        np.testing.assert_array_equal(b.scores, a.scores)


@pytest.mark.parametrize("name", ["track_sample_anns.json", "track_predictions.json"])
def test_bdd100k_sample_round_trip(tmp_path: Path, name: str) -> None:
    path = DATA / "BDD100K/box_track_sample" / name
    raw = json.loads(path.read_text())
    got = read_bdd100k(path)
    ((video, frames),) = got.items()
    assert video == "b1c66a42-6f7d68ca"
    assert [f for f, _ in frames] == [r["frameIndex"] + 1 for r in raw]
    assert sum(len(a) for _, a in frames) == sum(len(r["labels"]) for r in raw)
    crowd = sum(bool(lab.get("attributes", {}).get("crowd")) for r in raw for lab in r["labels"])
    assert sum(int(a.ignore.sum()) for _, a in frames) == crowd
    out = tmp_path / name
    write_bdd100k(out, got)
    back = read_bdd100k(out)
    assert all(a.equals(b) for (_, a), (_, b) in zip(frames, back[video], strict=True))


def test_bdd100k_predictions_as_detections() -> None:
    got = read_bdd100k(DATA / "BDD100K/box_track_sample/track_predictions.json")
    ((_, frames),) = got.items()
    dets = frames[0][1].to_detections()
    assert isinstance(dets, Detections) and len(dets) == len(frames[0][1])
