"""Release readiness: the wheel requires NumPy alone, the version is written once.

scripts/test.sh builds the sdist and, from it, the wheel into a temporary folder (so the
wheel is what a clean checkout produces), runs ``twine check`` on both and passes the
folder as ``UTRACK_DIST_DIR``; without it this test builds the wheel itself.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import zipfile
from email.parser import Parser
from pathlib import Path

import pytest

import utrack_core

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    given = os.environ.get("UTRACK_DIST_DIR")
    if given:
        wheels = sorted(Path(given).glob("utrack_core-*.whl"))
        assert len(wheels) == 1, f"{given}: expected one wheel, found {wheels}"
        return wheels[0]
    pytest.importorskip("build", reason="building the wheel needs `build` (dev group)")
    pytest.importorskip("hatchling", reason="building the wheel needs hatchling (dev group)")
    out = tmp_path_factory.mktemp("dist")
    command = [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(out)]
    subprocess.run([*command, str(ROOT)], check=True, capture_output=True, text=True, timeout=600)
    return next(out.glob("utrack_core-*.whl"))


def _metadata(wheel: Path):
    with zipfile.ZipFile(wheel) as zf:
        name = next(n for n in zf.namelist() if n.endswith(".dist-info/METADATA"))
        return Parser().parsestr(zf.read(name).decode("utf-8")), zf.namelist()


def test_wheel_requires_numpy_alone(wheel: Path) -> None:
    meta, _ = _metadata(wheel)
    requires = meta.get_all("Requires-Dist") or []
    core = [r for r in requires if "extra ==" not in r]
    assert core == ["numpy>=1.26"], core
    extras = set(meta.get_all("Provides-Extra") or [])
    assert {"fast", "eval", "draw", "detector", "onnx"} <= extras
    # the supervision adapter's dependency is the user's, never the wheel's
    assert not any(r.startswith("supervision") for r in requires)


def test_wheel_version_contents_and_entry_points(wheel: Path) -> None:
    meta, names = _metadata(wheel)
    assert meta["Version"] == utrack_core.__version__
    assert meta["License-Expression"] == "MIT"
    assert "utrack_core/py.typed" in names
    assert "utrack_core/adapters.py" in names and "utrack_core/config_io.py" in names
    assert any(n.startswith("probyolox/weights/") and n.endswith(".pt") for n in names)
    assert not any(n.startswith(("tests/", "benchmarks/", "examples/")) for n in names)
    with zipfile.ZipFile(wheel) as zf:
        entry = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
        text = zf.read(entry).decode("utf-8")
    assert "utrack = utrack_core.cli:main" in text and "probyolox = probyolox.cli:main" in text


def test_version_is_written_once() -> None:
    version = utrack_core.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+", version)
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert 'dynamic = ["version"]' in pyproject and f'"{version}"' not in pyproject
    pattern = re.compile(r"""__version__\s*=\s*["']""")
    writers = sorted(
        str(p.relative_to(ROOT))
        for p in (ROOT / "src").rglob("*.py")
        if pattern.search(p.read_text())
    )
    assert writers == ["src/utrack_core/_version.py"]
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert f"## [{version}]" in changelog
