"""Constructing or running a tracker starts no process and writes no file (issue #28, step 1).

Each check runs a fresh interpreter with numba installed, an empty ``NUMBA_CACHE_DIR`` and
``HOME`` in ``tmp_path``: it builds every tracker and preset with its defaults and runs
them on a seeded stream, and must leave no process behind (found by a marker variable in
the environment, which any descendant inherits, and by the interpreter's session) and no
new file in the package, the cache directories or the working directory; a second fresh
run gives the same results and the same output type. Bytecode writing is switched off
(``PYTHONDONTWRITEBYTECODE``): ``.pyc`` files are the interpreter's, not the library's.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import uuid
import warnings
from pathlib import Path

import pytest

import utrack_core

SINGLE_BACKEND = True  # the subprocesses choose their backends (tests/trackers/conftest.py)
HAS_NUMBA = importlib.util.find_spec("numba") is not None
needs_numba = pytest.mark.skipif(
    not HAS_NUMBA, reason="numba (optional accelerator) is not installed"
)
PACKAGE = Path(utrack_core.__file__).resolve().parent

_SCRIPT = r"""
import hashlib, json, os, sys
import numpy as np
import utrack_core
from utrack_core import Detections
from utrack_core.config import ByteTrackConfig, OCSORTConfig
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack

def stream(frames=30, n=12, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, 600.0, (n, 2))
    wh = rng.uniform(20.0, 60.0, (n, 2)) * [1.0, 2.0]
    vel = rng.normal(0.0, 2.0, (n, 2))
    for f in range(frames):
        xy += vel
        seen = rng.random(n) > (1.0 if f == 7 else 0.15)  # frame 8 is empty
        boxes = np.concatenate([xy, xy + wh], axis=1)[seen] + rng.normal(0.0, 0.5, (seen.sum(), 4))
        k = len(boxes)
        scores = np.where(rng.random(k) < 0.7, rng.uniform(0.6, 0.95, k), rng.uniform(0.15, 0.6, k))
        a = rng.normal(0.0, 1.0, (k, 4, 4))
        covs = a @ a.swapaxes(1, 2) + np.eye(4) * rng.uniform(0.5, 30.0, (k, 1, 1))
        yield Detections(boxes=boxes, scores=scores, covariances=0.5 * (covs + covs.swapaxes(1, 2)))

configs = {"bytetrack": ByteTrackConfig(), "ocsort": OCSORTConfig()}
for t in ("bytetrack", "ocsort"):
    configs[f"ut-{t}"] = uncertaintytrack(t)
    configs[f"ut-{t}-released"] = uncertaintytrack(t, released=True)
    configs[f"ut-{t}-calibrated"] = uncertaintytrack(t, variant="calibrated")
only = sys.argv[1:]
frames = list(stream())
out = {"package": os.path.dirname(utrack_core.__file__), "runs": {}}
for name, cfg in configs.items():
    if only and name not in only:
        continue
    tracker = (ByteTrack if isinstance(cfg, ByteTrackConfig) else OCSORT)(cfg)
    h, types, rows = hashlib.sha256(), set(), 0
    for d in frames:
        tr = tracker.update(d)
        types.add(type(tr).__module__ + "." + type(tr).__qualname__)
        rows += len(tr)
        for a in (tr.ids, tr.boxes, tr.covariances, tr.scores, tr.labels, tr.detection_index):
            h.update(a.tobytes())
    out["runs"][name] = {"digest": h.hexdigest(), "types": sorted(types), "rows": rows,
                         "kernels": tracker._k.name}
children = []
for task in os.listdir("/proc/self/task"):
    with open(f"/proc/self/task/{task}/children") as fh:
        children += fh.read().split()
out["children"] = children
out["numba_imported"] = "numba" in sys.modules
print(json.dumps(out))
"""


def _files(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under `root`: relative path -> (size, mtime in ns)."""
    out = {}
    for p in root.rglob("*"):
        if p.is_file():
            st = p.stat()
            out[str(p.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out


def _left_behind(marker: str, session: int) -> list[str]:
    """Processes that carry `marker` in their environment or belong to `session`."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            environ = (proc / "environ").read_bytes()
            stat = (proc / "stat").read_text()
        except OSError:  # gone, or not ours
            continue
        sid = int(stat.rsplit(")", 1)[1].split()[4])  # field 6 of proc(5), after the name
        if marker.encode() in environ or sid == session:
            found.append(f"{proc.name}: {(proc / 'cmdline').read_bytes()!r}")
    return found


def _fresh_run(tmp: Path, env_extra: dict[str, str], *only: str) -> dict[str, object]:
    """Run the script in a fresh interpreter; check what it left behind; return its output."""
    home, cwd = tmp / "home", tmp / "cwd"
    for d in (home, cwd):
        d.mkdir(exist_ok=True)
    marker = f"UTRACK_TEST_MARK={uuid.uuid4().hex}"
    env = {k: v for k, v in os.environ.items()
           if k not in ("UTRACK_BACKEND", "NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(HOME=str(home), PYTHONDONTWRITEBYTECODE="1", **env_extra)
    env[marker.split("=")[0]] = marker.split("=")[1]
    before = _files(PACKAGE)
    proc = subprocess.Popen(
        [sys.executable, "-c", _SCRIPT, *only], cwd=cwd, env=env, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    stdout, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 0, stderr
    assert stderr == ""  # no warning, no log output
    assert _left_behind(marker, proc.pid) == []
    assert _files(PACKAGE) == before, "files written in the package"
    assert _files(cwd) == {}, "files written in the working directory"
    out: dict[str, object] = json.loads(stdout.strip().splitlines()[-1])
    assert Path(str(out["package"])).resolve() == PACKAGE
    assert out["children"] == []
    return out


@needs_numba
def test_defaults_start_no_process_write_no_file_and_repeat_exactly(tmp_path):
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    first = _fresh_run(tmp_path, {"NUMBA_CACHE_DIR": str(cache)})
    assert _files(cache) == {} and _files(tmp_path / "home") == {}
    assert first["numba_imported"] is False
    runs = first["runs"]
    assert isinstance(runs, dict) and len(runs) == 8
    for name, run in runs.items():
        assert run["types"] == ["utrack_core.tracks.Tracks"], name
        assert run["kernels"] == "numpy", name
        assert run["rows"] > 50, name  # the stream really produced tracks
    second = _fresh_run(tmp_path, {"NUMBA_CACHE_DIR": str(cache)})
    assert second["runs"] == runs
    assert _files(cache) == {} and _files(tmp_path / "home") == {}


@needs_numba
@pytest.mark.slow
def test_named_numba_compiles_in_process_into_the_user_cache(tmp_path):
    """UTRACK_BACKEND=numba, no NUMBA_CACHE_DIR: only the user cache directory is written."""
    env = {"UTRACK_BACKEND": "numba"}
    numpy_run = _fresh_run(tmp_path, {"UTRACK_BACKEND": "numpy"}, "bytetrack")["runs"]
    cold = _fresh_run(tmp_path, env, "bytetrack")
    cache = tmp_path / "home" / ".cache" / "utrack_core" / "numba"
    written = _files(tmp_path / "home")
    assert written and all(p.startswith(".cache/utrack_core/numba/") for p in written)
    assert any(p.endswith(".nbi") for p in written)  # numba's cache index files
    warm = _fresh_run(tmp_path, env, "bytetrack")
    assert _files(tmp_path / "home") == written  # loaded from the cache, nothing rewritten
    assert isinstance(cold["runs"], dict) and warm["runs"] == cold["runs"]
    run = cold["runs"]["bytetrack"]
    assert run["kernels"] == "numba" and run["types"] == ["utrack_core.tracks.Tracks"]
    assert isinstance(numpy_run, dict) and run["rows"] == numpy_run["bytetrack"]["rows"]
    assert cache.is_dir()


@needs_numba
def test_kernel_cache_goes_to_numba_cache_dir_or_the_user_cache(monkeypatch, tmp_path):
    import numba

    from utrack_core.trackers._numba import _jit_cache

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path / "numba"))
    assert _jit_cache.cache_dir() == str(tmp_path / "numba")
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    expected = tmp_path / "xdg" / "utrack_core" / "numba"
    if sys.platform.startswith("linux"):
        assert _jit_cache.cache_dir() == str(expected)
    monkeypatch.setattr(_jit_cache, "cache_dir", lambda: str(expected))

    def add_one(x):
        return x + 1

    kernel = _jit_cache.jit(add_one)
    assert kernel(41) == 42
    cached = sorted(p.name for p in expected.rglob("*") if p.is_file())
    assert any(".add_one-" in n and n.endswith(".nbi") for n in cached), cached
    assert not list((Path(__file__).parent / "__pycache__").glob("*add_one*.nb*"))


@needs_numba
def test_an_unwritable_kernel_cache_compiles_without_one_and_without_a_warning(
    monkeypatch, tmp_path
):
    from utrack_core.trackers._numba import _jit_cache

    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setattr(_jit_cache, "cache_dir", lambda: str(blocker / "sub"))  # a file in the way

    def add_two(x):
        return x + 2

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        kernel = _jit_cache.jit(add_two)
        assert kernel(40) == 42
    assert type(kernel._cache).__name__ == "NullCache"  # numba's "no cache"
    assert not list((Path(__file__).parent / "__pycache__").glob("*add_two*.nb*"))
