"""utrack_core.io.config_toml: TOML configs read with exactly the keys and checks of --set."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from utrack_core import UtrackError
from utrack_core.config import OCSORTConfig
from utrack_core.io.config_toml import (
    config_from_toml,
    config_to_toml,
    read_config_toml,
    write_config_toml,
)
from utrack_core.io.runner import TRACKER_NAMES, tracker_config

ISSUE_FILE = 'tracker = "ocsort"\nmax_age = 45\n\n[uncertainty]\nrelaxation = true\n'


@pytest.mark.parametrize("name", TRACKER_NAMES)
@pytest.mark.parametrize(("dataset", "released"), [("mot17", False), ("bdd100k", True)])
def test_every_preset_round_trips(name, dataset, released):
    cfg = tracker_config(name, dataset=dataset, released=released)
    text = config_to_toml(cfg, tracker=name)
    # read back onto the *default* preset: the file alone carries every value
    assert config_from_toml(text) == cfg
    assert type(config_from_toml(text)) is type(cfg)


def test_none_and_special_floats_round_trip():
    cfg = tracker_config("ut-bytetrack")
    assert cfg.uncertainty.mahalanobis_gate is None
    assert 'mahalanobis_gate = "none"' in config_to_toml(cfg)
    gated = tracker_config("ut-bytetrack", overrides=["uncertainty.mahalanobis_gate=9.4877"])
    assert config_from_toml(config_to_toml(gated, tracker="ut-bytetrack")) == gated
    # the writer reads back onto a preset whose value differs: "none" really sets None
    text = config_to_toml(cfg, tracker="ut-bytetrack")
    back = config_from_toml(text, overrides=["uncertainty.mahalanobis_gate=5"])
    assert back.uncertainty.mahalanobis_gate == 5.0


def test_issue_file_equals_set_items():
    assert config_from_toml(ISSUE_FILE) == tracker_config(
        "ocsort", overrides=["max_age=45", "uncertainty.relaxation=true"]
    )


def test_read_config_toml_items_and_lines():
    cf = read_config_toml(ISSUE_FILE)
    assert cf.tracker == "ocsort"
    assert cf.overrides == ("max_age=45", "uncertainty.relaxation=true")
    assert cf.where("max_age") == "<text>:2"
    assert cf.where("uncertainty.relaxation") == "<text>:5"
    # dotted keys and inline tables give the same items
    dotted = read_config_toml("uncertainty.relaxation = true\n")
    assert dotted.overrides == ("uncertainty.relaxation=true",)
    assert dotted.where("uncertainty.relaxation") == "<text>:1"
    inline = read_config_toml("uncertainty = {tau1 = 0.5, relaxation = false}")
    assert inline.overrides == ("uncertainty.tau1=0.5", "uncertainty.relaxation=false")


def test_set_items_override_the_file_and_tracker_argument_wins():
    cfg = config_from_toml(ISSUE_FILE, overrides=["max_age=20"])
    assert cfg.max_age == 20 and cfg.uncertainty.relaxation is True
    byte = config_from_toml("[uncertainty]\nrelaxation = true\n", tracker="bytetrack")
    assert byte == tracker_config("bytetrack", overrides=["uncertainty.relaxation=true"])


def test_preset_options_pass_through():
    cfg = config_from_toml('tracker = "ut-ocsort"\n', dataset="bdd100k", released=True)
    assert cfg == tracker_config("ut-ocsort", dataset="bdd100k", released=True)


@pytest.mark.parametrize(
    ("item", "line"),
    [
        ("max_age = 45.5", "max_age=45.5"),
        ("no_such_key = 1", "no_such_key=1"),
        ('solver = "fastest"', "solver=fastest"),
        ("det_threshold = 2.0", "det_threshold=2.0"),
        ('use_byte = "maybe"', "use_byte=maybe"),
    ],
)
def test_errors_are_those_of_set_with_file_and_line(tmp_path, item, line):
    path = tmp_path / "tracker.toml"
    path.write_text(f'tracker = "ocsort"\n# a comment\n{item}\n', encoding="utf-8")
    with pytest.raises(UtrackError) as from_set:
        tracker_config("ocsort", overrides=[line])
    with pytest.raises(UtrackError) as from_file:
        config_from_toml(path)
    assert str(from_file.value) == f"{path}:3: {from_set.value}"


def test_error_in_a_table_names_its_line():
    text = 'tracker = "ut-bytetrack"\n[uncertainty]\ntau1 = 0.6\ngreedy_order = "random"\n'
    with pytest.raises(UtrackError, match=r"^<text>:4: uncertainty.greedy_order must be one of"):
        config_from_toml(text)


def test_set_error_is_not_blamed_on_the_file():
    with pytest.raises(UtrackError, match=r"^unknown OCSORTConfig key 'nope'"):
        config_from_toml(ISSUE_FILE, overrides=["nope=1"])


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        ("max_age = = 4", r"^<text>: not valid TOML"),
        ("max_age = 4", r"^<text>: no tracker: add tracker"),
        ('tracker = "sort"', r"^<text>:1: unknown tracker 'sort'"),
        ("tracker = 3", r"^<text>:1: tracker must be a string"),
        ('tracker = "ocsort"\nmax_age = [1, 2]', r"^<text>:2: max_age = \[1, 2\]: a list is not"),
        ('tracker = "ocsort"\nwhen = 1979-05-27', r"^<text>:2: when = .*: a date is not"),
        ("tracker.toml", r"pass pathlib.Path\('tracker.toml'\)"),
    ],
)
def test_file_errors(text, pattern):
    with pytest.raises(UtrackError, match=pattern):
        config_from_toml(text)


def test_unreadable_file(tmp_path):
    with pytest.raises(UtrackError, match=r"missing.toml: cannot read the config file"):
        config_from_toml(tmp_path / "missing.toml")


def test_write_config_toml_is_read_back(tmp_path):
    cfg = dataclasses.replace(OCSORTConfig(), max_age=60)
    path = tmp_path / "t.toml"
    write_config_toml(path, cfg, tracker="ocsort", comment="made by a test\nsecond line")
    text = path.read_text(encoding="utf-8")
    assert text.startswith("# made by a test\n# second line\n")
    assert config_from_toml(Path(path)) == cfg
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.toml"]  # no temporary left


def test_config_to_toml_rejects_non_configs():
    with pytest.raises(UtrackError, match="needs a config instance"):
        config_to_toml(OCSORTConfig)
