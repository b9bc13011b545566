"""Issue #26: `utrack eval`'s last silent wrong answers, `--split`, and `utrack gt split`.

Every test writes real files in ``tmp_path`` and runs ``main(argv)`` in-process; a mistake
must exit non-zero with one line naming the file and line (or frame) and the fix, never a
traceback or TrackEval's raw message, and never exit 0 with scores of the wrong rules.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from utrack_core.cli import main

from ..conftest import shared_path
from .test_conventions import one_error_line, run

pytest.importorskip("trackeval")

SEQ = "SEQ-01"
# Two pedestrians in each of 5 frames, and a static person (class 7, a distractor) in frame 4.
GT17 = "".join(f"{f},1,0,0,10,10,1,1,1\n{f},2,100,0,10,10,1,1,1\n" for f in range(1, 6)) + (
    "4,3,200,0,10,10,1,7,1\n"
)
# The same people in MOT15's layout: conf, then world coordinates X, Y, Z (-1: none).
GT15 = "".join(f"{f},1,0,0,10,10,1,-1,-1,-1\n{f},2,100,0,10,10,1,-1,-1,-1\n" for f in range(1, 6))


def results(frames: range, *, offset: int = 0) -> str:
    """Perfect tracks of the two pedestrians in `frames`, written as frames - `offset`."""
    return "".join(
        f"{f - offset},7,0,0,10,10,1,-1,-1,-1\n{f - offset},8,100,0,10,10,1,-1,-1,-1\n"
        for f in frames
    )


def case(root: Path, gt: str, res: str, *, length: int = 5) -> tuple[Path, Path]:
    """A gt folder with one sequence of `length` frames and a results folder for it."""
    seq = root / "gt" / SEQ
    (seq / "gt").mkdir(parents=True)
    (seq / "gt" / "gt.txt").write_text(gt)
    (seq / "seqinfo.ini").write_text(f"[Sequence]\nname={SEQ}\nframeRate=30\nseqLength={length}\n")
    (root / "res").mkdir()
    (root / "res" / f"{SEQ}.txt").write_text(res)
    return root / "gt", root / "res"


def scores(capsys: pytest.CaptureFixture[str], *argv: object) -> dict[str, object]:
    code, out, err = run(capsys, "eval", *argv, "--print-json", "--quiet")
    assert code == 0, err
    data: dict[str, object] = json.loads(out)
    return data


# ------------------------------------------------------------------ gt layout vs --benchmark
def test_mot17_gt_under_mot15_rules_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt, res = case(tmp_path, GT17, results(range(1, 6)) + "4,9,200,0,10,10,1,-1,-1,-1\n")
    # the MOT17 rules drop the box on the static person; the MOT15 rules would count it as FP
    assert scores(capsys, "--gt", gt, "--results", res)["combined"]["FP"] == 0  # type: ignore[index]
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res, "--benchmark", "MOT15")
    line = one_error_line(err, "eval")
    assert code == 1
    assert f"{gt / SEQ / 'gt' / 'gt.txt'}:1: 9 columns" in line
    assert "MOT16/17/20 ground truth" in line and "use --benchmark MOT17" in line


def test_mot15_gt_under_mot17_rules_names_benchmark_mot15(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt, res = case(tmp_path, GT15, results(range(1, 6)))
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res)
    line = one_error_line(err, "eval")
    assert code == 1 and "gt.txt:1: 10 columns" in line and "use --benchmark MOT15" in line
    assert "invalid gt classes" not in line
    data = scores(capsys, "--gt", gt, "--results", res, "--benchmark", "MOT15")
    assert data["combined"]["HOTA"] == pytest.approx(100.0)  # type: ignore[index]


def test_shared_mot15_gt_default_benchmark(capsys: pytest.CaptureFixture[str]) -> None:
    # was: TrackEval's "invalid gt classes ... -1" naming no file and no option
    train = shared_path("data", "MOT15", "train")
    res = shared_path("data", "MOT15", "trackers", "motmetrics_test")
    code, _, err = run(capsys, "eval", "--gt", train, "--results", res,
                       "--sequences", "TUD-Campus")
    line = one_error_line(err, "eval")
    assert code == 1 and "TUD-Campus/gt/gt.txt:1: 10 columns" in line
    assert "--benchmark MOT15" in line and "TrackEval" not in line


def test_shared_mot17_gt_with_benchmark_mot15(capsys: pytest.CaptureFixture[str]) -> None:
    # was: exit 0 with HOTA 67.80 -> 67.39 and FP 2537 -> 3219 (distractors counted)
    half = shared_path("reference", "gt_val_half")
    res = shared_path("reference", "bytetrack_official")
    code, out, err = run(capsys, "eval", "--gt", half, "--results", res, "--benchmark", "MOT15")
    line = one_error_line(err, "eval")
    assert code == 1 and out == "" and "MOT17-02-FRCNN/gt/gt.txt:1: 9 columns" in line
    assert "--benchmark MOT17" in line


def test_gt_class_outside_the_mot_classes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt, res = case(tmp_path, GT17.replace("\n2,1,0,0,10,10,1,1,1\n", "\n2,1,0,0,10,10,1,14,1\n"),
                   results(range(1, 6)))
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res)
    line = one_error_line(err, "eval")
    assert code == 1 and "gt.txt:3: class 14 is not a MOTChallenge class" in line


# ----------------------------------------------------------------------- TrackEval's refusals
def test_gt_longer_than_seq_length_names_the_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: TrackEval's list of every extra frame (2 KB on a real sequence), naming no line
    long_gt = "".join(f"{f},1,0,0,10,10,1,1,1\n" for f in range(1, 400))
    gt, res = case(tmp_path, long_gt, results(range(1, 6)), length=5)
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res)
    line = one_error_line(err, "eval")
    assert code == 1 and len(line) < 500
    assert "gt.txt:6: frame 6 is beyond seqLength=5" in line and "runs to frame 399" in line
    assert "utrack gt split" in line


def test_result_class_column_above_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # was: TrackEval's "Non pedestrian class (3) found in sequence SEQ-01 at timestep 1"
    res_text = results(range(1, 6)).replace("2,8,100,0,10,10,1,-1,", "2,8,100,0,10,10,1,3,", 1)
    gt, res = case(tmp_path, GT17, res_text)
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res)
    line = one_error_line(err, "eval")
    assert code == 1 and f"{SEQ}.txt:4: column 8 is 3" in line and "hold -1 there" in line


def test_trackeval_reason_is_one_short_line() -> None:
    import trackeval

    from utrack_core.errors import UtrackError
    from utrack_core.eval._trackeval import trackeval_errors

    reason = "data contains the following invalid timesteps: " + ", \n".join(map(str, range(900)))
    with pytest.raises(UtrackError) as info, trackeval_errors(trackeval, "res against gt"):
        raise trackeval.utils.TrackEvalException(reason)
    message = str(info.value)
    assert "\n" not in message and len(message) < 320 and message.endswith("...")
    assert message.startswith("TrackEval could not evaluate res against gt: data contains")


# ----------------------------------------------------------------------------- eval --split
def test_split_scores_the_half_as_its_gt(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # n = 5: the second half is frames 4-5, written as 1-2 by `utrack track --split`
    gt, res = case(tmp_path, GT17, results(range(4, 6), offset=3) + "2,9,300,0,10,10,1,-1,-1,-1\n")
    by_split = scores(capsys, "--gt", gt, "--results", res, "--split", "second-half")
    combined = by_split["combined"]
    assert (combined["TP"], combined["FP"], combined["FN"]) == (4, 1, 0)  # type: ignore[index]
    code, _, err = run(capsys, "gt", "split", "--gt", gt, "--split", "second-half",
                       "--output", tmp_path / "half", "--quiet")
    assert code == 0, err
    assert (tmp_path / "half" / SEQ / "seqinfo.ini").read_text().endswith("seqLength=2\n")
    assert scores(capsys, "--gt", tmp_path / "half", "--results", res) == by_split


def test_split_with_results_of_whole_sequences(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt, res = case(tmp_path, GT17, results(range(1, 6)))
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res, "--split", "second-half")
    line = one_error_line(err, "eval")
    assert code == 1 and f"{SEQ}.txt: has frame 5, beyond the 2 frames of the second-half" in line
    assert "original frames 4-5 of seqLength=5" in line and "need --split all" in line


def test_half_results_without_split_point_at_split(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt, res = case(tmp_path, GT17, results(range(4, 6), offset=3))
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res)
    line = one_error_line(err, "eval")
    assert code == 1 and "results cover frames 1-2, 40 % of the ground truth's frames 1-5" in line
    assert "--split second-half" in line and "gt_val_half" not in line


def test_split_needs_mot_format(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "gt.json").write_text("[]")
    code, _, err = run(capsys, "eval", "--format", "bdd100k", "--gt", tmp_path / "gt.json",
                       "--results", tmp_path / "gt.json", "--split", "second-half")
    assert code == 2 and "--split needs --format mot" in one_error_line(err, "eval")


def test_split_of_a_too_short_sequence(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gt, res = case(tmp_path, "1,1,0,0,10,10,1,1,1\n", "", length=1)
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res, "--split", "second-half",
                       "--allow-partial")
    line = one_error_line(err, "eval")
    assert code == 1 and f"sequence {SEQ}: the second_half split of its frames is empty" in line


# ------------------------------------------------------------------------------ gt split
def test_gt_split_output_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gt, _ = case(tmp_path, GT17, "")
    out = tmp_path / "half"
    argv = ["gt", "split", "--gt", gt, "--split", "first-half", "--output", out]
    assert run(capsys, *argv)[0] == 0
    first = (out / SEQ / "gt" / "gt.txt").read_text()
    assert first.splitlines()[0] == "1,1,0,0,10,10,1,1,1.000000" and len(first.splitlines()) == 6
    code, _, err = run(capsys, *argv)
    line = one_error_line(err, "gt")
    assert code == 1 and "already holds" in line and "pass --overwrite" in line
    assert run(capsys, *argv, "--overwrite")[0] == 0
    assert sorted(p.name for p in out.rglob("*")) == ["SEQ-01", "gt", "gt.txt", "seqinfo.ini",
                                                       "seqmap.txt"]  # no temporary files
    code, _, err = run(capsys, "gt", "split", "--gt", gt, "--split", "second-half",
                       "--output", gt)
    assert code == 1 and "is the --gt folder" in one_error_line(err, "gt")
    code, _, err = run(capsys, "gt", "split", "--gt", tmp_path / "nope", "--split", "all",
                       "--output", tmp_path / "o")
    assert code == 1 and "no such folder" in one_error_line(err, "gt")


def test_gt_split_refuses_bad_gt_before_writing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt, _ = case(tmp_path, GT17 + "9,1,0,0,10,10,1,1,1\n", "")
    code, _, err = run(capsys, "gt", "split", "--gt", gt, "--split", "second-half",
                       "--output", tmp_path / "half")
    line = one_error_line(err, "gt")
    assert code == 1 and "gt.txt:12: frame 9 is beyond seqLength=5" in line
    assert not (tmp_path / "half" / SEQ).exists()


def test_gt_split_keeps_mot15_rows(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    world = GT15.replace("5,2,100,0,10,10,1,-1,-1,-1", "5,2,100,0,10,10,1,1.5,2,0")
    gt, res = case(tmp_path, world, results(range(4, 6), offset=3))
    code, _, err = run(capsys, "gt", "split", "--gt", gt, "--split", "second-half",
                       "--output", tmp_path / "half")
    assert code == 0, err
    assert (tmp_path / "half" / SEQ / "gt" / "gt.txt").read_text() == (
        "1,1,0,0,10,10,1,-1,-1,-1\n1,2,100,0,10,10,1,-1,-1,-1\n"
        "2,1,0,0,10,10,1,-1,-1,-1\n2,2,100,0,10,10,1,1.5,2,0\n"
    )
    data = scores(capsys, "--gt", gt, "--results", res, "--split", "second-half",
                  "--benchmark", "MOT15")
    assert data["combined"]["HOTA"] == pytest.approx(100.0)  # type: ignore[index]


def test_gt_split_reproduces_gt_val_half(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    train = shared_path("data", "MOT17", "train")
    ref = shared_path("reference", "gt_val_half")
    out = tmp_path / "gt_val_half"
    code, _, err = run(capsys, "gt", "split", "--gt", train, "--split", "second-half",
                       "--output", out)
    assert code == 0 and "7 sequence(s)" in err
    files = sorted(os.path.relpath(p, ref) for p in ref.rglob("*") if p.is_file())
    assert sorted(os.path.relpath(p, out) for p in out.rglob("*") if p.is_file()) == files
    for name in files:
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name


# ------------------------------------------- --split on real data equals scoring gt_val_half
def test_split_equals_gt_val_half_on_mot17_09(capsys: pytest.CaptureFixture[str]) -> None:
    train = shared_path("data", "MOT17", "train")
    ref = shared_path("reference")
    seq = "MOT17-09-FRCNN"
    res = ref / "bytetrack_official"
    by_split = scores(capsys, "--gt", train, "--split", "second-half", "--results", res,
                      "--sequences", seq)
    by_half = scores(capsys, "--gt", ref / "gt_val_half", "--results", res, "--sequences", seq)
    assert by_split == by_half
    oracle = json.loads((ref / "trackeval_summary.json").read_text())["bytetrack_official"][seq]
    got = by_split["sequences"][seq]  # type: ignore[index]
    assert got["HOTA"] == pytest.approx(oracle["HOTA"], abs=1e-9)
    assert (got["FP"], got["FN"], got["IDs"]) == (oracle["FP"], oracle["FN"], oracle["IDSW"])


def test_track_split_then_eval_split(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    train = shared_path("data", "MOT17", "train")
    half = shared_path("reference", "gt_val_half")
    dets = shared_path("data", "MOT17", "detections", "yolox_x_ablation", "MOT17-09-SDP.txt")
    seq = "MOT17-09-FRCNN"
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", dets,
                       "--output", tmp_path / "res" / f"{seq}.txt", "--gt", train,
                       "--split", "second-half", "--quiet")
    assert code == 0, err
    args = ["--results", tmp_path / "res", "--sequences", seq]
    by_split = scores(capsys, "--gt", train, "--split", "second-half", *args)
    assert by_split == scores(capsys, "--gt", half, *args)
    assert by_split["sequences"][seq]["HOTA"] > 50  # type: ignore[index]


@pytest.mark.slow
@pytest.mark.parity
def test_split_equals_gt_val_half_on_all_sequences(capsys: pytest.CaptureFixture[str]) -> None:
    train = shared_path("data", "MOT17", "train")
    ref = shared_path("reference")
    res = ref / "bytetrack_official"
    by_split = scores(capsys, "--gt", train, "--split", "second-half", "--results", res)
    assert by_split == scores(capsys, "--gt", ref / "gt_val_half", "--results", res)
    oracle = json.loads((ref / "trackeval_summary.json").read_text())["bytetrack_official"]
    combined = by_split["combined"]
    assert combined["HOTA"] == pytest.approx(oracle["COMBINED_SEQ"]["HOTA"], abs=1e-9)  # type: ignore[index]
    assert combined["FP"] == oracle["COMBINED_SEQ"]["FP"]  # type: ignore[index]


def test_help_names_split_and_gt_split(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["eval", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--split {all,first-half,second-half}" in text and "`utrack gt split`" in text
    assert "a mismatch is refused" in text
    assert main(["gt", "split", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--output OUTPUT" in text and "equals ByteTrack's gt_val_half byte for byte" in text
