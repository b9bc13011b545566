"""Atomic writes: the target is the old file or the complete new one, never a partial one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from utrack_core import Detections
from utrack_core.io import (
    Annotations,
    atomic_write,
    write_bdd100k,
    write_detections,
    write_mot_results,
)
from utrack_core.io.atomic import temporary_name

OLD = "previous content\n"


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.endswith(".tmp"))


def test_writes_and_replaces(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    with atomic_write(target) as f:
        f.write("a\n")
    assert target.read_text() == "a\n"
    with atomic_write(target, "wb") as fb:
        fb.write(b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"
    assert _leftovers(tmp_path) == []


def test_nothing_is_visible_before_the_block_ends(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    with atomic_write(target) as f:
        f.write("x" * 100_000)
        f.flush()
        assert not target.exists()
        (tmp,) = _leftovers(tmp_path)
        assert tmp.startswith(".out.txt.")
    assert target.stat().st_size == 100_000


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_exception_keeps_previous_file_and_removes_temporary(
    tmp_path: Path, error: type[BaseException]
) -> None:
    target = tmp_path / "out.txt"
    target.write_text(OLD)

    def write_then_fail() -> None:
        with atomic_write(target) as f:
            f.write("new half")
            raise error("boom")

    with pytest.raises(error):
        write_then_fail()
    assert target.read_text() == OLD
    assert _leftovers(tmp_path) == []


@pytest.mark.skipif(os.name == "nt", reason="POSIX permission bits")
def test_keeps_permission_bits_of_replaced_file(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text(OLD)
    target.chmod(0o640)
    with atomic_write(target) as f:
        f.write("new")
    assert target.stat().st_mode & 0o777 == 0o640


@pytest.mark.skipif(os.name == "nt", reason="POSIX umask")
def test_new_file_gets_umask_permissions(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        with atomic_write(tmp_path / "out.txt") as f:
            f.write("x")
    finally:
        os.umask(old)
    assert (tmp_path / "out.txt").stat().st_mode & 0o777 == 0o640


def test_argument_errors_create_nothing(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="mode must be 'w' or 'wb', got 'a'"):
        atomic_write(tmp_path / "x", "a")  # type: ignore[call-overload]
    with pytest.raises(ValueError, match="newline must be one of"):
        atomic_write(tmp_path / "x", newline="x")
    with pytest.raises(LookupError):
        atomic_write(tmp_path / "x", encoding="no-such-codec")
    assert list(tmp_path.iterdir()) == []


def test_missing_directory_is_an_oserror(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        with atomic_write(tmp_path / "missing" / "out.txt") as f:
            f.write("x")


def test_target_is_a_directory(tmp_path: Path) -> None:
    (tmp_path / "d").mkdir()
    with pytest.raises(OSError):
        with atomic_write(tmp_path / "d") as f:
            f.write("x")
    assert (tmp_path / "d").is_dir()
    assert _leftovers(tmp_path) == []


def test_temporary_name_is_hidden_and_in_same_directory(tmp_path: Path) -> None:
    a, b = temporary_name(tmp_path / "r.txt"), temporary_name(tmp_path / "r.txt")
    assert a != b
    assert Path(a).parent == tmp_path
    assert Path(a).name.startswith(".r.txt.")


# --------------------------------------------------------------------------- every writer


def _dets() -> Detections:
    return Detections(boxes=[[0.0, 0.0, 1.0, 1.0]], scores=[0.5])


def _gt() -> Annotations:
    return Annotations(ids=[1], boxes=[[0.0, 0.0, 1.0, 1.0]], labels=[4])


def _raising(item: object, n: int = 3) -> Iterator[object]:
    for frame in range(1, n + 1):
        yield frame, item
    raise RuntimeError("detector crashed")


@pytest.mark.parametrize(
    "write",
    [
        lambda p: write_detections(p, _raising(_dets())),  # type: ignore[arg-type]
        lambda p: write_mot_results(p, _raising(_gt())),  # type: ignore[arg-type]
        lambda p: write_bdd100k(p, {"v": _raising(_gt())}),  # type: ignore[dict-item]
    ],
    ids=["detections", "mot_results", "bdd100k"],
)
def test_generator_raising_mid_write_leaves_no_partial_file(tmp_path: Path, write: object) -> None:
    target = tmp_path / "out"
    with pytest.raises(RuntimeError, match="detector crashed"):
        write(target)  # type: ignore[operator]
    assert not target.exists()
    target.write_text(OLD)
    with pytest.raises(RuntimeError, match="detector crashed"):
        write(target)  # type: ignore[operator]
    assert target.read_text() == OLD
    assert _leftovers(tmp_path) == []


_KILLED_WRITER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from utrack_core import Detections
    from utrack_core.io import DetectionWriter

    dets = Detections(boxes=np.tile([[0.0, 0.0, 1.0, 1.0]], (100, 1)), scores=np.full(100, 0.5))
    with DetectionWriter(sys.argv[1]) as writer:
        for frame in range(1, 200):   # ~400 kB, well past the write buffer
            writer.write(frame, dets)
        print("ready", flush=True)
        time.sleep(60)
    """
)


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_sigkill_mid_write_leaves_previous_file(tmp_path: Path) -> None:
    target = tmp_path / "dets.txt"
    target.write_text(OLD)
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILLED_WRITER, str(target)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "ready"
        (tmp,) = _leftovers(tmp_path)
        assert (tmp_path / tmp).stat().st_size > 100_000  # the data was being written
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
    assert target.read_text() == OLD  # untouched; only a stale hidden .tmp remains
    assert _leftovers(tmp_path) == [tmp]


def test_results_rows_written_atomically(tmp_path: Path) -> None:
    target = tmp_path / "res.txt"
    target.write_text(OLD)
    with pytest.raises(ValueError, match="frame must be an integer >= 1"):
        write_mot_results(target, np.array([[0, 1, 0, 0, 1, 1, 0.5]]))
    assert target.read_text() == OLD
