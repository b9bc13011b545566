"""Release readiness: two distributions, utrack-core (NumPy alone) and probyolox.

scripts/test.sh builds each distribution's sdist and, from it, its wheel into a temporary
folder (so the wheels are what a clean checkout produces), runs ``twine check`` on them and
passes the folder as ``UTRACK_DIST_DIR``; without it these tests build the wheels themselves.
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


def _build_wheel(out: Path, project: Path) -> Path:
    pytest.importorskip("build", reason="building the wheel needs `build` (dev group)")
    pytest.importorskip("hatchling", reason="building the wheel needs hatchling (dev group)")
    command = [sys.executable, "-m", "build", "--wheel", "--no-isolation", "--outdir", str(out)]
    subprocess.run(
        [*command, str(project)], check=True, capture_output=True, text=True, timeout=600
    )
    return out


@pytest.fixture(scope="module")
def dist_dir(tmp_path_factory) -> Path:
    given = os.environ.get("UTRACK_DIST_DIR")
    if given:
        return Path(given)
    out = tmp_path_factory.mktemp("dist")
    _build_wheel(out, ROOT)
    return _build_wheel(out, ROOT / "packages" / "probyolox")


def _one_wheel(folder: Path, name: str) -> Path:
    wheels = sorted(folder.glob(f"{name}-*.whl"))
    assert len(wheels) == 1, f"{folder}: expected one {name} wheel, found {wheels}"
    return wheels[0]


@pytest.fixture(scope="module")
def wheel(dist_dir: Path) -> Path:
    return _one_wheel(dist_dir, "utrack_core")


@pytest.fixture(scope="module")
def detector_wheel(dist_dir: Path) -> Path:
    return _one_wheel(dist_dir, "probyolox")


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
    assert extras == {"fast", "eval", "draw", "ray"}, extras
    assert not any(r.startswith(("torch", "onnx")) for r in requires), requires
    # the supervision adapter's dependency is the user's, never the wheel's
    assert not any(r.startswith("supervision") for r in requires)


def test_wheel_version_contents_and_entry_points(wheel: Path) -> None:
    meta, names = _metadata(wheel)
    assert meta["Version"] == utrack_core.__version__
    assert meta["License-Expression"] == "MIT"
    assert "utrack_core/py.typed" in names
    assert "utrack_core/io/adapters.py" in names and "utrack_core/io/config_toml.py" in names
    # the core's wheel holds utrack_core alone: no detector, no weights
    assert all(n.startswith(("utrack_core/", "utrack_core-")) for n in names), [
        n for n in names if not n.startswith(("utrack_core/", "utrack_core-"))
    ]
    assert not any(n.endswith((".pt", ".pth", ".onnx")) for n in names)
    with zipfile.ZipFile(wheel) as zf:
        entry = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
        text = zf.read(entry).decode("utf-8")
    assert "utrack = utrack_core.cli:main" in text and "probyolox" not in text


def test_detector_wheel_carries_the_checkpoint_its_licence_and_requires_the_core(
    detector_wheel: Path,
) -> None:
    import probyolox

    meta, names = _metadata(detector_wheel)
    assert meta["Name"] == "probyolox" and meta["Version"] == probyolox.__version__
    requires = meta.get_all("Requires-Dist") or []
    core = sorted(r for r in requires if "extra ==" not in r)
    assert "torch==2.13.0" in core and any(r.startswith("utrack-core>=") for r in core), core
    assert not any(n.startswith("utrack_core/") for n in names)
    assert "probyolox/py.typed" in names and "probyolox/cli.py" in names
    for suffix in (".pt", ".md", ".json"):
        assert f"probyolox/weights/pets09-person{suffix}" in names
    # the weights' research-only terms are in the metadata, not hidden behind MIT
    assert "CC-BY-NC-SA-3.0" in meta["License-Expression"]
    assert "LicenseRef-PETS2009-research-use" in meta["License-Expression"]
    licence = next(n for n in names if n.endswith("licenses/WEIGHTS-LICENSE.md"))
    with zipfile.ZipFile(detector_wheel) as zf:
        assert "non-commercial research use" in zf.read(licence).decode("utf-8")
        entry = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
        assert "probyolox = probyolox.cli:main" in zf.read(entry).decode("utf-8")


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
    assert writers == ["src/probyolox/_version.py", "src/utrack_core/_version.py"]
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert f"## [{version}]" in changelog
