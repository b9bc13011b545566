"""How the numba kernels compile, and where their compiled code is cached.

Every ``_jit_*`` module compiles its kernels with :func:`jit`: numba's ``njit`` with
``nogil=True`` and ``error_model="numpy"`` (no floating-point exceptions), compiled in the
calling process on a kernel's first call, and cached on disk so that the next process
loads instead of compiling. The cache goes to :func:`cache_dir`: numba's own
``NUMBA_CACHE_DIR`` when the user set one, else a user cache directory
(``~/.cache/utrack_core/numba`` on Linux). Never the package directory, which is where
numba's ``cache=True`` would write first (``__pycache__`` beside the source, when
writable): a library must not write into its installation. Where the directory cannot be
created or written, the kernels compile in each process without a cache, silently (a
``logging`` debug record): a warning there would break the caller's
``filterwarnings=error``. The module imports numba: import it only when numba is installed.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
from numba.core import caching
from numba.misc.appdirs import AppDirs

__all__ = ["cache_dir", "jit"]

_log = logging.getLogger(__name__)
_F = TypeVar("_F", bound=Callable[..., Any])


def cache_dir() -> str:
    """Return the directory the kernels' compiled code is cached in.

    Returns
    -------
    str
        numba's ``NUMBA_CACHE_DIR`` (``numba.config.CACHE_DIR``) when set, else the user
        cache directory of ``utrack_core`` (``$XDG_CACHE_HOME`` or ``~/.cache``, then
        ``utrack_core/numba`` on Linux; the platform's equivalent elsewhere).
    """
    configured = str(getattr(numba.config, "CACHE_DIR", "") or "")
    if configured:
        return configured
    dirs = AppDirs(appname="utrack_core", appauthor=False)  # type: ignore[no-untyped-call]
    return os.path.join(dirs.user_cache_dir, "numba")


class _Locator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba's cache locator for :func:`cache_dir` (laid out as ``NUMBA_CACHE_DIR`` is).

    Its ``from_function`` (the mixin's) returns None when the directory cannot be made
    or written, and numba then has no locator: it is the only one tried, so that numba
    never falls back to the package's ``__pycache__``.
    """

    def __init__(self, py_func: Any, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        subpath = self.get_suitable_cache_subpath(py_file)  # type: ignore[no-untyped-call]
        self._cache_path = os.path.join(cache_dir(), subpath)

    def get_cache_path(self) -> str:
        return self._cache_path


class _Impl(caching.CompileResultCacheImpl):
    _locator_classes = [_Locator]  # noqa: RUF012 (numba's class attribute)


class _KernelCache(caching.FunctionCache):
    _impl_class = _Impl


def jit(func: _F) -> _F:
    """Compile `func` as a numba kernel, cached in :func:`cache_dir` when writable."""
    dispatcher: Any = numba.njit(nogil=True, error_model="numpy")(func)
    try:
        cache = _KernelCache(func)  # type: ignore[no-untyped-call]
    except RuntimeError as exc:  # numba's "no locator available": nowhere to write
        _log.debug("numba kernel %s compiles without a cache: %s", func.__qualname__, exc)
    else:
        dispatcher._cache = cache  # what numba's enable_caching() sets, with our locator
    return cast(_F, dispatcher)
