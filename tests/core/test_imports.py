"""Rule 1: the core imports NumPy and nothing else at import time; probyolox never.

Each check runs in a fresh interpreter, so modules imported by other tests (SciPy, lap)
cannot mask a violation.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

import utrack_core

FORBIDDEN = (
    "torch", "scipy", "cv2", "lap", "trackeval", "matplotlib", "PIL", "probyolox", "numba",
    "ray",
)
PACKAGE_DIR = Path(utrack_core.__file__).resolve().parent

_WALK = """
import importlib, json, pkgutil, sys
import utrack_core
names = ["utrack_core"]
names += [m.name for m in pkgutil.walk_packages(utrack_core.__path__, "utrack_core.")]
# `python -m` entry points run a command line when imported; they are not library modules.
# The numba kernels (trackers._numba._jit_*) are the optional accelerator itself: only the
# "numba" backend imports them (test_numpy_backend_never_imports_numba).
names = [n for n in names if not n.endswith(".__main__") and "._jit_" not in n]
errors = {}
for name in names:
    try:
        importlib.import_module(name)
    except Exception as exc:  # reported, not hidden
        errors[name] = f"{type(exc).__name__}: {exc}"
# a None entry in sys.modules blocks an import; it is not a loaded module
loaded = sorted({m.split(".")[0] for m, mod in sys.modules.items() if mod is not None})
print(json.dumps({"names": names, "errors": errors, "loaded": loaded}))
"""


def _run(code: str) -> dict[str, list[str]]:
    out = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    result: dict[str, list[str]] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def test_import_utrack_core_is_numpy_only() -> None:
    res = _run(
        "import json, sys, utrack_core; "
        "print(json.dumps({'loaded': sorted({m.split('.')[0] for m, mod in sys.modules.items() "
        "if mod is not None})}))"
    )
    bad = set(FORBIDDEN) & set(res["loaded"])
    assert not bad, f"import utrack_core loaded {sorted(bad)}"
    assert "numpy" in res["loaded"]


TOP_LEVEL = ("ByteTrack", "OCSORT", "ByteTrackConfig", "OCSORTConfig", "UncertaintyConfig",
             "Detections", "Tracks")

_LAZY = """
import json, sys
import utrack_core
before = sorted(m for m in sys.modules if m.startswith("utrack_core."))
from utrack_core import (ByteTrack, OCSORT, ByteTrackConfig, OCSORTConfig, UncertaintyConfig,
                         Detections, Tracks)
import utrack_core.io.adapters, utrack_core.io.config_toml
loaded = sorted({m.split(".")[0] for m, mod in sys.modules.items() if mod is not None})
print(json.dumps({"before": before, "loaded": loaded}))
"""


def test_top_level_names_are_lazy_and_numpy_only() -> None:
    """`import utrack_core` loads no tracker module; the names then load NumPy-only code."""
    res = _run(_LAZY)
    assert not {m for m in res["before"] if m.startswith(("utrack_core.trackers",
                                                          "utrack_core.config"))}, res["before"]
    bad = (set(FORBIDDEN) | {"supervision", "ultralytics"}) & set(res["loaded"])
    assert not bad, f"the top-level names loaded {sorted(bad)}"


def test_top_level_names_are_the_defining_objects() -> None:
    from utrack_core import config, trackers, tracks

    for name in TOP_LEVEL:
        assert name in utrack_core.__all__ and name in dir(utrack_core)
    assert utrack_core.ByteTrack is trackers.ByteTrack and utrack_core.OCSORT is trackers.OCSORT
    assert utrack_core.UncertaintyConfig is config.UncertaintyConfig
    assert utrack_core.Tracks is tracks.Tracks
    for name in utrack_core.__all__:
        getattr(utrack_core, name)  # every exported name resolves
    with pytest.raises(AttributeError, match="has no attribute 'Bytetrack'"):
        _ = utrack_core.Bytetrack


def test_every_submodule_is_numpy_only() -> None:
    res = _run(_WALK)
    names = set(res["names"])
    # the walk really covers the core modules and the subpackages that exist
    for mod in ("boxes", "kalman", "matching", "ellipse", "costs", "detections", "config"):
        assert f"utrack_core.{mod}" in names
    for sub in ("io", "eval", "trackers"):
        if (PACKAGE_DIR / sub / "__init__.py").exists() or (PACKAGE_DIR / sub).is_dir():
            assert any(n.startswith(f"utrack_core.{sub}.") for n in names), sub
    assert not res["errors"], res["errors"]
    bad = set(FORBIDDEN) & set(res["loaded"])
    assert not bad, f"importing every utrack_core module loaded {sorted(bad)}"


_NUMPY_BACKEND = """
import json, sys
import numpy as np
from utrack_core import Detections
from utrack_core.config import ByteTrackConfig, OCSORTConfig
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack
dets = Detections(boxes=np.array([[0., 0., 10., 20.]]), scores=np.array([0.9]),
                  covariances=np.eye(4)[None])
for t in (ByteTrack(ByteTrackConfig(backend="numpy")), OCSORT(OCSORTConfig(backend="numpy")),
          ByteTrack(uncertaintytrack("bytetrack")), OCSORT(uncertaintytrack("ocsort"))):
    for _ in range(3):
        t.update(dets)
loaded = sorted({m.split(".")[0] for m, mod in sys.modules.items() if mod is not None})
print(json.dumps({"loaded": loaded}))
"""


def test_numpy_backend_never_imports_numba() -> None:
    """Trackers on the NumPy kernels (the default, numba installed or not) run on NumPy alone."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "UTRACK_BACKEND"}  # the default
    out = subprocess.run(
        [sys.executable, "-c", _NUMPY_BACKEND], check=False, capture_output=True, text=True,
        timeout=120, env=env,
    )
    assert out.returncode == 0, out.stderr
    loaded = json.loads(out.stdout.strip().splitlines()[-1])["loaded"]
    assert "numba" not in loaded
    assert not {"torch", "cv2", "trackeval"} & set(loaded)  # SciPy/lap: the solver's choice


def test_probyolox_and_its_command_line_never_import_ray() -> None:
    """Ray is the optional back-end of --ray: importing the detector side never loads it."""
    pytest.importorskip("torch", reason="probyolox needs torch")
    res = _run(
        "import json, sys, probyolox, probyolox.cli, probyolox.batch, utrack_core.parallel; "
        "import utrack_core.cli.track; "
        "print(json.dumps({'loaded': sorted({m.split('.')[0] for m, mod in sys.modules.items() "
        "if mod is not None})}))"
    )
    assert "torch" in res["loaded"]  # the import really happened
    assert "ray" not in res["loaded"]


def _imported_roots(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    roots: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize(
    "path", sorted(PACKAGE_DIR.rglob("*.py")), ids=lambda p: str(p.relative_to(PACKAGE_DIR))
)
def test_core_never_imports_probyolox(path: Path) -> None:
    """Not even lazily inside a function: probyolox may import utrack_core, never the reverse."""
    assert "probyolox" not in _imported_roots(path)
