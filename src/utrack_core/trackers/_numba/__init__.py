"""The numba kernels of ``backend="numba"`` (optional accelerator, ``utrack-core[fast]``).

Imported only when a tracker names the numba back-end (:mod:`.._backend`): every module
here imports :mod:`numba`. Each public function is the twin of a NumPy primitive, computed
in one compiled loop instead of tens of small NumPy calls (at ~50 objects per frame their
per-call overhead dominates), and tested against it (``tests/trackers/test_jit_*.py``).
Inputs are trusted, as in the twins: float64, int64 and bool arrays of the documented
shapes; any strides (each memory layout compiles its own specialisation on first use). No
floating-point warnings are raised (``error_model="numpy"``); compiled code is cached by
:mod:`._jit_cache`, never in the package directory.
"""
