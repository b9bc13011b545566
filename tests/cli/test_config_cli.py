"""`utrack track --config FILE` and `utrack config show` (in-process through main())."""

from __future__ import annotations

import json

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.cli import main
from utrack_core.config import config_to_dict
from utrack_core.io import write_detections
from utrack_core.io.config_toml import config_from_toml
from utrack_core.io.runner import TRACKER_NAMES, tracker_config

ISSUE_FILE = 'tracker = "ocsort"\nmax_age = 45\n\n[uncertainty]\nrelaxation = true\n'


@pytest.fixture(scope="module")
def dets(tmp_path_factory):
    """40 frames of three objects, one leaving for 12 frames (so max_age matters)."""
    rng = np.random.default_rng(17)
    start = np.array([[50.0, 60.0, 90.0, 160.0], [300.0, 80.0, 340.0, 200.0],
                      [500.0, 50.0, 540.0, 150.0]])
    pairs = []
    for f in range(1, 41):
        boxes = start + np.array([2.0, 0.0, 2.0, 0.0]) * f + rng.normal(0, 0.7, size=(3, 4))
        keep = np.array([True, True, not 10 <= f < 22])
        covs = np.stack([np.diag([4.0, 4.0, 6.0, 6.0])] * 3)
        pairs.append((f, Detections(boxes=boxes[keep], scores=np.array([0.9, 0.7, 0.8])[keep],
                                    covariances=covs[keep])))
    path = tmp_path_factory.mktemp("dets") / "seq.txt"
    write_detections(path, pairs)
    return path


def _track(capsys, dets, out, *args):
    status = main(["track", "--detections", str(dets), "--output", str(out), "--quiet",
                   "--json", *args])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    return json.loads(captured.out)


def test_config_file_writes_the_same_file_as_set(tmp_path, capsys, dets):
    toml = tmp_path / "tracker.toml"
    toml.write_text(ISSUE_FILE, encoding="utf-8")
    a = _track(capsys, dets, tmp_path / "a.txt", "--config", str(toml))
    b = _track(capsys, dets, tmp_path / "b.txt", "--tracker", "ocsort", "--set", "max_age=45",
               "--set", "uncertainty.relaxation=true")
    assert (tmp_path / "a.txt").read_bytes() == (tmp_path / "b.txt").read_bytes()
    assert a["config"] == b["config"] and a["tracker"] == b["tracker"] == "ocsort"
    assert a["config"]["max_age"] == 45 and a["config"]["uncertainty"]["relaxation"] is True
    # and the setting matters on this input: max_age=5 gives another file
    _track(capsys, dets, tmp_path / "c.txt", "--tracker", "ocsort", "--set", "max_age=5",
           "--set", "uncertainty.relaxation=true")
    assert (tmp_path / "c.txt").read_bytes() != (tmp_path / "a.txt").read_bytes()


def test_set_overrides_the_file_and_tracker_flag_wins(tmp_path, capsys, dets):
    toml = tmp_path / "tracker.toml"
    toml.write_text(ISSUE_FILE, encoding="utf-8")
    out = _track(capsys, dets, tmp_path / "a.txt", "--config", str(toml), "--set", "max_age=7")
    assert out["config"]["max_age"] == 7 and out["config"]["uncertainty"]["relaxation"] is True
    toml.write_text('tracker = "ocsort"\n[uncertainty]\nrelaxation = true\n', encoding="utf-8")
    out = _track(capsys, dets, tmp_path / "b.txt", "--config", str(toml), "--tracker",
                 "ut-bytetrack")
    assert out["tracker"] == "ut-bytetrack"
    assert out["config"] == config_to_dict(tracker_config("ut-bytetrack"))


def _fail(capsys, *argv):
    status = main(list(argv))
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    return status, err


def test_config_errors_are_one_line_with_file_and_line(tmp_path, capsys, dets):
    toml = tmp_path / "tracker.toml"
    toml.write_text('tracker = "ocsort"\nmax_agee = 45\n', encoding="utf-8")
    common = ["track", "--detections", str(dets), "--output", str(tmp_path / "x.txt")]
    status, err = _fail(capsys, *common, "--config", str(toml))
    assert status == 2 and f"{toml}:2: unknown OCSORTConfig key 'max_agee'" in err
    toml.write_text("max_age = 45\n", encoding="utf-8")
    status, err = _fail(capsys, *common, "--config", str(toml))
    assert status == 2 and "no tracker" in err
    status, err = _fail(capsys, *common)
    assert status == 2 and "--tracker is required" in err
    status, err = _fail(capsys, *common, "--config", str(tmp_path / "nope.toml"))
    assert status == 2 and "nope.toml: cannot read the config file" in err
    assert not (tmp_path / "x.txt").exists()


@pytest.mark.parametrize("name", TRACKER_NAMES)
def test_config_show_round_trips_through_config(tmp_path, capsys, dets, name):
    assert main(["config", "show", "--tracker", name]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"# utrack config show --tracker {name}")
    assert config_from_toml(text) == tracker_config(name)
    toml = tmp_path / "t.toml"
    toml.write_text(text, encoding="utf-8")
    a = _track(capsys, dets, tmp_path / "a.txt", "--config", str(toml))
    b = _track(capsys, dets, tmp_path / "b.txt", "--tracker", name)
    assert a["config"] == b["config"] and a["tracker"] == name
    assert (tmp_path / "a.txt").read_bytes() == (tmp_path / "b.txt").read_bytes()


def test_config_show_options(capsys):
    assert main(["config", "show", "--tracker", "ut-ocsort", "--dataset", "bdd100k",
                 "--released", "--set", "uncertainty.tau1=0.5"]) == 0
    text = capsys.readouterr().out
    want = tracker_config("ut-ocsort", dataset="bdd100k", released=True,
                          overrides=["uncertainty.tau1=0.5"])
    # --dataset/--released select the preset the file is read onto as well
    assert config_from_toml(text, dataset="bdd100k", released=True) == want
    assert config_from_toml(text) == want  # every field is written, so the file stands alone
    status, err = _fail(capsys, "config", "show")
    assert status == 2 and "--tracker is required" in err


@pytest.mark.parametrize("variant", ["paper", "calibrated"])
@pytest.mark.parametrize("name", ["ut-bytetrack", "ut-ocsort"])
def test_config_show_variants_round_trip(tmp_path, capsys, dets, name, variant):
    assert main(["config", "show", "--tracker", name, "--variant", variant]) == 0
    text = capsys.readouterr().out
    want = tracker_config(name, variant=variant)
    assert config_from_toml(text) == want
    assert config_from_toml(text, variant=variant) == want
    toml = tmp_path / "t.toml"
    toml.write_text(text, encoding="utf-8")
    a = _track(capsys, dets, tmp_path / "a.txt", "--config", str(toml))
    b = _track(capsys, dets, tmp_path / "b.txt", "--tracker", name, "--variant", variant)
    assert a["config"] == b["config"] == config_to_dict(want)
    assert (tmp_path / "a.txt").read_bytes() == (tmp_path / "b.txt").read_bytes()


def test_variants_differ_and_released_needs_paper(capsys):
    main(["config", "show", "--tracker", "ut-ocsort", "--variant", "paper"])
    paper = capsys.readouterr().out
    main(["config", "show", "--tracker", "ut-ocsort", "--variant", "calibrated"])
    calibrated = capsys.readouterr().out
    assert config_from_toml(paper) != config_from_toml(calibrated)
    status, err = _fail(capsys, "config", "show", "--tracker", "ut-ocsort", "--variant",
                        "calibrated", "--released")
    assert status == 2 and "released=True" in err
