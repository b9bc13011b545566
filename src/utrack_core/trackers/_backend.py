"""Which implementation of the per-frame numeric kernels a tracker uses.

``"numpy"``: array expressions (the batched steps of :mod:`utrack_core.kalman`,
:mod:`._np_track`, :mod:`._np_geom`); always available; the reference. ``"numba"``: the
same computations as compiled loops (:mod:`._numba`), one call per kernel instead of tens of
small NumPy calls; needs the optional ``numba`` (``utrack-core[fast]``). Kernels compile in
the calling process, in the foreground, on their first call (about 30 s for all of them,
docs/speed.md) and are cached for the next process in ``NUMBA_CACHE_DIR`` when set, else in
the user cache directory (``~/.cache/utrack_core/numba`` on Linux), never in the package.

``"auto"`` (the configs' default) is ``"numpy"`` unless ``UTRACK_BACKEND`` names one: never
numba merely because it is installed or cached, so the default is the same on every run and
installation. Constructing or running a tracker starts no process and writes no file (but
numba's cache, above). Both sets return the same output type and the same results to
rounding (each numba kernel is tested against its NumPy twin); the rounds, the relaxation
stage and the life cycle are the same Python code for both.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

from .. import kalman
from .._typing import BoolArray, FloatArray, IntArray
from ..config import UncertaintyConfig
from ..detections import Detections
from ..errors import UtrackError
from . import _np_geom, _np_track

__all__ = ["ENV_VAR", "Backend", "Kernels", "kernels", "resolve_backend"]

Backend = Literal["auto", "numpy", "numba"]
#: Environment variable that decides ``backend="auto"`` when set.
ENV_VAR = "UTRACK_BACKEND"
_NAMES = ("auto", "numpy", "numba")


@dataclass(frozen=True, slots=True)
class Kernels:
    """One implementation of every kernel (see the NumPy twins for each contract)."""

    name: str
    # Kalman filter (utrack_core.kalman's batched steps)
    predict_xyah: Callable[
        [FloatArray, FloatArray, float, float, float, float, int, BoolArray | None], None
    ]
    predict_sort: Callable[[FloatArray, FloatArray, FloatArray, int], None]
    update_h: Callable[
        [FloatArray, FloatArray, FloatArray, FloatArray], tuple[FloatArray, FloatArray]
    ]
    update_rows: Callable[[FloatArray, FloatArray, IntArray, FloatArray, FloatArray], None]
    # ByteTrack's update from detections with covariances: z, R, update_rows and the
    # observed covariances in one call
    update_xyah_dets: Callable[
        [FloatArray, FloatArray, IntArray, FloatArray, FloatArray, IntArray, Any, float,
         FloatArray],
        None,
    ]
    replay_sort: Callable[
        [FloatArray, FloatArray, FloatArray, FloatArray, IntArray, IntArray, FloatArray,
         FloatArray],
        None,
    ]
    # geometry (boxes, _np_geom)
    iou_dense: Callable[[FloatArray, FloatArray, float], FloatArray]
    giou_dense: Callable[[FloatArray, FloatArray], FloatArray]
    ellipse_masks: Callable[
        [Detections, UncertaintyConfig], tuple[BoolArray | None, BoolArray | None]
    ]
    relaxed: Callable[[FloatArray, FloatArray | None, float], FloatArray]
    det_noise: Callable[[FloatArray, FloatArray, Any, Any], FloatArray]
    rel_uncertainty: Callable[
        [FloatArray, FloatArray, BoolArray, BoolArray], tuple[FloatArray, FloatArray]
    ]
    # box and state conversions of the trackers (_np_track)
    xyah_cov_to_xyxy: Callable[[FloatArray, FloatArray, IntArray], FloatArray]
    sort_cov_to_xyxy: Callable[[FloatArray, FloatArray, IntArray], FloatArray]
    previous_obs: Callable[
        [FloatArray, FloatArray, IntArray, IntArray, IntArray | None, int], FloatArray
    ]
    first_round_cost: Callable[
        [FloatArray, IntArray, BoolArray, FloatArray, FloatArray, FloatArray, FloatArray, float],
        tuple[FloatArray, FloatArray],
    ]


@functools.cache
def _numba_available() -> bool:
    """Whether numba imports (a numba too old for this NumPy raises ImportError there)."""
    try:
        import numba  # noqa: F401
    except Exception:  # any failure to import means "not available"
        return False
    return True


def resolve_backend(backend: str) -> str:
    """Resolve ``"auto"``; check that a named backend is known and installed.

    ``"auto"`` is ``UTRACK_BACKEND`` when set, else ``"numpy"`` (never decided by what is
    installed or cached).

    Raises
    ------
    UtrackError
        For an unknown name, in `backend` or in ``UTRACK_BACKEND``.
    ImportError
        For ``"numba"`` when numba is not installed.
    """
    if backend not in _NAMES:
        raise UtrackError(f"backend must be 'auto', 'numpy' or 'numba', got {backend!r}")
    if backend == "auto":
        env = os.environ.get(ENV_VAR, "").strip().lower()
        if env and env not in ("numpy", "numba"):
            raise UtrackError(
                f"{ENV_VAR} must be 'numpy' or 'numba', got {env!r}; unset it for the default "
                "(numpy)"
            )
        backend = env or "numpy"
    if backend == "numba" and not _numba_available():
        raise ImportError(
            "backend='numba' needs the optional package 'numba' "
            "(pip install numba, or utrack-core[fast]); backend='numpy' works without it"
        )
    return backend


def kernels(backend: str, *, block_cov: bool = False) -> Kernels:
    """Return the kernels of `backend` (``"auto"``, ``"numpy"`` or ``"numba"``).

    ``block_cov=True``: the caller's 8x8 ``[cx, cy, a, h]`` covariances keep their (position,
    velocity) block structure and its measurement noises are diagonal (ByteTrack with fixed,
    NSA or scaled noise); the NumPy set then uses :func:`utrack_core.kalman.predict_xyah_blocks`
    and :func:`~utrack_core.kalman.update_rows_blocks` (same bits; numba's loops gain nothing).

    Raises
    ------
    UtrackError
        For ``"numba"`` (named, or chosen by ``UTRACK_BACKEND``) when numba is installed
        but its kernels cannot be set up (an import error inside numba, say).
    """
    k = _kernels(backend)
    if not block_cov or k.name != "numpy":
        return k
    return dataclasses.replace(
        k, predict_xyah=kalman.predict_xyah_blocks, update_rows=kalman.update_rows_blocks
    )


def _kernels(backend: str) -> Kernels:
    name = resolve_backend(backend)
    if name != "numba":
        return _kernels_of(name)
    try:
        return _kernels_of("numba")
    except (RuntimeError, OSError) as exc:
        raise UtrackError(
            f"backend='numba': the numba kernels could not be set up ({type(exc).__name__}: "
            f"{exc}); backend='numpy' gives the same results"
        ) from exc


@functools.cache
def _kernels_of(name: str) -> Kernels:
    return _numba_kernels() if name == "numba" else _numpy_kernels()


def _numpy_kernels() -> Kernels:
    return _kernel_set("numpy", kalman, _np_track, _np_geom)


def _numba_kernels() -> Kernels:
    from ._numba import _jit_geom, _jit_kf, _jit_track

    return _kernel_set("numba", _jit_kf, _jit_track, _jit_geom)


def _kernel_set(name: str, *modules: Any) -> Kernels:
    """Build the set `name`: each field from the one of `modules` that exports (``__all__``) it."""
    funcs = {}
    for f in dataclasses.fields(Kernels)[1:]:
        (home,) = (m for m in modules if f.name in m.__all__)  # one home per kernel
        funcs[f.name] = getattr(home, f.name)
    return Kernels(name=name, **funcs)
