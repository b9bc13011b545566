"""Every tracker test runs on both kernel backends (numba only when installed).

A module that sets ``SINGLE_BACKEND = True`` (it picks backends itself) runs once.
"""

from __future__ import annotations

import importlib.util

import pytest

from utrack_core.trackers._backend import ENV_VAR


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "kernel_backend" in metafunc.fixturenames:
        single = getattr(metafunc.module, "SINGLE_BACKEND", False)
        names = ["numpy"] if single else ["numpy", "numba"]
        metafunc.parametrize("kernel_backend", names, indirect=True)


@pytest.fixture(autouse=True)
def kernel_backend(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Select the backend that ``backend="auto"`` (every default config) resolves to."""
    name: str = getattr(request, "param", "numpy")
    if name == "numba" and importlib.util.find_spec("numba") is None:
        pytest.skip("numba (optional accelerator) is not installed")
    monkeypatch.setenv(ENV_VAR, name)
    return name
