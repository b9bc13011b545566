"""TrackEval wrapper: tiny golden scenarios, reference parity, folder hygiene, errors."""

from __future__ import annotations

import gc
import json
import math
from pathlib import Path

import pytest

from utrack_core.errors import FormatError, UtrackError
from utrack_core.eval import DEFAULT_COLUMNS, EvaluationResult, evaluate_mot_challenge

pytest.importorskip("trackeval")

# --- a tiny scenario with the arithmetic written out ----------------------------------

# Two pedestrians (ids 1, 2) in all 3 frames, and a static person (class 7, a distractor)
# in frame 1. Boxes are 10x10 and far apart, so every IoU is 1 or 0.
GT = (
    "".join(f"{f},1,0,0,10,10,1,1,1\n{f},2,100,0,10,10,1,1,1\n" for f in (1, 2, 3))
    + "1,3,200,0,10,10,1,7,1\n"
)
PERFECT = "".join(f"{f},7,0,0,10,10,1,-1,-1,-1\n{f},8,100,0,10,10,1,-1,-1,-1\n" for f in (1, 2, 3))
# Track 7 follows gt 1 in frames 1-2, track 9 takes over in frame 3 (one switch); track 8
# follows gt 2; track 10 sits on the static person (removed by preprocessing); track 11
# is a false positive in frame 1.
FLAWED = (
    "1,7,0,0,10,10,1,-1,-1,-1\n2,7,0,0,10,10,1,-1,-1,-1\n3,9,0,0,10,10,1,-1,-1,-1\n"
    + "".join(f"{f},8,100,0,10,10,1,-1,-1,-1\n" for f in (1, 2, 3))
    + "1,10,200,0,10,10,1,-1,-1,-1\n1,11,300,0,10,10,1,-1,-1,-1\n"
)


def _write_case(root: Path, results: str, *, gt: str = GT, n: int = 3) -> tuple[Path, Path]:
    seq = root / "gt" / "SEQ-01"
    (seq / "gt").mkdir(parents=True)
    (seq / "gt" / "gt.txt").write_text(gt)
    (seq / "seqinfo.ini").write_text(f"[Sequence]\nname=SEQ-01\nseqLength={n}\n")
    res = root / "results"
    res.mkdir()
    (res / "SEQ-01.txt").write_text(results)
    return root / "gt", res


def test_perfect_tracker_scores_100(tmp_path: Path) -> None:
    r = evaluate_mot_challenge(*_write_case(tmp_path, PERFECT))
    c = r.combined
    assert (c.HOTA, c.DetA, c.AssA, c.MOTA, c.IDF1) == pytest.approx((100.0,) * 5)
    assert (c.TP, c.FP, c.FN, c.IDs) == (6, 0, 0, 0)
    assert list(r.sequences) == ["SEQ-01"]
    assert r.classes == ("pedestrian",)


def test_flawed_tracker_golden(tmp_path: Path) -> None:
    c = evaluate_mot_challenge(*_write_case(tmp_path, FLAWED)).combined
    # track 10 on the distractor is dropped: TP 6, FP 1 (track 11), FN 0, one switch
    assert (c.TP, c.FP, c.FN, c.IDs) == (6, 1, 0, 1)
    assert c.MOTA == pytest.approx(100 * (6 - 1 - 1) / 6)  # 1 - (FN + FP + IDs) / GT
    # best id map gt1<->7 (2 boxes), gt2<->8 (3): IDTP 5, IDFP 7 - 5 = 2, IDFN 6 - 5 = 1
    assert (c.IDTP, c.IDFP, c.IDFN) == (5, 2, 1)
    assert c.IDF1 == pytest.approx(100 * 2 * 5 / (2 * 5 + 2 + 1))


def test_without_preprocessing_the_distractor_counts(tmp_path: Path) -> None:
    c = evaluate_mot_challenge(*_write_case(tmp_path, FLAWED), preprocess=False).combined
    # the static person is now gt that track 10 hits: TP 7, FP 1, one switch
    assert (c.TP, c.FP, c.FN, c.IDs) == (7, 1, 0, 1)
    assert c.MOTA == pytest.approx(100 * (7 - 1 - 1) / 7)


def test_empty_result_file_is_all_misses(tmp_path: Path) -> None:
    c = evaluate_mot_challenge(*_write_case(tmp_path, "")).combined
    assert (c.TP, c.FP, c.FN, c.IDs, c.Dets) == (0, 0, 6, 0, 0)
    assert c.HOTA == 0.0
    assert c.MOTA == 0.0


def test_nothing_printed_or_written(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    gt, res = _write_case(tmp_path, FLAWED)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    evaluate_mot_challenge(gt, res)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    out, err = capfd.readouterr()
    assert out == ""
    assert err == ""


def test_to_dict_shape(tmp_path: Path) -> None:
    r = evaluate_mot_challenge(*_write_case(tmp_path, FLAWED))
    d = json.loads(json.dumps(r.to_dict()))  # JSON-serialisable
    assert set(DEFAULT_COLUMNS) <= set(d["combined"])
    assert set(DEFAULT_COLUMNS) <= set(d["sequences"]["SEQ-01"])
    assert d["combined"]["IDs"] == 1
    assert isinstance(d["combined"]["FP"], int)
    assert d["combined"]["MOTA"] == pytest.approx(66.66666666666667)
    assert d["per_class"]["pedestrian"]["combined"] == d["combined"]
    assert "m_metrics" not in d


# --- errors ---------------------------------------------------------------------------


def test_missing_result_file(tmp_path: Path) -> None:
    gt, res = _write_case(tmp_path, PERFECT)
    (res / "SEQ-01.txt").unlink()
    with pytest.raises(UtrackError, match=r"missing result file\(s\) .*SEQ-01\.txt"):
        evaluate_mot_challenge(gt, res)


def test_missing_seqinfo(tmp_path: Path) -> None:
    gt, res = _write_case(tmp_path, PERFECT)
    (gt / "SEQ-01" / "seqinfo.ini").unlink()
    with pytest.raises(UtrackError, match=r"missing seqinfo\.ini"):
        evaluate_mot_challenge(gt, res)


def test_missing_gt_file(tmp_path: Path) -> None:
    gt, res = _write_case(tmp_path, PERFECT)
    (gt / "SEQ-01" / "gt" / "gt.txt").unlink()
    with pytest.raises(UtrackError, match=r"missing ground-truth file\(s\)"):
        evaluate_mot_challenge(gt, res)


def test_missing_folders(tmp_path: Path) -> None:
    gt, res = _write_case(tmp_path, PERFECT)
    with pytest.raises(UtrackError, match=r"results folder .* does not exist"):
        evaluate_mot_challenge(gt, tmp_path / "nope")
    with pytest.raises(UtrackError, match=r"ground-truth folder .* does not exist"):
        evaluate_mot_challenge(tmp_path / "nope", res)
    with pytest.raises(UtrackError, match="not found"):
        evaluate_mot_challenge(gt, res, sequences=["SEQ-02"])
    with pytest.raises(UtrackError, match="must be a list of names"):
        evaluate_mot_challenge(gt, res, sequences="SEQ-01")


def test_bad_seqinfo(tmp_path: Path) -> None:
    gt, res = _write_case(tmp_path, PERFECT)
    (gt / "SEQ-01" / "seqinfo.ini").write_text("[Sequence]\nname=SEQ-01\n")
    with pytest.raises(FormatError, match="no seqLength"):
        evaluate_mot_challenge(gt, res)


def test_frame_beyond_seq_length(tmp_path: Path) -> None:
    gt, res = _write_case(tmp_path, PERFECT + "4,7,0,0,10,10,1,-1,-1,-1\n")
    with pytest.raises(UtrackError, match=r"SEQ-01\.txt: has frame 4, beyond seqLength=3 of "):
        evaluate_mot_challenge(gt, res)


def test_negative_ids_are_named_before_trackeval(tmp_path: Path) -> None:
    # TrackEval indexes its id maps by id: it crashed ("negative dimensions", IndexError)
    gt, res = _write_case(tmp_path / "r", PERFECT.replace("3,8,", "3,-8,"))
    with pytest.raises(UtrackError, match=r"SEQ-01\.txt:6: track id must be an integer >= 0"):
        evaluate_mot_challenge(gt, res)
    bad_gt = GT.replace("\n2,1,", "\n2,-1,", 1)  # line 3: frame 2, person 1
    assert bad_gt.splitlines()[2].startswith("2,-1,")
    gt, res = _write_case(tmp_path / "g", PERFECT, gt=bad_gt)
    with pytest.raises(UtrackError, match=r"gt\.txt:3: track id must be >= 0, got -1"):
        evaluate_mot_challenge(gt, res)
    # rows TrackEval drops before building its id map may carry any id: zero-marked ones,
    # and with its preprocessing other classes (here a distractor, class 8)
    ignored = GT + "1,-1,300,0,10,10,0,1,1\n2,-2,400,0,10,10,1,8,1\n"
    gt, res = _write_case(tmp_path / "i", PERFECT, gt=ignored)
    assert evaluate_mot_challenge(gt, res).combined.HOTA == pytest.approx(100.0)
    with pytest.raises(UtrackError, match=r"gt\.txt:9: track id must be >= 0, got -2"):
        evaluate_mot_challenge(gt, res, preprocess=False)


def test_unreadable_result_line(tmp_path: Path) -> None:
    gt, res = _write_case(tmp_path, PERFECT + "oops\n")
    # checked before TrackEval, which would name no line
    with pytest.raises(UtrackError, match=r"SEQ-01\.txt:7: expected 10 comma-separated columns"):
        evaluate_mot_challenge(gt, res)
    gc.collect()


def test_duplicate_id_in_a_frame(tmp_path: Path) -> None:
    gt, res = _write_case(tmp_path, PERFECT + "1,7,50,0,10,10,1,-1,-1,-1\n")
    with pytest.raises(UtrackError, match=r"SEQ-01\.txt:7: track id 7 appears twice in frame 1"):
        evaluate_mot_challenge(gt, res)


def test_nan_in_a_result_file_names_file_and_line(tmp_path: Path) -> None:
    # TrackEval's own failure is a traceback ("matrix contains invalid numeric entries")
    gt, res = _write_case(tmp_path, PERFECT + "2,9,nan,0,10,10,1,-1,-1,-1\n")
    with pytest.raises(UtrackError, match=r"SEQ-01\.txt:7: box x,y,w,h contains NaN or inf"):
        evaluate_mot_challenge(gt, res)


def test_bad_benchmark(tmp_path: Path) -> None:
    with pytest.raises(UtrackError, match="benchmark must be one of"):
        evaluate_mot_challenge(tmp_path, tmp_path, benchmark="KITTI")  # type: ignore[arg-type]


# --- parity with TrackEval's own numbers on the reference results ---------------------

FLOAT_KEYS = ("HOTA", "DetA", "AssA", "MOTA", "IDF1")


def _check_against_summary(result: EvaluationResult, expected: dict[str, dict[str, float]]) -> None:
    assert sorted(result.sequences) == sorted(k for k in expected if k != "COMBINED_SEQ")
    rows = {**result.sequences, "COMBINED_SEQ": result.combined}
    for name, scores in rows.items():
        want = expected[name]
        for key in FLOAT_KEYS:
            got = getattr(scores, key)
            assert math.isclose(got, want[key], rel_tol=0.0, abs_tol=1e-9), (
                name,
                key,
                got,
                want[key],
            )
        got_counts = (scores.FP, scores.FN, scores.IDs, scores.TP)
        assert got_counts == (want["FP"], want["FN"], want["IDSW"], want["TP"]), name


def _parity(reference_dir: Path, variant: str) -> None:
    summary = json.loads((reference_dir / "trackeval_summary.json").read_text())
    listing = sorted(p.name for p in (reference_dir / variant).iterdir())
    result = evaluate_mot_challenge(reference_dir / "gt_val_half", reference_dir / variant)
    _check_against_summary(result, summary[variant])
    assert sorted(p.name for p in (reference_dir / variant).iterdir()) == listing


@pytest.mark.parity
@pytest.mark.parametrize("variant", ["bytetrack_plain", "ocsort_plain"])
def test_reference_parity(reference_dir: Path, variant: str) -> None:
    _parity(reference_dir, variant)


@pytest.mark.parity
@pytest.mark.slow
@pytest.mark.parametrize("variant", ["bytetrack_official", "ocsort_official"])
def test_reference_parity_official(reference_dir: Path, variant: str) -> None:
    _parity(reference_dir, variant)


@pytest.mark.parity
def test_half_val_built_from_train_gives_reference_numbers(
    mot17_train: Path, reference_dir: Path, tmp_path: Path
) -> None:
    from utrack_core.eval import write_half_split_gt

    summary = json.loads((reference_dir / "trackeval_summary.json").read_text())["bytetrack_plain"]
    seq = "MOT17-09-FRCNN"
    write_half_split_gt(mot17_train, tmp_path, sequences=[seq])
    r = evaluate_mot_challenge(tmp_path, reference_dir / "bytetrack_plain")
    assert list(r.sequences) == [seq]
    assert r.combined.HOTA == pytest.approx(summary[seq]["HOTA"], abs=1e-9)
    assert r.combined.IDs == summary[seq]["IDSW"]
