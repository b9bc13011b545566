"""The numba and NumPy kernel backends run the same trackers to the same results.

Every numba kernel is tested against its NumPy twin in tests/trackers/test_jit_*.py; here
whole trackers run both backends side by side on a real sequence (MOT17-09 detections
with synthetic correlated covariances) in every configuration we ship.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest

from utrack_core.config import ByteTrackConfig, OCSORTConfig, UncertaintyConfig
from utrack_core.errors import UtrackError
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack, _backend

from .test_extensions import _mot17_09_with_covariances

SINGLE_BACKEND = True  # these tests choose their backends themselves (tests/trackers/conftest.py)
HAS_NUMBA = importlib.util.find_spec("numba") is not None
needs_numba = pytest.mark.skipif(
    not HAS_NUMBA, reason="numba (optional accelerator) is not installed"
)


def _configs():
    out = {
        "bytetrack": ByteTrackConfig(),
        "ocsort": OCSORTConfig(),
        "ocsort-byte": OCSORTConfig(use_byte=True),
    }
    for tracker in ("bytetrack", "ocsort"):
        for released in (False, True):
            out[f"ut-{tracker}{'-released' if released else ''}"] = uncertaintytrack(
                tracker, released=released
            )
        ut = uncertaintytrack(tracker)
        out[f"ut-{tracker}-hungarian-gate"] = dataclasses.replace(
            ut,
            uncertainty=dataclasses.replace(
                ut.uncertainty, greedy_matching=False, mahalanobis_gate=9.4877,
                ellipse_rule="axis_aligned",
            ),
        )
        out[f"ut-{tracker}-calibrated"] = uncertaintytrack(tracker, variant="calibrated")
    # the measured, not adopted, options of issue #14
    out["bytetrack-tentative-births"] = ByteTrackConfig(uncertainty=UncertaintyConfig(
        measurement_noise="jacobian", birth_max_uncertainty=1.5, uncertain_birth_hits=3))
    out["ocsort-xyah"] = OCSORTConfig(uncertainty=UncertaintyConfig(
        measurement_noise="jacobian", ocsort_motion_noise="xyah", birth_max_uncertainty=1.5))
    return out


CONFIGS = _configs()


@pytest.fixture(scope="module")
def frames():
    return _mot17_09_with_covariances()


@needs_numba
@pytest.mark.parity
@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_numba_and_numpy_backends_track_alike(name, frames):
    cfg = CONFIGS[name]
    Tracker = ByteTrack if isinstance(cfg, ByteTrackConfig) else OCSORT
    a = Tracker(dataclasses.replace(cfg, backend="numpy"))
    b = Tracker(dataclasses.replace(cfg, backend="numba"))
    assert a._k.name == "numpy" and b._k.name == "numba"
    n_out = 0
    for i, d in enumerate(frames):
        # every 40th frame is empty, every 25th skips a frame: the coast and gap paths too
        d = d[:0] if i % 40 == 39 else d
        gap = 2 if i % 25 == 24 else 1
        ta, tb = a.update(d, frame_gap=gap), b.update(d, frame_gap=gap)
        assert ta.ids.tolist() == tb.ids.tolist(), f"frame {i + 1}"
        np.testing.assert_array_equal(ta.detection_index, tb.detection_index)
        np.testing.assert_allclose(tb.boxes, ta.boxes, rtol=1e-9, atol=1e-7)
        np.testing.assert_allclose(tb.covariances, ta.covariances, rtol=1e-7, atol=1e-7)
        np.testing.assert_array_equal(ta.scores, tb.scores)
        n_out += len(ta)
    assert n_out > 300  # the sequence really produced tracks
    assert a.num_tracks == b.num_tracks


def test_resolve_backend_names_and_errors(monkeypatch):
    monkeypatch.delenv(_backend.ENV_VAR, raising=False)
    assert _backend.resolve_backend("numpy") == "numpy"
    assert _backend.resolve_backend("auto") == ("numba" if HAS_NUMBA else "numpy")
    with pytest.raises(UtrackError, match="backend must be"):
        _backend.resolve_backend("cuda")
    monkeypatch.setenv(_backend.ENV_VAR, "numpy")
    assert _backend.resolve_backend("auto") == "numpy"
    assert _backend.resolve_backend("numpy") == "numpy"
    monkeypatch.setenv(_backend.ENV_VAR, "fortran")
    with pytest.raises(UtrackError, match="UTRACK_BACKEND must be 'numpy' or 'numba'"):
        _backend.resolve_backend("auto")
    # numba missing: "auto" falls back, a named "numba" says how to install it
    monkeypatch.delenv(_backend.ENV_VAR)
    monkeypatch.setattr(_backend, "_numba_available", lambda: False)
    assert _backend.resolve_backend("auto") == "numpy"
    with pytest.raises(ImportError, match="pip install numba"):
        _backend.resolve_backend("numba")
    with pytest.raises(ImportError, match="backend='numba' needs"):
        ByteTrack(ByteTrackConfig(backend="numba"))


def test_config_rejects_an_unknown_backend():
    for Config in (ByteTrackConfig, OCSORTConfig):
        with pytest.raises(UtrackError, match="backend must be 'auto', 'numpy' or 'numba'"):
            Config(backend="gpu")  # type: ignore[arg-type]


def test_both_kernel_sets_fill_every_field():
    fields = [f.name for f in dataclasses.fields(_backend.Kernels)]
    names = ["numpy"] + (["numba"] if HAS_NUMBA else [])
    for name in names:
        k = _backend.kernels(name)
        assert k.name == name
        for f in fields[1:]:
            if f in _backend.FUSED and name == "numpy":
                assert getattr(k, f) is None, f  # the trackers compose these steps
            else:
                assert callable(getattr(k, f)), f


def test_uncertainty_config_is_untouched_by_the_backend():
    ut = uncertaintytrack("bytetrack")
    assert dataclasses.replace(ut, backend="numpy").uncertainty == ut.uncertainty
    plain = dataclasses.replace(ByteTrackConfig(), backend="numpy")
    assert plain.uncertainty == UncertaintyConfig()


def test_numba_setup_failure_falls_back_under_auto_and_raises_when_named(monkeypatch):
    def broken(name):
        if name == "numba":
            raise RuntimeError("cannot cache function 'f': no locator available")
        return real(name)

    real = _backend._kernels_of
    monkeypatch.delenv(_backend.ENV_VAR, raising=False)
    monkeypatch.setattr(_backend, "_numba_available", lambda: True)
    monkeypatch.setattr(_backend, "_numba_installed", lambda: True)
    monkeypatch.setattr(_backend._warm, "is_warm", lambda: True)
    monkeypatch.setattr(_backend, "_kernels_of", broken)
    with pytest.warns(RuntimeWarning, match="NUMBA_CACHE_DIR.*using the NumPy kernels"):
        assert _backend.kernels("auto").name == "numpy"
    with pytest.raises(UtrackError, match="backend='numba': numba kernels could not be set up"):
        _backend.kernels("numba")
    monkeypatch.setenv(_backend.ENV_VAR, "numba")  # asked for explicitly: no silent fallback
    with pytest.raises(UtrackError, match="no locator available"):
        _backend.kernels("auto")


def test_auto_uses_numpy_and_starts_the_warm_up_while_numba_is_cold(monkeypatch):
    calls = []
    monkeypatch.delenv(_backend.ENV_VAR, raising=False)
    monkeypatch.setattr(_backend, "_numba_installed", lambda: True)
    monkeypatch.setattr(_backend._warm, "is_warm", lambda: False)
    monkeypatch.setattr(_backend._warm, "start", lambda: calls.append(1) or "started")
    assert _backend.kernels("auto").name == "numpy"
    assert ByteTrack()._k.name == "numpy"  # a default config is "auto"
    assert len(calls) == 2  # _warm.start itself starts one process per process at most
    monkeypatch.setattr(_backend._warm, "start", lambda: "unwritable: read-only file system")
    with pytest.warns(RuntimeWarning, match="cannot be cached.*read-only.*NUMBA_CACHE_DIR"):
        assert _backend.kernels("auto").name == "numpy"
    # Asked for by name or by UTRACK_BACKEND, numba is used cold (compiling in place).
    monkeypatch.setenv(_backend.ENV_VAR, "numpy")
    assert _backend.kernels("auto").name == "numpy"
    if HAS_NUMBA:
        monkeypatch.setattr(_backend._warm, "start", lambda: pytest.fail("no warm-up"))
        assert _backend.kernels("numba").name == "numba"
        monkeypatch.setenv(_backend.ENV_VAR, "numba")
        assert _backend.kernels("auto").name == "numba"


def test_auto_without_numba_needs_no_warm_up(monkeypatch):
    monkeypatch.delenv(_backend.ENV_VAR, raising=False)
    monkeypatch.setattr(_backend, "_numba_installed", lambda: False)
    monkeypatch.setattr(_backend._warm, "start", lambda: pytest.fail("no warm-up"))
    assert _backend.kernels("auto").name == "numpy"


def test_warm_start_takes_a_lock_and_starts_one_process(monkeypatch, tmp_path):
    from utrack_core.trackers import _warm

    started = []
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(_warm, "_started", False)
    monkeypatch.setattr(_warm, "_spawn_detached", lambda cmd, env: started.append((cmd, env)))
    assert not _warm.is_warm()
    assert _warm.stamp_path().parent == tmp_path / "cache"
    assert _warm.start() == "started"
    cmd, env = started[0]
    assert cmd[1:4] == ["-m", "utrack_core.warmup", "--background"]
    assert env["PYTHONPATH"].split(os.pathsep)[0] == str(Path(_warm.__file__).parents[2])
    assert _warm.lock_path().exists()
    assert _warm.start() == "once" and len(started) == 1
    monkeypatch.setattr(_warm, "_started", False)
    assert _warm.start() == "running"  # another process holds the lock
    monkeypatch.setattr(_warm, "_started", False)
    old = _warm.time.time() - _warm.LOCK_STALE_S - 1
    os.utime(_warm.lock_path(), (old, old))
    assert _warm.start() == "started"  # a stale lock is taken over
    _warm.stamp_path().write_text("done")
    monkeypatch.setattr(_warm, "_started", False)
    assert _warm.is_warm() and _warm.start() == "done"


def test_warm_start_reports_an_unwritable_cache(monkeypatch, tmp_path):
    from utrack_core.trackers import _warm

    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(blocker / "sub"))  # a file in the way
    monkeypatch.setattr(_warm, "_started", False)
    assert _warm.start().startswith("unwritable")


@pytest.mark.skipif(not HAS_NUMBA, reason="numba (optional accelerator) is not installed")
def test_cold_cache_runs_numpy_then_the_background_warm_up_switches_new_processes(tmp_path):
    """End to end, in fresh processes with an empty NUMBA_CACHE_DIR (compiles: ~15-60 s)."""
    import subprocess
    import sys
    import time

    code = (
        "import numpy as np; from utrack_core import Detections; "
        "from utrack_core.presets import uncertaintytrack; from utrack_core.trackers import "
        "ByteTrack; t = ByteTrack(uncertaintytrack('bytetrack')); "
        "d = Detections(boxes=[[0., 0., 10., 20.]], scores=[0.9], covariances=np.eye(4)[None]); "
        "[t.update(d) for _ in range(30)]; print(t._k.name)"
    )
    env = {k: v for k, v in os.environ.items() if k != _backend.ENV_VAR}
    env["NUMBA_CACHE_DIR"] = str(tmp_path)

    def run() -> str:
        return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                              text=True, check=True, timeout=120).stdout.strip()

    assert run() == "numpy"
    locks = list(tmp_path.glob("utrack-numba-warm-*.lock"))
    assert len(locks) == 1  # the warm-up runs, detached from the process that started it
    deadline = time.monotonic() + 600
    while locks[0].exists() and time.monotonic() < deadline:
        time.sleep(1.0)
    assert list(tmp_path.glob("utrack-numba-warm-*.ok")), "the warm-up did not finish"
    assert list(tmp_path.rglob("*.nbi"))  # numba's cache index files
    assert run() == "numba"
