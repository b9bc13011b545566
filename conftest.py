"""Collection rules for the whole repository (tests and the doctests under src/)."""

from __future__ import annotations

import importlib.util

# backend="auto" (every default config) is NumPy unless UTRACK_BACKEND names numba, the
# same in every run; tests/trackers runs its tests on both back-ends by setting it
# (fixture kernel_backend).

# The numba kernels import numba at module level; without the optional package they are
# not importable, so their doctest collection is skipped (the NumPy backend is then the
# only one, and tests/trackers/test_jit_*.py skip with the reason).
collect_ignore_glob: list[str] = []
if importlib.util.find_spec("numba") is None:
    collect_ignore_glob.append("src/utrack_core/trackers/_numba/*.py")
