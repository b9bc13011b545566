"""The numba kernels of ``backend="numba"`` (optional accelerator, ``utrack-core[fast]``).

Imported only when a tracker names the numba back-end (:mod:`.._backend`): every module
here imports :mod:`numba`. Each public function is the twin of a NumPy primitive of the
trackers package and is tested against it (``tests/trackers/test_jit_*.py``).
"""
