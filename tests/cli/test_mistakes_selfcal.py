"""Issue #29 part 2: `--set uncertainty.covariance_scale=...` on the command line."""

from __future__ import annotations

from pathlib import Path

import pytest

from .test_conventions import one_error_line, run
from .test_mistakes_track_tune import cov_file, cov_frames  # noqa: F401 (fixtures)

UT = ["--tracker", "ut-bytetrack", "--variant", "calibrated"]


def test_unknown_covariance_scale_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path  # noqa: F811
) -> None:
    out = tmp_path / "o.txt"
    code, _, err = run(capsys, "track", *UT, "--detections", cov_file, "--output", out,
                       "--set", "uncertainty.covariance_scale=auto")
    line = one_error_line(err, "track")
    assert code == 2
    assert line.endswith("uncertainty.covariance_scale must be one of "
                         "['fixed', 'online', 'online_measurement', 'guarded'], got 'auto'")
    assert not out.exists()


def test_ocsort_with_online_scale_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path  # noqa: F811
) -> None:
    out = tmp_path / "o.txt"
    code, _, err = run(capsys, "track", "--tracker", "ut-ocsort", "--variant", "calibrated",
                       "--detections", cov_file, "--output", out,
                       "--set", "uncertainty.measurement_noise=jacobian",
                       "--set", "uncertainty.covariance_scale=online")
    line = one_error_line(err, "track")
    assert code != 0
    assert "uncertainty.covariance_scale='online' applies to ByteTrack only" in line
    assert "set it to 'fixed'" in line
    assert not out.exists()


@pytest.mark.parametrize("mode", ["online_measurement", "guarded"])
def test_online_scale_runs_and_changes_the_tracks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], cov_file: Path, mode: str  # noqa: F811
) -> None:
    fixed, online = tmp_path / "fixed.txt", tmp_path / "online.txt"
    common = ["track", *UT, "--detections", cov_file, "--quiet"]
    # (the preset itself is "guarded" since session 19: compare with R as given)
    assert run(capsys, *common, "--output", fixed,
               "--set", "uncertainty.covariance_scale=fixed")[0] == 0
    code, _, err = run(capsys, *common, "--output", online,
                       "--set", f"uncertainty.covariance_scale={mode}")
    assert code == 0, err
    a, b = fixed.read_text().splitlines(), online.read_text().splitlines()
    assert len(a) > 100 and a != b
