"""Package boundaries: probyolox imports utrack_core, never the reverse; torch is pinned."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TORCH_PIN = "torch==2.13.0"


def test_core_never_imports_probyolox_or_torch() -> None:
    code = (
        "import sys, utrack_core, utrack_core.io; "
        "bad = {'probyolox', 'torch'} & set(sys.modules); assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    offenders = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "src" / "utrack_core").rglob("*.py")
        if re.search(r"^\s*(from|import)\s+probyolox\b", p.read_text(), re.MULTILINE)
    ]
    assert offenders == []


def test_probyolox_imports_the_core() -> None:
    pytest.importorskip("torch", reason="probyolox needs torch")
    code = "import sys, probyolox; assert 'utrack_core' in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


def test_library_code_does_not_print() -> None:
    hits = [
        f"{p.name}:{i}"
        for p in (ROOT / "src" / "probyolox").rglob("*.py")
        if p.name != "cli.py"
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if re.match(r"\s*print\(", line)
    ]
    assert hits == []


def test_torch_is_pinned_where_the_project_installs_it() -> None:
    # the core never requires torch; the detector's distribution pins it
    assert not re.findall(r'"(torch[^"]*)"', (ROOT / "pyproject.toml").read_text())
    pyproject = (ROOT / "packages" / "probyolox" / "pyproject.toml").read_text()
    torch_specs = re.findall(r'"(torch[^"]*)"', pyproject)
    assert torch_specs and all(spec == TORCH_PIN for spec in torch_specs), torch_specs
    ci = ROOT / ".ci" / "run"
    if ci.is_file():
        for spec in re.findall(r"\btorch[=<>~!]=?[\w.+]*", ci.read_text()):
            assert spec == TORCH_PIN, spec


def test_probyolox_uses_only_public_utrack_core_api() -> None:
    # a private module (any dotted part starting with "_") of the core is not the detector's
    private = re.compile(r"^\s*(?:from|import)\s+(utrack_core(?:\.\w+)*)", re.MULTILINE)
    offenders = sorted(
        f"{p.relative_to(ROOT)}: {name}"
        for p in (ROOT / "src" / "probyolox").rglob("*.py")
        for name in private.findall(p.read_text())
        if any(part.startswith("_") for part in name.split(".")[1:])
    )
    assert offenders == []
