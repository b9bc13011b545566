"""The numba and NumPy kernel backends run the same trackers to the same results.

Every numba kernel is tested against its NumPy twin in tests/trackers/test_jit_*.py; here
whole trackers run both backends side by side on a real sequence (MOT17-09 detections
with synthetic correlated covariances) in every configuration we ship.
"""

from __future__ import annotations

import dataclasses
import importlib.util

import numpy as np
import pytest

from utrack_core.config import ByteTrackConfig, OCSORTConfig, UncertaintyConfig
from utrack_core.errors import UtrackError
from utrack_core.presets import uncertaintytrack
from utrack_core.trackers import OCSORT, ByteTrack, _backend
from utrack_core.tracks import Tracks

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
    out["bytetrack-birth-gate-1.5"] = ByteTrackConfig(uncertainty=UncertaintyConfig(
        measurement_noise="jacobian", birth_max_uncertainty=1.5))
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
        assert type(ta) is type(tb) is Tracks  # the same output type on both backends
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
    assert _backend.resolve_backend("auto") == "numpy"  # whether or not numba is installed
    with pytest.raises(UtrackError, match="backend must be"):
        _backend.resolve_backend("cuda")
    monkeypatch.setenv(_backend.ENV_VAR, "numpy")
    assert _backend.resolve_backend("auto") == "numpy"
    assert _backend.resolve_backend("numpy") == "numpy"
    monkeypatch.setenv(_backend.ENV_VAR, "Numba ")
    if HAS_NUMBA:
        assert _backend.resolve_backend("auto") == "numba"
    assert _backend.resolve_backend("numpy") == "numpy"  # a named backend wins
    monkeypatch.setenv(_backend.ENV_VAR, "fortran")
    with pytest.raises(
        UtrackError, match="UTRACK_BACKEND must be 'numpy' or 'numba', got 'fortran'; unset it"
    ):
        _backend.resolve_backend("auto")
    # numba missing: "auto" is NumPy anyway, a named "numba" says how to install it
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
            assert callable(getattr(k, f)), f


def test_uncertainty_config_is_untouched_by_the_backend():
    ut = uncertaintytrack("bytetrack")
    assert dataclasses.replace(ut, backend="numpy").uncertainty == ut.uncertainty
    plain = dataclasses.replace(ByteTrackConfig(), backend="numpy")
    assert plain.uncertainty == UncertaintyConfig()


def test_numba_setup_failure_raises_a_one_line_error(monkeypatch):
    def broken(name):
        if name == "numba":
            raise RuntimeError("cannot load libllvmlite")
        return real(name)

    real = _backend._kernels_of
    monkeypatch.delenv(_backend.ENV_VAR, raising=False)
    monkeypatch.setattr(_backend, "_numba_available", lambda: True)
    monkeypatch.setattr(_backend, "_kernels_of", broken)
    assert _backend.kernels("auto").name == "numpy"  # the default never touches numba
    with pytest.raises(UtrackError, match=r"backend='numba': the numba kernels could not be "
                       r"set up \(RuntimeError: cannot load libllvmlite\); backend='numpy'"):
        _backend.kernels("numba")
    monkeypatch.setenv(_backend.ENV_VAR, "numba")  # asked for explicitly: no silent fallback
    with pytest.raises(UtrackError, match="cannot load libllvmlite"):
        _backend.kernels("auto")


def test_default_configs_get_the_numpy_kernels(monkeypatch):
    monkeypatch.delenv(_backend.ENV_VAR, raising=False)
    for tracker in (ByteTrack(), OCSORT(), ByteTrack(uncertaintytrack("bytetrack")),
                    OCSORT(uncertaintytrack("ocsort"))):
        assert tracker.config.backend == "auto"
        assert tracker._k.name == "numpy"
