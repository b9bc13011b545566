"""Collection rules for the whole repository (tests and the doctests under src/)."""

from __future__ import annotations

import importlib.util
import os

# backend="auto" picks numba only once its compilation cache is warm (trackers/_warm.py),
# which differs between runs, and starts a background warm-up while it is cold. Tests and
# doctests pick their kernels explicitly instead: NumPy unless UTRACK_BACKEND says
# otherwise (tests/trackers runs both back-ends, fixture kernel_backend).
os.environ.setdefault("UTRACK_BACKEND", "numpy")

# The numba kernels import numba at module level; without the optional package they are
# not importable, so their doctest collection is skipped (the NumPy backend is then the
# only one, and tests/trackers/test_jit_*.py skip with the reason).
collect_ignore_glob: list[str] = []
if importlib.util.find_spec("numba") is None:
    collect_ignore_glob.append("src/utrack_core/trackers/_jit_*.py")
