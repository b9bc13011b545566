"""Issue #19: the command-line conventions, and one test per message of the mistakes it lists.

Every test writes real files in ``tmp_path`` and runs ``main(argv)`` in-process; a mistake
must exit non-zero with one line naming the file, frame range or key (never a traceback or
an ``[Errno N]``), or do what the user meant.
"""

from __future__ import annotations

import errno
import json
from pathlib import Path

import numpy as np
import pytest

from utrack_core.cli import main
from utrack_core.cli._common import CommandError
from utrack_core.cli.conventions import (
    RUN_RECORD,
    RunRecord,
    check_frames_available,
    describe_os_error,
    parse_frames,
    parse_frames_as_positions,
    prepare_output_dir,
    prepare_output_file,
)
from utrack_core.io import find_detection_files, read_mot_results, sequence_name

from ..conftest import shared_path


# ----------------------------------------------------------------------------- helpers
def det_file(path: Path, frames: range, *, score: float = 0.9, people: int = 2) -> Path:
    """A MOT det.txt with `people` boxes walking right in every frame of `frames`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    for f in frames:
        for k in range(people):
            rows.append(f"{f},-1,{100.0 + 200 * k + 2 * f:.2f},{50.0 + k:.2f},40,100,{score}")
    path.write_text("\n".join(rows) + ("\n" if rows else ""))
    return path


def seqinfo(folder: Path, name: str, length: int, size: tuple[int, int] = (640, 480)) -> Path:
    seq = folder / name
    (seq / "gt").mkdir(parents=True, exist_ok=True)
    (seq / "seqinfo.ini").write_text(
        f"[Sequence]\nname={name}\nimDir=img1\nframeRate=30\nseqLength={length}\n"
        f"imWidth={size[0]}\nimHeight={size[1]}\nimExt=.jpg\n"
    )
    return seq / "seqinfo.ini"


def gt_file(folder: Path, name: str, frames: range) -> Path:
    path = folder / name / "gt" / "gt.txt"
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [f"{f},{k + 1},{100 + 200 * k + 2 * f},{50 + k},40,100,1,1,1" for f in frames
            for k in range(2)]
    path.write_text("\n".join(rows) + "\n")
    return path


def eval_case(root: Path, name: str, length: int, results: dict[str, str]) -> tuple[Path, Path]:
    """A gt folder with one labelled sequence of `length` frames and a results folder."""
    gt, res = root / "gt", root / "res"
    seqinfo(gt, name, length)
    gt_file(gt, name, range(1, length + 1))
    res.mkdir()
    for file_name, text in results.items():
        (res / file_name).write_text(text)
    return gt, res


def run(capsys: pytest.CaptureFixture[str], *argv: object) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_error_line(err: str, command: str) -> str:
    lines = [line for line in err.splitlines() if not line.startswith("warning:")]
    errors = [line for line in lines if ": error: " in line]
    assert len(errors) == 1, err
    assert errors[0].startswith(f"utrack {command}: error: "), err
    assert "Traceback" not in err and "[Errno" not in err, err
    return errors[0]


# ------------------------------------------------------------------------------ frames
@pytest.mark.parametrize(
    ("text", "expected"),
    [("7", (7, 7)), ("2:9", (2, 9)), ("3:", (3, None)), (":4", (None, 4)), (" 5 : 6 ", (5, 6))],
)
def test_parse_frames_forms(text: str, expected: tuple[int | None, int | None]) -> None:
    assert parse_frames(text) == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("x", r"--frames takes MOT frame numbers as in the files \(from 1\)"),
        ("1:2:3", r"--frames takes MOT frame numbers"),
        ("", r"--frames is empty"),
        ("9:3", r"--frames 9:3: the last frame is before the first"),
        ("-2:5", r"--frames -2:5: frames count from 1"),
        ("0:10", r"the former 0-based START:STOP form '0:10' is now '1:10'"),
        ("0:", r"the former 0-based START:STOP form '0:' is now '1:'"),
    ],
)
def test_parse_frames_errors(text: str, message: str) -> None:
    with pytest.raises(CommandError, match=message) as info:
        parse_frames(text)
    assert info.value.status == 2


def test_frames_as_positions_match_the_former_probyolox_form() -> None:
    # the README's former `--frames 398:795` (positions) is `--frames 399:795` now
    assert parse_frames_as_positions("399:795") == (398, 795)
    assert parse_frames_as_positions(":10") == (0, 10)


def test_check_frames_available() -> None:
    assert check_frames_available((None, None), (1, 795), "v.avi") == (1, 795)
    assert check_frames_available((5, None), None, "v.avi") == (5, None)
    with pytest.raises(CommandError, match=r"frames 900-910 are not all in v.avi, which has "
                       r"frames 1-795"):
        check_frames_available((900, 910), (1, 795), "v.avi")


# ---------------------------------------------------------------------- errors in words
def test_os_errors_read_as_path_and_reason() -> None:
    assert describe_os_error(IsADirectoryError(errno.EISDIR, "Is a directory", "d9")) == (
        "d9: is a folder, not a file"
    )
    assert describe_os_error(NotADirectoryError(errno.ENOTDIR, "x", "bad/good.txt")) == (
        "bad/good.txt: a part of this path is a file, not a folder"
    )
    assert "[Errno" not in describe_os_error(OSError(errno.EIO, "I/O error"))


def test_main_turns_os_errors_and_bugs_into_one_line(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from utrack_core.cli import evaluate

    def raise_os(_args: object) -> int:
        raise PermissionError(errno.EACCES, "Permission denied", "/data/gt")

    monkeypatch.setattr(evaluate, "run", raise_os)
    code, _, err = run(capsys, "eval", "--gt", "g", "--results", "r")
    assert code == 1 and one_error_line(err, "eval").endswith("/data/gt: permission denied")

    def raise_bug(_args: object) -> int:
        raise KeyError("oops")

    monkeypatch.setattr(evaluate, "run", raise_bug)
    code, _, err = run(capsys, "eval", "--gt", "g", "--results", "r")
    assert code == 1 and "unexpected KeyError" in one_error_line(err, "eval")


# ----------------------------------------------------------------------------- outputs
def test_output_file_policy(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "out.txt"
    prepare_output_file(target, overwrite=False)
    assert target.parent.is_dir()  # parents are created
    target.write_text("x")
    with pytest.raises(CommandError, match=r"out.txt: exists; pass --overwrite to replace it"):
        prepare_output_file(target, overwrite=False)
    prepare_output_file(target, overwrite=True)
    with pytest.raises(CommandError, match=r": is a folder; give a file name"):
        prepare_output_file(tmp_path, overwrite=True)
    blocker = tmp_path / "bad"
    blocker.write_text("a file")
    with pytest.raises(CommandError, match=r"bad/good.txt: .*bad is a file, not a folder"):
        prepare_output_file(blocker / "good.txt", overwrite=False)


def test_output_folder_policy(tmp_path: Path) -> None:
    (tmp_path / "f.txt").write_text("x")
    with pytest.raises(CommandError, match=r"f.txt: is a file, but a folder input"):
        prepare_output_dir(tmp_path / "f.txt")
    with pytest.raises(CommandError, match=r"give a folder name \(without the .txt ending\)"):
        prepare_output_dir(tmp_path / "results.txt")
    prepare_output_dir(tmp_path / "x" / "results")
    assert (tmp_path / "x" / "results").is_dir()


def test_run_record_resumes_only_with_equal_settings(tmp_path: Path) -> None:
    out = tmp_path / "res"
    out.mkdir()
    rec = RunRecord(out, command="c", settings={"a": 1, "cfg": {"b": 2}}, overwrite=False,
                    existing_outputs=[])
    (out / "s1.txt").write_text("done")
    rec.mark_done("s1", {"sha256": "x"})
    again = RunRecord(out, command="c", settings={"a": 1, "cfg": {"b": 2}}, overwrite=False,
                      existing_outputs=[out / "s1.txt"])
    assert again.resumed
    assert again.is_done("s1", {"sha256": "x"}, out / "s1.txt")
    assert not again.is_done("s1", {"sha256": "changed input"}, out / "s1.txt")
    assert not again.is_done("s2", {"sha256": "x"}, out / "s2.txt")
    with pytest.raises(CommandError, match=r"holds results of other settings \(differ in: cfg.b\)"):
        RunRecord(out, command="c", settings={"a": 1, "cfg": {"b": 3}}, overwrite=False,
                  existing_outputs=[])
    fresh = RunRecord(out, command="c", settings={"a": 1, "cfg": {"b": 3}}, overwrite=True,
                      existing_outputs=[])
    assert not fresh.is_done("s1", {"sha256": "x"}, out / "s1.txt")
    (out / RUN_RECORD).write_text("{broken")
    with pytest.raises(CommandError, match=r"damaged settings record; pass --overwrite"):
        RunRecord(out, command="c", settings={}, overwrite=False, existing_outputs=[])
    (out / RUN_RECORD).unlink()
    with pytest.raises(CommandError, match=r"already holds s1.txt but no utrack-run.json"):
        RunRecord(out, command="c", settings={}, overwrite=False, existing_outputs=[out / "s1.txt"])


# ----------------------------------------------------------------------------- layouts
def test_detection_layouts(tmp_path: Path) -> None:
    det_file(tmp_path / "A.txt", range(1, 3))
    det_file(tmp_path / "B" / "det" / "det.txt", range(1, 3))
    det_file(tmp_path / "C" / "det.txt", range(1, 3))
    (tmp_path / "D").mkdir()  # no detections: ignored
    assert [n for n, _ in find_detection_files(tmp_path)] == ["A", "B", "C"]
    assert sequence_name(tmp_path / "B" / "det" / "det.txt") == "B"
    det_file(tmp_path / "C.txt", range(1, 3))
    with pytest.raises(ValueError, match=r"sequence C has two detection files"):
        find_detection_files(tmp_path)


# ------------------------------------------------------------------ case 1: frame ranges
def test_track_refuses_already_halved_gt_with_a_split(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = det_file(tmp_path / "dets" / "S-01.txt", range(1, 21))
    seqinfo(tmp_path / "gt_half", "S-01", 10)  # a gt already cut to its 10-frame half
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", det,
                       "--output", tmp_path / "o.txt", "--gt", tmp_path / "gt_half",
                       "--split", "second-half")
    line = one_error_line(err, "track")
    assert code == 1 and f"{det}: detections run to frame 20, but " in line
    assert "seqLength=10; this ground truth looks already cut to a half" in line
    assert not (tmp_path / "o.txt").exists()


def test_track_refuses_detections_outside_the_split(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = det_file(tmp_path / "S-01.txt", range(1, 11))  # already renumbered half
    seqinfo(tmp_path / "gt", "S-01", 30)
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", det,
                       "--output", tmp_path / "o.txt", "--gt", tmp_path / "gt",
                       "--split", "second-half")
    assert code == 1
    assert "detections cover frames 1-10, none of the second-half frames 17-30" in (
        one_error_line(err, "track"))


def test_track_names_a_missing_seqinfo_with_a_close_match(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = det_file(tmp_path / "MOT17-9.txt", range(1, 5))
    seqinfo(tmp_path / "gt", "MOT17-09", 4)
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", det,
                       "--output", tmp_path / "o.txt", "--gt", tmp_path / "gt",
                       "--split", "first-half")
    line = one_error_line(err, "track")
    assert code == 1 and "MOT17-9/seqinfo.ini: missing" in line
    assert "did you mean MOT17-09?" in line and "pass --seqinfo" in line


def test_track_seqinfo_for_a_file_of_any_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = det_file(tmp_path / "whatever.txt", range(1, 21))
    ini = seqinfo(tmp_path / "gt", "S-01", 20)
    out = tmp_path / "o.txt"
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", det,
                       "--output", out, "--seqinfo", ini, "--split", "second-half", "--quiet")
    assert code == 0, err
    frames = [f for f, _ in read_mot_results(out)]
    assert frames[0] >= 1 and frames[-1] <= 10  # frames 11-20, renumbered from 1
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", tmp_path,
                       "--output", tmp_path / "r", "--seqinfo", ini)
    assert code == 2 and "--seqinfo describes one sequence" in one_error_line(err, "track")


# ------------------------------------------------- case 2/9: existing outputs and resume
def test_track_folder_resume_policy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dets = tmp_path / "dets"
    det_file(dets / "A.txt", range(1, 30))
    det_file(dets / "B" / "det" / "det.txt", range(1, 30))  # the MOTChallenge layout
    out = tmp_path / "res"
    base = ["track", "--detections", dets, "--output", out]
    code, _, err = run(capsys, *base, "--tracker", "bytetrack")
    assert code == 0, err and sorted(p.name for p in out.iterdir()) == ["A.txt", "B.txt",
                                                                         RUN_RECORD]
    code, _, err = run(capsys, *base, "--tracker", "bytetrack")
    assert code == 0 and "skipped 2 (finished with the same settings and inputs), re-ran 0" in err
    det_file(dets / "A.txt", range(1, 31))  # a changed input is re-run
    code, _, err = run(capsys, *base, "--tracker", "bytetrack")
    assert code == 0 and "skipped 1 (finished with the same settings and inputs), re-ran 1" in err
    before = (out / "A.txt").read_bytes()
    code, _, err = run(capsys, *base, "--tracker", "ocsort")  # another tracker: refused
    line = one_error_line(err, "track")
    assert code == 1 and "holds results of other settings (differ in: tracker" in line
    assert "--overwrite" in line and (out / "A.txt").read_bytes() == before
    code, _, err = run(capsys, *base, "--tracker", "ocsort", "--overwrite")
    assert code == 0 and (out / "A.txt").read_bytes() != before
    code, _, err = run(capsys, *base, "--tracker", "ocsort", "--set", "max_age=5")
    assert code == 1 and "differ in: config.max_age" in one_error_line(err, "track")


def test_track_file_output_is_not_replaced_silently(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = det_file(tmp_path / "S.txt", range(1, 10))
    out = tmp_path / "new" / "folder" / "S.txt"  # parents are created
    args = ["track", "--tracker", "bytetrack", "--detections", det, "--output", out]
    assert run(capsys, *args)[0] == 0
    code, _, err = run(capsys, *args)
    assert code == 1 and f"--output {out}: exists; pass --overwrite" in one_error_line(err, "track")
    assert run(capsys, *args, "--overwrite")[0] == 0
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", tmp_path,
                       "--output", tmp_path / "x.txt")
    assert code == 1 and "give a folder name (without the .txt ending)" in err


# ------------------------------------------------------------- case 7, 11, 12: inputs/precision
def test_track_scores_option_for_raw_detector_scores(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = det_file(tmp_path / "PETS" / "det" / "det.txt", range(1, 10), score=37.5)
    out = tmp_path / "o.txt"
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", det,
                       "--output", out)
    line = one_error_line(err, "track")
    assert code == 1 and f"{det}:1: score must lie in [0, 1], got 37.5" in line
    assert "--scores clip or --scores rescale on the command line" in line
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", det,
                       "--output", out, "--scores", "clip")
    assert code == 0 and read_mot_results(out)


def test_track_writes_the_official_precision(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = tmp_path / "S.txt"
    det.write_text("".join(f"{f},-1,385.4123456,20.26,40.3,100.1,0.876543\n" for f in range(1, 6)))
    out = tmp_path / "o.txt"
    assert run(capsys, "track", "--tracker", "bytetrack", "--detections", det,
               "--output", out)[0] == 0
    first = out.read_text().splitlines()[0].split(",")
    assert first[2:7] == ["385.4", "20.3", "40.3", "100.1", "0.88"]  # 1 and 2 digits
    assert run(capsys, "track", "--tracker", "bytetrack", "--detections", det,
               "--output", out, "--overwrite", "--decimals", "full")[0] == 0
    assert out.read_text().splitlines()[0].split(",")[2] == "385.4123456"  # exact float64
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", det,
                       "--output", out, "--overwrite", "--decimals", "two")
    assert code == 2 and "--decimals takes N, BOX,SCORE" in one_error_line(err, "track")


# ----------------------------------------------------------------------- case 10: keys
def test_set_suggests_keys_and_accepts_official_names(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    det = det_file(tmp_path / "S.txt", range(1, 5))
    args = ["track", "--tracker", "bytetrack", "--detections", det, "--output",
            tmp_path / "o.txt", "--json", "--quiet"]
    code, _, err = run(capsys, *args, "--set", "track_tresh=0.5")
    line = one_error_line(err, "track")
    assert code == 2 and "did you mean 'track_thresh' (= high_score_threshold)" in line
    assert "uncertainty.tau1" in line and "uncertainty.relaxation" in line  # all keys listed
    code, out, err = run(capsys, *args, "--set", "track_thresh=0.5", "--set", "match_thresh=0.8")
    assert code == 0, err
    cfg = json.loads(out)["config"]
    assert cfg["high_score_threshold"] == 0.5 and cfg["first_round_max_cost"] == 0.8


def test_official_ocsort_names_are_aliases() -> None:
    from utrack_core.io.runner import tracker_config

    cfg = tracker_config("ocsort", overrides=["det_thresh=0.5", "iou_thresh=0.2", "deltat=2"])
    assert (cfg.det_threshold, cfg.iou_threshold, cfg.delta_t) == (0.5, 0.2, 2)


# --------------------------------------------------------------- case 8: fallbacks warn
def test_track_warns_about_empty_files_and_missing_covariances(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets = tmp_path / "dets"
    det_file(dets / "A.txt", range(1, 5))
    (dets / "B.txt").write_text("")
    code, _, err = run(capsys, "track", "--tracker", "ut-bytetrack", "--detections", dets,
                       "--output", tmp_path / "r", "--quiet")
    assert code == 0
    assert f"warning: {dets / 'B.txt'}: no detections; " in err
    assert "no box covariances, so ut-bytetrack runs as its baseline bytetrack" in err


# ---------------------------------------------------------------- case 3, 5: calibrate
@pytest.fixture
def labelled(tmp_path: Path) -> tuple[Path, Path]:
    dets, gt = tmp_path / "dets", tmp_path / "gt"
    for name in ("SEQ-01", "SEQ-02"):
        det_file(dets / f"{name}.txt", range(1, 41))
        seqinfo(gt, name, 40)
        gt_file(gt, name, range(1, 41))
    return dets, gt


def test_calibrate_exclude_typo_is_an_error(
    labelled: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets, gt = labelled
    code, _, err = run(capsys, "calibrate", "fit", "--detections", dets, "--gt", gt,
                       "--exclude", "SEQ-1", "--output", tmp_path / "m.json")
    line = one_error_line(err, "calibrate")
    assert code == 1 and "--exclude names no sequence: SEQ-1; did you mean SEQ-01" in line
    assert not (tmp_path / "m.json").exists()


def test_calibrate_fit_refuses_halved_gt_and_takes_a_single_file(
    labelled: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets, _ = labelled
    half = tmp_path / "gt_half"
    seqinfo(half, "SEQ-01", 20)
    gt_file(half, "SEQ-01", range(1, 21))
    code, _, err = run(capsys, "calibrate", "fit", "--detections", dets / "SEQ-01.txt",
                       "--gt", half, "--split", "first-half", "--output", tmp_path / "m.json")
    line = one_error_line(err, "calibrate")
    assert code == 1 and "detections run to frame 40, but" in line and "seqLength=20" in line
    code, _, err = run(capsys, "calibrate", "fit", "--detections", dets / "SEQ-01.txt",
                       "--gt", labelled[1], "--output", tmp_path / "m.json", "--kind", "constant")
    assert code == 0, err
    code, _, err = run(capsys, "calibrate", "fit", "--detections", dets / "SEQ-01.txt",
                       "--gt", labelled[1], "--output", tmp_path / "m.json", "--kind", "constant")
    assert code == 1 and "m.json: exists; pass --overwrite" in one_error_line(err, "calibrate")


def test_calibrate_apply_on_a_folder_and_the_extent_warning(
    labelled: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets, gt = labelled
    model = tmp_path / "m.json"
    assert run(capsys, "calibrate", "fit", "--detections", dets, "--gt", gt, "--output", model,
               "--kind", "constant", "--quiet")[0] == 0
    out = tmp_path / "cov"
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                       "--output", out)
    assert code == 1 and "SEQ-01.txt: no seqinfo.ini beside it; give the image size" in (
        one_error_line(err, "calibrate"))
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                       "--output", out, "--gt", gt)
    assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["SEQ-01.txt", "SEQ-02.txt", RUN_RECORD]
    assert "from " + str(gt / "SEQ-01" / "seqinfo.ini") in err
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections", dets,
                       "--output", out, "--gt", gt)
    assert code == 0 and "skipped 2, re-ran 0" in err
    code, _, err = run(capsys, "calibrate", "apply", "--model", model, "--detections",
                       dets / "SEQ-01.txt", "--output", tmp_path / "one.txt")
    assert code == 0
    assert "warning: " in err and "using the extent of the boxes" in err


def test_calibrate_wrong_kinds_of_path(
    labelled: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets, gt = labelled
    code, _, err = run(capsys, "calibrate", "fit", "--detections", tmp_path / "nope",
                       "--gt", gt, "--output", tmp_path / "m.json")
    assert code == 1 and "--detections" in one_error_line(err, "calibrate")
    code, _, err = run(capsys, "calibrate", "fit", "--detections", dets, "--gt",
                       dets / "SEQ-01.txt", "--output", tmp_path / "m.json")
    assert code == 1 and "ground-truth folder" in one_error_line(err, "calibrate")
    assert "is a file" in err


# -------------------------------------------------------------------- case 1, 4, 5: eval
def test_eval_refuses_results_of_another_split(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("trackeval")
    rows = "".join(f"{f},1,{100 + 2 * f},50,40,100,1,-1,-1,-1\n" for f in range(1, 21))
    gt, res = eval_case(tmp_path, "S-01", 40, {"S-01.txt": rows})
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res)
    line = one_error_line(err, "eval")
    assert code == 1 and "results cover frames 1-20, 50 % of the ground truth's frames 1-40" in line
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res, "--allow-partial")
    assert code == 0, err


def test_eval_prepares_json_before_evaluating(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt, res = eval_case(tmp_path, "S-01", 4, {"S-01.txt": "1,1,100,50,40,100,1,-1,-1,-1\n"})
    blocker = tmp_path / "missing"
    blocker.write_text("a file where a folder should be")
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res, "--json",
                       blocker / "dir" / "s.json")
    assert code == 1 and "missing is a file, not a folder" in one_error_line(err, "eval")


def test_eval_hints_at_detector_suffixes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("trackeval")
    gt, res = eval_case(tmp_path, "MOT17-09-FRCNN", 4,
                        {"MOT17-09-SDP.txt": "1,1,100,50,40,100,1,-1,-1,-1\n"})
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res)
    line = one_error_line(err, "eval")
    assert code == 1 and "MOT17-09-SDP.txt exists: MOT17 detector copies share one" in line


# ------------------------------------------------------------------------ case 12: demo
def test_demo_leaves_no_temporary_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("trackeval")
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    code, out, err = run(capsys, "demo", "--quiet")
    assert code == 0, err and "ut-bytetrack" in out
    assert list(tmp_path.iterdir()) == []
    code, _, err = run(capsys, "demo", "--output", tmp_path / "keep.txt")
    assert code == 1 and "give a folder name" in one_error_line(err, "demo")


# ------------------------------------------------------------------------ case 5/8/12: show
def test_show_messages_and_warnings(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("PIL")
    dets = tmp_path / "dets"
    det = det_file(dets / "S.txt", range(1, 6))
    code, _, err = run(capsys, "show", "--detections", dets, "--output", tmp_path / "a.png")
    assert code == 1 and "is a folder; give one file" in one_error_line(err, "show")
    out = tmp_path / "a.png"
    code, _, err = run(capsys, "show", "--detections", det, "--size", 100, 100, "--frames", 9,
                       "--output", out)
    assert code == 0
    assert "nothing to draw in frame(s) 9 (it has frames 1-5)" in err  # a frame without boxes
    code, _, err = run(capsys, "show", "--detections", det, "--size", 100, 100, "--frames", 2,
                       "--output", out, "--overwrite")
    assert code == 0
    assert "centred outside blank 100x100 canvas" in err  # 640-wide boxes on a 100 px picture
    code, _, err = run(capsys, "show", "--detections", det, "--size", 100, 100, "--output", out)
    assert code == 1 and "a.png: exists; pass --overwrite" in one_error_line(err, "show")
    code, _, err = run(capsys, "show", "--detections", det, "--min-score", 2, "--output", out)
    assert code == 2 and "--min-score must lie in [0, 1]" in one_error_line(err, "show")


def test_show_min_score_drops_weak_boxes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("PIL")
    from PIL import Image

    def read_image(path: Path) -> np.ndarray:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))

    weak = det_file(tmp_path / "weak.txt", range(1, 2), score=0.05)
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert run(capsys, "show", "--detections", weak, "--size", 700, 300, "--output", a,
               "--no-legend")[0] == 0
    assert run(capsys, "show", "--detections", weak, "--size", 700, 300, "--output", b,
               "--no-legend", "--min-score", "0.1")[0] == 0
    drawn, empty = read_image(a), read_image(b)
    assert np.count_nonzero((drawn != empty).any(axis=2)) > 100  # the boxes of a, not of b


# ------------------------------------------------------------------ with the shared data
def test_shared_data_half_gt_with_a_split(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets = shared_path("data", "MOT17", "detections", "yolox_x_ablation", "MOT17-09-SDP.txt")
    half = shared_path("reference", "gt_val_half")
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", dets,
                       "--output", tmp_path / "o.txt", "--gt", half, "--split", "second-half")
    line = one_error_line(err, "track")
    assert code == 1 and "detections run to frame 525" in line and "seqLength=262" in line


def test_shared_data_mot15_layout_with_scores(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    train = shared_path("data", "MOT15", "train")
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", train,
                       "--output", tmp_path / "r", "--gt", train, "--scores", "rescale", "--quiet")
    assert code == 0, err
    names = {p.stem for p in (tmp_path / "r").glob("*.txt")}
    assert "PETS09-S2L1" in names and len(names) == len(find_detection_files(train))


def test_eval_unknown_sequence_gets_a_close_match(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gt, res = eval_case(tmp_path, "MOT17-09-FRCNN", 4, {})
    code, _, err = run(capsys, "eval", "--gt", gt, "--results", res, "--sequences", "MOT17-9")
    line = one_error_line(err, "eval")
    assert code == 1 and "not found in" in line and "did you mean MOT17-09-FRCNN?" in line
