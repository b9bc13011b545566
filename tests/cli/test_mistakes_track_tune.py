"""Issue #26: the command line's last silent wrong answers in track, config and tune.

Every test writes real files in ``tmp_path`` and runs ``main(argv)`` in-process; a mistake
must exit non-zero with one line naming the option, key or file and the fix (never a
traceback or an ``[Errno N]``), or do what the user meant and say so.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import os
from pathlib import Path
from typing import Any

import pytest

from utrack_core.calibration.model import load_model
from utrack_core.cli.conventions import without_errno
from utrack_core.config import UncertaintyConfig
from utrack_core.detections import Detections
from utrack_core.io import read_detections, write_detections
from utrack_core.io.runner import build_tracker, track_frames
from utrack_core.presets import baseline, uncertaintytrack

from .test_conventions import det_file, one_error_line, run
from .test_tune import two_sequences  # noqa: F401 (a fixture)

SAMPLE = Path(__file__).resolve().parents[2] / "src/utrack_core/data/sample/MOT17-09-FRCNN"

#: A value other than the default for every UncertaintyConfig field a baseline never reads.
OTHER_VALUE: dict[str, Any] = {
    "tau1": 0.5,
    "tau2": 0.4,
    "ellipse_rule": "released",
    "ellipse_prob": 0.9,
    "relaxation_min_giou": 0.5,
    "relaxation_score_weighted": True,
    "greedy_matching": True,
    "greedy_order": "input",
    "relaxation_detections": "high",
    "relaxation_max_age": 5,
    "relaxation_track_box": "prediction",
    "birth_occlusion_exempt": 0.5,
    "birth_persistence": 2,
    "measurement_noise_scale": 0.5,
    "ocsort_motion_noise": "xyah",
    "covariance_scale": "online",
    "gate_noise": "tracker",
}


def _text(value: Any) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def _toml(value: Any) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    return _text(value)


@pytest.fixture(scope="module")
def cov_frames() -> list[tuple[int, Detections]]:
    """The bundled sample's first 120 frames with the bundled model's covariances."""
    model = load_model(SAMPLE / "covariance_model.json")
    out = []
    for frame, d in read_detections(SAMPLE / "det.txt", frames=range(1, 121)):
        covs = model.predict(d.boxes, d.scores, (1920.0, 1080.0))
        out.append((frame, Detections(boxes=d.boxes, covariances=covs, scores=d.scores)))
    return out


@pytest.fixture(scope="module")
def cov_file(tmp_path_factory: pytest.TempPathFactory, cov_frames: Any) -> Path:
    path = tmp_path_factory.mktemp("cov") / "MOT17-09-FRCNN.txt"
    write_detections(path, cov_frames)
    return path


def _digest(config: Any, frames: list[tuple[int, Detections]]) -> list[tuple[Any, ...]]:
    tracker = build_tracker(config)
    return [(f, t.ids.tolist(), t.boxes.round(9).tolist())
            for f, t in track_frames(tracker, frames)]


# ------------------------------------------------- 1. what a baseline ignores is refused
@pytest.mark.parametrize("name", ["bytetrack", "ocsort"])
@pytest.mark.parametrize(
    "options", [["--variant", "calibrated"], ["--variant", "paper"], ["--released"]]
)
@pytest.mark.parametrize("command", ["track", "config"])
def test_baseline_refuses_ut_preset_options(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path, name: str,
    options: list[str], command: str,
) -> None:
    out = tmp_path / "o.txt"
    argv = (["track", "--detections", cov_file, "--output", out] if command == "track"
            else ["config", "show"])
    code, stdout, err = run(capsys, *argv, "--tracker", name, *options)
    line = one_error_line(err, command)
    assert code == 2 and stdout == ""
    assert f"{' '.join(options)}: selects an UncertaintyTrack preset" in line
    assert f"use --tracker ut-{name} {' '.join(options)}" in line
    assert not out.exists()


@pytest.mark.parametrize("name", ["bytetrack", "ocsort"])
def test_baseline_inactive_fields_are_the_listed_ones(name: str) -> None:
    cfg = baseline(name)  # type: ignore[call-overload]
    read = {"ocsort_motion_noise"} if name == "ocsort" else set()  # OC-SORT's filter state
    assert set(cfg.uncertainty.inactive_fields(name)) == set(OTHER_VALUE) - read


@pytest.mark.parametrize(
    ("name", "variant"),
    [("bytetrack", None), ("ocsort", None), ("bytetrack", "calibrated"),
     ("ocsort", "calibrated"), ("bytetrack", "paper"), ("ocsort", "paper")],
)
def test_inactive_fields_change_no_output(cov_frames: Any, name: str, variant: str | None) -> None:
    """Independent check of inactive_fields: changing such a field changes no track."""
    cfg = baseline(name) if variant is None else uncertaintytrack(name, variant=variant)  # type: ignore[call-overload]
    inactive = cfg.uncertainty.inactive_fields(name)
    assert inactive or variant == "paper"
    want = _digest(cfg, cov_frames)
    for key in inactive:
        if key == "covariance_scale" and name == "ocsort":
            continue  # OC-SORT refuses the field outright (ByteTrack only)
        changed = dataclasses.replace(cfg.uncertainty, **{key: OTHER_VALUE[key]})
        got = _digest(dataclasses.replace(cfg, uncertainty=changed), cov_frames)
        assert got == want, key
    # and the check can fail: a field that is read does change the tracks
    unc = cfg.uncertainty
    on = (dataclasses.replace(unc, ellipse_filter=False) if unc.ellipse_filter
          else dataclasses.replace(unc, ellipse_filter=True, tau1=0.01))
    assert _digest(dataclasses.replace(cfg, uncertainty=on), cov_frames) != want


@pytest.mark.parametrize(
    ("name", "key"),
    # OC-SORT reads ocsort_motion_noise (its filter's state) whatever the measurement noise
    [(n, k) for n in ("bytetrack", "ocsort") for k in sorted(OTHER_VALUE)
     if (n, k) != ("ocsort", "ocsort_motion_noise")],
)
def test_baseline_refuses_unread_uncertainty_keys(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path, name: str, key: str
) -> None:
    out = tmp_path / "o.txt"
    common = ["track", "--tracker", name, "--detections", cov_file, "--output", out]
    item = f"uncertainty.{key}={_text(OTHER_VALUE[key])}"
    code, _, err = run(capsys, *common, "--set", item)
    line = one_error_line(err, "track")
    assert code == 2 and f"--set {item}: {name} does not read uncertainty.{key} unless" in line
    if key in ("ocsort_motion_noise", "birth_persistence") and name == "bytetrack":
        assert "use --tracker ocsort or ut-ocsort" in line
    else:
        assert f"or use --tracker ut-{name}" in line
    # the same key in a TOML file names the file and line
    toml = tmp_path / "t.toml"
    toml.write_text(f'tracker = "{name}"\n\n[uncertainty]\n{key} = {_toml(OTHER_VALUE[key])}\n')
    code, _, err = run(capsys, "track", "--config", toml, "--detections", cov_file,
                       "--output", out)
    line = one_error_line(err, "track")
    assert code == 2 and f"{toml}:4: uncertainty.{key} = " in line
    assert f"{name} does not read uncertainty.{key} unless" in line
    assert not out.exists()


def test_unread_key_needs_its_switch_and_then_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path
) -> None:
    common = ["track", "--tracker", "bytetrack", "--detections", cov_file, "--quiet"]
    code, _, err = run(capsys, *common, "--output", tmp_path / "a.txt",
                       "--set", "uncertainty.relaxation_min_giou=0.5")
    assert code == 2 and "unless uncertainty.relaxation=true" in one_error_line(err, "track")
    # with its switch the key is read: both run, and the value matters
    for out, giou in (("b.txt", "0.5"), ("c.txt", "0.1")):
        code, _, err = run(capsys, *common, "--output", tmp_path / out, "--set",
                           "uncertainty.relaxation=true", "--set",
                           f"uncertainty.relaxation_min_giou={giou}")
        assert code == 0, err
    assert (tmp_path / "b.txt").read_bytes() != (tmp_path / "c.txt").read_bytes()
    # the ut- trackers get the same check (calibrated has no relaxation stage)
    code, _, err = run(capsys, "track", "--tracker", "ut-bytetrack", "--variant", "calibrated",
                       "--detections", cov_file, "--output", tmp_path / "d.txt",
                       "--set", "uncertainty.tau1=0.5")
    line = one_error_line(err, "track")
    assert code == 2 and "ut-bytetrack does not read uncertainty.tau1 unless" in line
    assert "use --tracker" not in line


@pytest.mark.parametrize(
    "preset",
    [["bytetrack"], ["ocsort"], ["ut-ocsort", "--released"], ["ut-bytetrack", "--released"],
     ["ut-bytetrack", "--variant", "calibrated"], ["ut-ocsort", "--dataset", "bdd100k"]],
)
def test_legitimate_runs_are_unaffected(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path, preset: list[str]
) -> None:
    """A `config show` file lists every key (unread ones too) and reads back, identical."""
    code, text, err = run(capsys, "config", "show", "--tracker", *preset)
    assert code == 0, err
    toml = tmp_path / "t.toml"
    toml.write_text(text)
    code, _, err = run(capsys, "track", "--config", toml, "--detections", cov_file,
                       "--output", tmp_path / "a.txt", "--quiet")
    assert code == 0, err
    code, _, err = run(capsys, "track", "--tracker", *preset, "--detections", cov_file,
                       "--output", tmp_path / "b.txt", "--quiet")
    assert code == 0, err
    assert (tmp_path / "a.txt").read_bytes() == (tmp_path / "b.txt").read_bytes()


def test_plain_baseline_output_is_unchanged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path, cov_frames: Any
) -> None:
    for name in ("bytetrack", "ocsort"):
        out = tmp_path / f"{name}.txt"
        code, _, err = run(capsys, "track", "--tracker", name, "--detections", cov_file,
                           "--output", out, "--decimals", "full", "--quiet")
        assert code == 0, err
        rows = [r.split(",") for r in out.read_text().splitlines()]
        want = [(f, i) for f, t in track_frames(build_tracker(baseline(name)), cov_frames)
                for i in t.ids.tolist()]
        assert [(int(r[0]), int(r[1])) for r in rows] == want


# --------------------------------------------------- 2. files and folders, in words
def test_missing_config_file_says_how_to_make_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path
) -> None:
    common = ["track", "--tracker", "bytetrack", "--detections", cov_file, "--output",
              tmp_path / "o.txt"]
    code, _, err = run(capsys, *common, "--config", tmp_path / "nosuch.toml")
    line = one_error_line(err, "track")
    assert code == 2 and f"{tmp_path / 'nosuch.toml'}: cannot read the config file: no such" in line
    assert f"utrack config show --tracker NAME > {tmp_path / 'nosuch.toml'}" in line
    code, _, err = run(capsys, *common, "--config", tmp_path)
    assert code == 2 and f"{tmp_path}: cannot read the config file: is a folder, not a file" in (
        one_error_line(err, "track"))
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b"max_age = 4 # \xe9\n")
    code, _, err = run(capsys, *common, "--config", bad)
    assert code == 2 and "not UTF-8 text" in one_error_line(err, "track")


def test_missing_covariance_model_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path
) -> None:
    gt = tmp_path / "gt"
    (gt / "MOT17-09-FRCNN").mkdir(parents=True)
    code, _, err = run(capsys, "calibrate", "evaluate", "--model", tmp_path / "m.json",
                       "--detections", cov_file.parent, "--gt", gt)
    line = one_error_line(err, "calibrate")
    # checked before anything is read: the option, the path and how to make one
    assert code == 1 and f"--model {tmp_path / 'm.json'}: no such file" in line
    assert "calibrate fit" in line


@pytest.fixture
def refuse_new_files(monkeypatch: pytest.MonkeyPatch) -> None:
    """Make every new temporary file fail as in a read-only folder (tests run as root too)."""
    real_open = os.open

    def fake_open(path: Any, flags: int, *args: Any, **kwargs: Any) -> int:
        if str(path).endswith(".tmp") and flags & os.O_CREAT:
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", fake_open)


@pytest.mark.usefixtures("refuse_new_files")
def test_unwritable_output_names_the_users_path(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dets = tmp_path / "dets"
    det_file(dets / "S.txt", range(1, 5))
    out = tmp_path / "res"
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", dets,
                       "--output", out, "--quiet")
    line = one_error_line(err, "track")
    assert code == 1 and line.endswith(f"{out / 'utrack-run.json'}: permission denied"), line
    assert ".tmp" not in line
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", dets / "S.txt",
                       "--output", tmp_path / "one.txt", "--quiet")
    line = one_error_line(err, "track")
    assert code == 1 and f"{tmp_path / 'one.txt'}: permission denied" in line, line
    assert ".tmp" not in line


def test_read_only_output_folder_is_refused_up_front(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    dets = tmp_path / "dets"
    det_file(dets / "S.txt", range(1, 5))
    out = tmp_path / "res"
    out.mkdir()
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == out
                        else real_access(p, mode))
    code, _, err = run(capsys, "track", "--tracker", "bytetrack", "--detections", dets,
                       "--output", out)
    assert code == 1 and f"--output {out}: the folder is not writable" in one_error_line(
        err, "track")


def test_without_errno_rewrites_raw_os_error_text() -> None:
    assert without_errno(
        "m.json: cannot read: [Errno 2] No such file or directory: 'm.json'"
    ) == "m.json: cannot read: m.json: no such file or folder"
    assert without_errno("[Errno 13] Permission denied: '/x/y'") == "/x/y: permission denied"
    assert without_errno("plain message") == "plain message"


def test_unread_fields_of_a_default_uncertainty_config() -> None:
    unc = UncertaintyConfig()
    assert unc.inactive_fields("bytetrack")["tau1"] == "ellipse_filter=true"
    assert "ocsort_motion_noise" not in UncertaintyConfig(
        measurement_noise="jacobian").inactive_fields("ocsort")
    assert "ocsort_motion_noise" not in UncertaintyConfig(
        ocsort_motion_noise="xyah").inactive_fields("ocsort")
    assert "ocsort_motion_noise" in UncertaintyConfig(
        ocsort_motion_noise="xyah").inactive_fields("bytetrack")
    assert "ellipse_prob" not in UncertaintyConfig(
        births_from_relaxed_boxes=True).inactive_fields("ocsort")


# ------------------------------------------------------------------------ 3. utrack tune
@pytest.fixture
def labelled(request: pytest.FixtureRequest) -> tuple[Path, Path]:
    """test_tune's two labelled sequences with learned covariances (detections, gt)."""
    pytest.importorskip("trackeval")
    value: tuple[Path, Path] = request.getfixturevalue("two_sequences")
    return value


def _tune(capsys: pytest.CaptureFixture[str], dets: Path, gt: Path, out: Path,
          *extra: str) -> tuple[int, str, str]:
    return run(capsys, "tune", "--tracker", "ut-ocsort", "--detections", dets, "--gt", gt,
               "--output", out, *extra)


def test_tune_refuses_detections_without_covariances(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], labelled: tuple[Path, Path]
) -> None:
    _, gt = labelled
    plain = tmp_path / "plain"
    det_file(plain / "A.txt", range(1, 20))
    det_file(plain / "B.txt", range(1, 20))
    out = tmp_path / "t.toml"
    code, stdout, err = _tune(capsys, plain, gt, out)
    line = one_error_line(err, "tune")
    assert code == 1 and stdout == ""
    assert line.startswith(f"utrack tune: error: {plain / 'A.txt'} (and 1 more file(s)): no box "
                           "covariances; the 12 candidates")
    assert "`utrack calibrate apply`" in line
    assert not out.exists() and "tuning:" not in err  # refused before any candidate


def test_tune_table_is_utrack_eval_and_progress_shows_without_a_terminal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], labelled: tuple[Path, Path]
) -> None:
    dets, gt = labelled
    out = tmp_path / "best.toml"
    code, stdout, tune_err = _tune(capsys, dets, gt, out, "--write", "best")
    assert code == 0, tune_err
    err = tune_err
    # stderr is no terminal here: one progress line per candidate, in order
    progress = [line for line in err.splitlines() if line.startswith("tuning: ")]
    assert [p.split(" ", 2)[1] for p in progress] == [f"{i}/12" for i in range(1, 13)]
    assert progress[0].startswith("tuning: 1/12 default: HOTA ")
    # the best row's numbers are those `utrack eval` prints for the written config's results
    best = next(line for line in stdout.splitlines() if "<- best" in line)
    label = best.split("  ")[0].strip()
    hota, idf1, mota, ids = (float(v) for v in best[len(label):].split()[:4])
    res = tmp_path / "res"
    code, _, err = run(capsys, "track", "--config", out, "--detections", dets, "--output", res,
                       "--quiet")
    assert code == 0, err
    code, scores, err = run(capsys, "eval", "--gt", gt, "--results", res, "--quiet",
                            "--print-json")
    assert code == 0, err
    combined = json.loads(scores)["combined"]
    assert (hota, idf1, mota, ids) == (round(combined["HOTA"], 2), round(combined["IDF1"], 2),
                                       round(combined["MOTA"], 2), combined["IDs"])
    # the cross-validation line's HOTA* is labelled as the other number it is
    cv_line = next(line for line in tune_err.splitlines() if line.startswith("cross-valid"))
    assert "tuned HOTA* " in cv_line and "not TrackEval's combined HOTA of the table" in cv_line
    # the wording of the last line: the label, then why (no "default: the defaults")
    wrote = tune_err.strip().splitlines()[-1]
    assert wrote.startswith(f"wrote {out} ({label}: best hota+idf1 on 2 sequences")


def test_tune_writes_why_the_defaults_were_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], labelled: tuple[Path, Path]
) -> None:
    dets, gt = labelled
    out = tmp_path / "t.toml"
    code, stdout, err = _tune(capsys, dets, gt, out, "--quiet", "--json")
    assert code == 0, err
    report = json.loads(stdout)
    assert report["written"] == "default"  # on this sample choosing does not pay
    first = out.read_text().splitlines()[0]
    assert first.startswith("# utrack tune: default (the best on all sequences (")
    assert "the defaults" not in first and "does not beat the calibrated preset" in first
    assert err == ""  # --quiet: no progress


def test_cross_validate_takes_the_combined_scores_for_all_sequences() -> None:
    from utrack_core.errors import UtrackError
    from utrack_core.eval.results import TrackingScores
    from utrack_core.tuning import cross_validate

    zero = TrackingScores(**{f.name: 0 for f in dataclasses.fields(TrackingScores)})

    def s(hota: float, gt: int = 100) -> TrackingScores:
        return dataclasses.replace(zero, HOTA=hota, GT_Dets=gt)

    # pooled (GT-weighted) HOTA ranks "a" first (60*90+10*10)/100 = 55 vs 50; TrackEval's
    # combined numbers say "b": both the scores and the choice on all sequences follow them
    scores = {"a": {"x": s(60, 90), "y": s(10, 10)}, "b": {"x": s(50, 90), "y": s(50, 10)}}
    pooled = cross_validate(scores, objective="hota")
    assert pooled.chosen == "a" and pooled.all_sequences["a"]["HOTA"] == pytest.approx(55.0)
    cv = cross_validate(scores, objective="hota", combined={"a": s(40), "b": s(52)})
    assert cv.chosen == "b" and cv.all_sequences["b"]["HOTA"] == 52.0
    assert cv.tuned == pooled.tuned  # the folds still pool
    with pytest.raises(UtrackError, match=r"combined has no scores for candidate\(s\) \['b'\]"):
        cross_validate(scores, combined={"a": s(40)})


# -------------------------------------------------- 4. --workers: longest sequences first
def test_start_order_is_longest_first_ties_in_task_order() -> None:
    from utrack_core.parallel import Task, start_order

    tasks = [Task("02", cost=600), Task("04", cost=1050), Task("05", cost=837),
             Task("09", cost=525), Task("13", cost=600)]
    assert start_order(tasks) == [1, 2, 0, 4, 3]
    assert start_order([Task("a"), Task("b"), Task("c")]) == [0, 1, 2]  # no costs: as given
    assert start_order([]) == []


def test_process_pool_starts_in_start_order_and_returns_task_order(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from utrack_core import parallel

    seen: list[list[str]] = []
    real = parallel.start_order

    def spy(tasks: Any) -> list[int]:
        order = real(tasks)
        seen.append([tasks[i].name for i in order])
        return order

    monkeypatch.setattr(parallel, "start_order", spy)
    tasks = [parallel.Task(f"t{i}", (10 + i, 3), cost=c) for i, c in enumerate((1, 5, 3))]
    results = parallel.run_tasks(divmod, tasks, config=parallel.ParallelConfig(workers=2))
    assert seen == [["t1", "t2", "t0"]]
    assert [(r.name, r.value) for r in results] == [("t0", (3, 1)), ("t1", (3, 2)),
                                                    ("t2", (4, 0))]


def test_track_costs_are_frames_and_workers_keep_the_outputs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from utrack_core.cli import track

    dets = tmp_path / "dets"
    for name, n in (("a", 12), ("b", 40), ("c", 25), ("d", 5)):
        det_file(dets / f"{name}.txt", range(1, n + 1))
    handed: list[Any] = []
    real = track.run_tasks

    def spy(func: Any, tasks: Any, **kwargs: Any) -> Any:
        handed.extend(tasks)
        return real(func, tasks, **kwargs)

    monkeypatch.setattr(track, "run_tasks", spy)
    outs = {}
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        code, summary, err = run(capsys, "track", "--tracker", "bytetrack", "--detections",
                                 dets, "--output", out, "--workers", workers, "--json",
                                 "--quiet")
        assert code == 0, err
        outs[workers] = (summary, {p.name: p.read_bytes() for p in out.glob("*.txt")})
    assert [(t.name, t.cost) for t in handed[:4]] == [("a", 12), ("b", 40), ("c", 25), ("d", 5)]
    files1, files2 = outs["1"][1], outs["2"][1]
    assert sorted(files1) == ["a.txt", "b.txt", "c.txt", "d.txt"] and files1 == files2
    s1, s2 = json.loads(outs["1"][0]), json.loads(outs["2"][0])
    assert list(s1["sequences"]) == list(s2["sequences"]) == ["a", "b", "c", "d"]
