"""Frozen configs with the reference defaults, range checks, mappings and ``--set`` overrides."""

from __future__ import annotations

import dataclasses

import pytest

from utrack_core import UtrackError
from utrack_core.config import (
    ByteTrackConfig,
    OCSORTConfig,
    UncertaintyConfig,
    apply_overrides,
    config_from_mapping,
    config_to_dict,
)


def test_bytetrack_defaults_are_the_reference() -> None:
    c = ByteTrackConfig()
    # tools/track.py and byte_tracker.py literals
    assert (c.high_score_threshold, c.low_score_threshold, c.new_track_score_margin) == (
        0.6,
        0.1,
        0.1,
    )
    assert (c.first_round_max_cost, c.second_round_max_cost, c.unconfirmed_max_cost) == (
        0.9,
        0.5,
        0.7,
    )
    assert (c.duplicate_max_cost, c.track_buffer, c.frame_rate) == (0.15, 30, 30.0)
    assert c.fuse_score and c.iou_pixel_offset == 1.0 and not c.class_aware
    assert c.new_track_threshold == pytest.approx(0.7)
    assert c.max_time_lost == 30  # int(30 / 30 * 30)
    assert ByteTrackConfig(frame_rate=25, track_buffer=30).max_time_lost == 25
    assert not c.uncertainty.any_enabled


def test_ocsort_defaults_are_the_reference() -> None:
    c = OCSORTConfig()
    assert (c.det_threshold, c.low_score_threshold, c.iou_threshold) == (0.6, 0.1, 0.3)
    assert (c.delta_t, c.inertia, c.max_age, c.min_hits) == (3, 0.2, 30, 3)
    assert not c.use_byte
    assert c.effective_max_age == 30
    assert OCSORTConfig(frame_rate=15).effective_max_age == 30  # not scaled by default
    assert OCSORTConfig(frame_rate=15, scale_max_age_with_frame_rate=True).effective_max_age == 15


def test_uncertainty_defaults_and_any_enabled() -> None:
    u = UncertaintyConfig()
    assert (u.measurement_noise, u.tau1, u.tau2, u.ellipse_rule, u.ellipse_prob) == (
        "fixed",
        0.7,
        0.3,
        "paper",
        0.95,
    )
    assert (u.relaxation_min_giou, u.greedy_order, u.mahalanobis_gate) == (0.3, "entropy", None)
    assert not u.any_enabled
    for change in (
        {"measurement_noise": "jacobian"},
        {"ellipse_filter": True},
        {"relaxation": True},
        {"mahalanobis_gate": 9.49},
        {"births_from_relaxed_boxes": True},
    ):
        assert dataclasses.replace(u, **change).any_enabled, change


def test_frozen_and_keyword_only() -> None:
    c = ByteTrackConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.track_buffer = 5  # type: ignore[misc]
    with pytest.raises(TypeError):
        ByteTrackConfig(0.5)
    # each instance gets its own (equal) default UncertaintyConfig
    assert ByteTrackConfig().uncertainty == ByteTrackConfig().uncertainty


# ----------------------------------------------------------------------------- range checks
@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        (
            {"high_score_threshold": 0.1},
            r"need 0 <= low_score_threshold < high_score_threshold <= 1, got 0.1 and 0.1",
        ),
        (
            {"high_score_threshold": 1.5},
            r"need 0 <= low_score_threshold < high_score_threshold <= 1",
        ),
        ({"low_score_threshold": -0.1}, r"need 0 <= low_score_threshold"),
        (
            {"new_track_score_margin": 2.0},
            r"new_track_score_margin must lie in \[0.0, 1.0\], got 2.0",
        ),
        ({"first_round_max_cost": 0.0}, r"first_round_max_cost must lie in \(0, 2\], got 0.0"),
        ({"duplicate_max_cost": 3.0}, r"duplicate_max_cost must lie in \(0, 2\], got 3.0"),
        ({"track_buffer": -1}, r"track_buffer must be a non-negative int, got -1"),
        ({"track_buffer": 2.5}, r"track_buffer must be a non-negative int, got 2.5"),
        ({"track_buffer": True}, r"track_buffer must be a non-negative int, got True"),
        ({"frame_rate": 0}, r"frame_rate must be a finite positive number, got 0"),
        ({"frame_rate": float("inf")}, r"frame_rate must be a finite positive number, got inf"),
        ({"iou_pixel_offset": -1.0}, r"iou_pixel_offset must be a finite number >= 0, got -1.0"),
        ({"fuse_score": 1}, r"fuse_score must be a bool, got 1"),
        (
            {"solver": "hungarian"},
            r"solver must be 'auto', 'lap', 'scipy' or 'numpy', got 'hungarian'",
        ),
        ({"uncertainty": {"tau1": 0.5}}, r"uncertainty must be an UncertaintyConfig, got dict"),
    ],
)
def test_bytetrack_range_checks(kwargs: dict[str, object], pattern: str) -> None:
    with pytest.raises(UtrackError, match=pattern):
        ByteTrackConfig(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"det_threshold": 1.2}, r"det_threshold must lie in \[0.0, 1.0\], got 1.2"),
        ({"det_threshold": float("nan")}, r"det_threshold must lie in \[0.0, 1.0\], got nan"),
        (
            {"low_score_threshold": 0.6},
            r"low_score_threshold \(0.6\) must be below det_threshold \(0.6\)",
        ),
        ({"iou_threshold": -0.1}, r"iou_threshold must lie in \[0.0, 1.0\]"),
        ({"delta_t": 0}, r"delta_t must be a non-negative int \(delta_t >= 1\), got 0"),
        ({"max_age": -1}, r"max_age must be a non-negative int"),
        ({"min_hits": 1.0}, r"min_hits must be a non-negative int .* got 1.0"),
        ({"inertia": -0.2}, r"inertia must be a finite number >= 0, got -0.2"),
        ({"frame_rate": -30}, r"frame_rate must be a finite positive number, got -30"),
        ({"use_byte": "yes"}, r"use_byte must be a bool, got 'yes'"),
        ({"uncertainty": None}, r"uncertainty must be an UncertaintyConfig, got NoneType"),
    ],
)
def test_ocsort_range_checks(kwargs: dict[str, object], pattern: str) -> None:
    with pytest.raises(UtrackError, match=pattern):
        OCSORTConfig(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        (
            {"measurement_noise": "full"},
            r"measurement_noise must be 'fixed', 'jacobian', 'released', 'scaled' or 'nsa', "
            r"got 'full'",
        ),
        (
            {"ellipse_rule": "strict"},
            r"ellipse_rule must be 'paper', 'released' or 'axis_aligned', got 'strict'",
        ),
        ({"greedy_order": "score"}, r"greedy_order must be 'entropy' or 'input', got 'score'"),
        ({"tau1": 0.0}, r"tau1 must be a finite positive number, got 0.0"),
        ({"tau2": float("inf")}, r"tau2 must be a finite positive number, got inf"),
        ({"ellipse_prob": 1.0}, r"ellipse_prob must lie in \(0, 1\), got 1.0"),
        ({"ellipse_prob": 0.0}, r"ellipse_prob must lie in \(0, 1\), got 0.0"),
        ({"relaxation_min_giou": 1.5}, r"relaxation_min_giou must lie in \[-1.0, 1.0\], got 1.5"),
        ({"mahalanobis_gate": 0.0}, r"mahalanobis_gate must be positive or None, got 0.0"),
        ({"mahalanobis_gate": "9"}, r"mahalanobis_gate must be positive or None, got '9'"),
        ({"relaxation": "false"}, r"relaxation must be a bool, got 'false'"),
    ],
)
def test_uncertainty_range_checks(kwargs: dict[str, object], pattern: str) -> None:
    with pytest.raises(UtrackError, match=pattern):
        UncertaintyConfig(**kwargs)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- mappings
def test_config_from_mapping() -> None:
    c = config_from_mapping(ByteTrackConfig, {"track_buffer": 60, "uncertainty": {"tau1": 0.65}})
    assert c.track_buffer == 60 and c.uncertainty.tau1 == 0.65
    assert c.uncertainty.tau2 == 0.3  # unspecified nested keys keep their defaults
    assert config_from_mapping(OCSORTConfig, {}) == OCSORTConfig()
    u = UncertaintyConfig(relaxation=True)
    assert config_from_mapping(ByteTrackConfig, {"uncertainty": u}).uncertainty is u
    for cfg in (ByteTrackConfig(track_buffer=7), OCSORTConfig(uncertainty=u)):
        assert config_from_mapping(type(cfg), config_to_dict(cfg)) == cfg  # round trip


def test_config_from_mapping_errors() -> None:
    with pytest.raises(
        UtrackError,
        match=r"unknown ByteTrackConfig keys: \['track_buffr'\]; did you mean 'track_buffer'",
    ):
        config_from_mapping(ByteTrackConfig, {"track_buffr": 60})
    with pytest.raises(UtrackError, match=r"unknown UncertaintyConfig keys: \['tau3'\]"):
        config_from_mapping(ByteTrackConfig, {"uncertainty": {"tau3": 0.1}})
    with pytest.raises(UtrackError, match=r"track_buffer must be a non-negative int, got '60'"):
        config_from_mapping(ByteTrackConfig, {"track_buffer": "60"})
    with pytest.raises(UtrackError, match=r"high_score_threshold must be a number, got '0.6'"):
        config_from_mapping(ByteTrackConfig, {"high_score_threshold": "0.6"})
    with pytest.raises(UtrackError, match=r"det_threshold must lie in \[0.0, 1.0\], got \[0.5\]"):
        config_from_mapping(OCSORTConfig, {"det_threshold": [0.5]})
    with pytest.raises(UtrackError, match=r"<class 'dict'> is not a config dataclass"):
        config_from_mapping(dict, {})


# ----------------------------------------------------------------------------- overrides
def test_apply_overrides() -> None:
    base = ByteTrackConfig()
    c = apply_overrides(
        base,
        [
            "track_buffer=60",
            "high_score_threshold = 0.5",
            "fuse_score=false",
            "solver=numpy",
            "uncertainty.relaxation=yes",
            "uncertainty.tau1=0.65",
            "uncertainty.mahalanobis_gate=9.4877",
            "uncertainty.ellipse_rule=released",
        ],
    )
    assert (c.track_buffer, c.high_score_threshold, c.fuse_score, c.solver) == (
        60,
        0.5,
        False,
        "numpy",
    )
    u = c.uncertainty
    assert (u.relaxation, u.tau1, u.mahalanobis_gate, u.ellipse_rule) == (
        True,
        0.65,
        9.4877,
        "released",
    )
    assert base == ByteTrackConfig()  # the input is not modified
    c = apply_overrides(c, ["uncertainty.mahalanobis_gate=none"])
    assert c.uncertainty.mahalanobis_gate is None
    for text, value in (("1", True), ("on", True), ("TRUE", True), ("0", False), ("off", False)):
        assert apply_overrides(OCSORTConfig(), [f"use_byte={text}"]).use_byte is value
    assert apply_overrides(OCSORTConfig(), []) == OCSORTConfig()


@pytest.mark.parametrize(
    ("item", "pattern"),
    [
        ("track_buffer", r"override 'track_buffer' must look like KEY=VALUE"),
            (
                "track_bufer=3",
                r"unknown ByteTrackConfig key 'track_bufer'; did you mean 'track_buffer' or .*\?; "
                r"valid keys: high_score_threshold, ",
            ),
            ("tau1=3", r"unknown ByteTrackConfig key 'tau1'; did you mean 'uncertainty.tau1'\?"),
            ("max_age=3", r"'max_age' is a key of OCSORTConfig, not of ByteTrackConfig; the "),
            ("det_thresh=0.5", r"'det_thresh' has no single field: ByteTrack derives det_thresh"),
            ("uncertainty.tau=3", r"key 'uncertainty.tau'; did you mean 'uncertainty.tau"),
        ("track_buffer.x=3", r"'track_buffer' has no sub-keys \(in 'track_buffer.x'\)"),
        ("track_buffer=3.5", r"track_buffer must be an integer, got '3.5'"),
        ("frame_rate=fast", r"frame_rate must be a number, got 'fast'"),
        ("fuse_score=maybe", r"fuse_score must be a boolean \(true/false\), got 'maybe'"),
        ("solver=jv", r"solver must be one of \['auto', 'lap', 'scipy', 'numpy'\], got 'jv'"),
        ("uncertainty=off", r"uncertainty cannot be set from the command line"),
        (
            "uncertainty.mahalanobis_gate=big",
            r"cannot parse uncertainty.mahalanobis_gate='big': .*must be a number",
        ),
        ("high_score_threshold=2", r"need 0 <= low_score_threshold < high_score_threshold <= 1"),
        ("uncertainty.tau1=-1", r"tau1 must be a finite positive number, got -1.0"),
    ],
)
def test_apply_overrides_errors(item: str, pattern: str) -> None:
    with pytest.raises(UtrackError, match=pattern):
        apply_overrides(ByteTrackConfig(), [item])
