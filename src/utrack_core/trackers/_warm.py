"""Whether numba's compiled kernels are cached, and filling the cache in the background.

Compiling the numba kernels takes 10-15 s, once per installation (numba caches them on
disk). So that no process pauses for it, ``backend="auto"`` only takes numba once a
complete warm-up has run (:func:`is_warm`: a stamp file beside numba's cache). Until
then a tracker gets the NumPy kernels, and the first such tracker of a process starts
the warm-up (:func:`start`) as a separate, low-priority process
(``python -m utrack_core.warmup``): it compiles every kernel into numba's cache by running
the trackers on a small synthetic stream, then writes the stamp. Trackers built after
that, in any process, use numba. A separate process rather than a thread: compiling
holds the GIL most of the time and would slow the tracking thread, and it survives the
end of a short-lived parent.

The stamp's name encodes what numba's cache depends on (Python, NumPy and numba versions,
the machine, the size and modification time of each ``_jit_*.py``), so an upgrade or an
edited kernel module makes the cache cold again. It lives where numba puts its cache:
``NUMBA_CACHE_DIR`` when set, else ``__pycache__`` beside this module when writable,
else the user cache directory. This module imports neither numba nor the trackers.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["LOCK_STALE_S", "is_warm", "lock_path", "stamp_path", "start"]

_HERE = Path(__file__).resolve().parent
_JIT_MODULES = ("_jit_assign", "_jit_geom", "_jit_kf", "_jit_track")
#: A warm-up lock older than this (seconds) is taken to be left by a killed warm-up.
LOCK_STALE_S = 900.0
_started = False


@functools.cache
def _key() -> str:
    """Hash of everything numba's cache of these kernels depends on (once per process)."""
    try:
        numba_version = importlib.metadata.version("numba")
    except importlib.metadata.PackageNotFoundError:
        numba_version = "none"
    parts = [sys.version, np.__version__, numba_version, platform.machine()]
    for name in _JIT_MODULES:
        st = (_HERE / f"{name}.py").stat()
        parts.append(f"{name}:{st.st_size}:{st.st_mtime_ns}")
    return hashlib.sha256("|".join(parts).encode()).hexdigest()[:20]


def _cache_dir() -> Path:
    """Where numba caches these kernels (and where the stamp goes)."""
    env = os.environ.get("NUMBA_CACHE_DIR", "").strip()
    if env:
        return Path(env)
    in_tree = _HERE / "__pycache__"
    if os.access(in_tree if in_tree.exists() else _HERE, os.W_OK):
        return in_tree
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    return (Path(xdg) if xdg else Path.home() / ".cache") / "utrack"


@functools.cache
def _paths(cache_dir: str, key: str) -> tuple[Path, Path]:
    base = Path(cache_dir) / f"utrack-numba-warm-{key}"
    return base.with_suffix(".ok"), base.with_suffix(".lock")


def stamp_path() -> Path:
    """Return the file whose presence says that a warm-up completed for this environment."""
    return _paths(str(_cache_dir()), _key())[0]


def lock_path() -> Path:
    """Return the file a running warm-up holds (its pid and start time)."""
    return _paths(str(_cache_dir()), _key())[1]


def is_warm() -> bool:
    """Whether a warm-up completed for this environment (numba will load, not compile)."""
    return stamp_path().exists()


def _take_lock(lock: Path) -> bool:
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                age = time.time() - lock.stat().st_mtime
            except FileNotFoundError:
                continue  # just released: try again
            if age < LOCK_STALE_S:
                return False  # another warm-up is running
            lock.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{os.getpid()} {time.time():.0f}\n")
        return True
    return False


def start() -> str:
    """Start the background warm-up unless one runs or this process started one.

    Returns
    -------
    str
        ``"started"``, ``"running"`` (another process holds the lock), ``"done"``
        (already warm), ``"once"`` (this process started one before) or
        ``"unwritable: <reason>"`` when no lock or process could be made there.
    """
    global _started
    if _started:
        return "once"
    _started = True
    if is_warm():
        return "done"
    lock = lock_path()
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        if not _take_lock(lock):
            return "running"
    except OSError as exc:
        return f"unwritable: {exc}"
    env = dict(os.environ)
    # The child imports this very package, wherever it was imported from.
    root = str(_HERE.parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
    cmd = [sys.executable, "-m", "utrack_core.warmup", "--background",
           "--stamp", str(stamp_path()), "--lock", str(lock)]
    try:
        _spawn_detached(cmd, env)
    except (OSError, subprocess.SubprocessError) as exc:
        lock.unlink(missing_ok=True)
        return f"unwritable: {exc}"
    return "started"


_children: list[subprocess.Popen[bytes]] = []


def _spawn_detached(cmd: list[str], env: dict[str, str]) -> None:
    """Start `cmd` detached from this process (it may outlive it; no zombie is left).

    On POSIX a shell starts it in the background and exits at once, and is waited for
    here, so the warm-up becomes a child of init: no ``Popen`` object is left running
    (whose garbage collection warns) and nothing needs reaping. Elsewhere the ``Popen``
    is kept for the life of the process.
    """
    devnull = subprocess.DEVNULL
    if os.name == "posix":
        shell = subprocess.Popen(
            ["/bin/sh", "-c", '"$@" </dev/null >/dev/null 2>&1 &', "sh", *cmd],
            env=env, stdin=devnull, stdout=devnull, stderr=devnull, close_fds=True,
            start_new_session=True,
        )
        shell.wait(timeout=30)
        return
    flags = getattr(subprocess, "DETACHED_PROCESS", 0) | getattr(
        subprocess, "CREATE_NEW_PROCESS_GROUP", 0)
    _children.append(subprocess.Popen(cmd, env=env, stdin=devnull, stdout=devnull,
                                      stderr=devnull, close_fds=True, creationflags=flags))
