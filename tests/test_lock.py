"""The test environment is locked: every dev tool pinned exactly, every package in the lock.

A release elsewhere (mypy 2.5.0 once turned the test command red before any test ran) must
never change what ``bash scripts/test.sh`` installs; scripts/lock.sh refreshes the lock and
scripts/check_lock.py fails the test command when the installed environment drifts from it.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest
import tomllib

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements" / "test-lock.txt"
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def _check_lock():
    spec = importlib.util.spec_from_file_location("check_lock", ROOT / "scripts" / "check_lock.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _name(requirement: str) -> str:
    return _check_lock().canonical(re.split(r"[<>=!~;\[ ]", requirement, maxsplit=1)[0])


def _group_strings() -> list[str]:
    groups = PYPROJECT["dependency-groups"]
    return [item for items in groups.values() for item in items if isinstance(item, str)]


def test_every_dev_tool_is_pinned_exactly_and_as_in_the_lock() -> None:
    pins = _check_lock().read_lock(LOCK)
    for requirement in _group_strings():
        name, sep, version = requirement.partition("==")
        assert sep and re.fullmatch(r"[0-9][0-9A-Za-z.+]*", version), requirement
        assert pins[_check_lock().canonical(name)] == version, requirement


def test_the_lock_holds_every_extra_and_torch_2_13() -> None:
    pins = _check_lock().read_lock(LOCK)
    extras = PYPROJECT["project"]["optional-dependencies"]
    runtime = PYPROJECT["project"]["dependencies"]
    for requirement in [*runtime, *(r for v in extras.values() for r in v)]:
        if "python_version < '3.11'" in requirement:
            continue  # the lock is for CPython 3.11
        assert _name(requirement) in pins, requirement
    assert pins["torch"].startswith("2.13.0"), "other torch versions pull a multi-GB CUDA build"
    assert "utrack-core" not in pins, "the project itself is installed from the tree"


def test_check_lock_reports_drift(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pins = _check_lock().read_lock(LOCK)
    lock = tmp_path / "lock.txt"
    # numpy at another version, pytest missing: both named, with the command that fixes it
    lines = [f"{n}=={'0.0.1' if n == 'numpy' else v}" for n, v in pins.items() if n != "pytest"]
    lock.write_text("# header\n" + "\n".join(lines) + "\n")
    assert _check_lock().main(["check_lock.py", str(lock)]) == 1
    err = capsys.readouterr().err
    assert "lock says 0.0.1" in err and "numpy" in err
    assert "pytest" in err and "not in the lock" in err
    assert "bash scripts/lock.sh" in err and err.count("\n") == 1


def test_read_lock_names_a_malformed_line(tmp_path: Path) -> None:
    lock = tmp_path / "lock.txt"
    lock.write_text("numpy==2.0\nscipy>=1\n")
    with pytest.raises(SystemExit, match=r"lock.txt:2: expected 'name==version'"):
        _check_lock().read_lock(lock)
