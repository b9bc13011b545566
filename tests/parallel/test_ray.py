"""The Ray back-end on a Ray instance started here (``ray.init(num_cpus=2)``).

One instance for the whole module (starting Ray costs seconds); the two-node cluster is
in test_ray_cluster.py. The command lines run in-process: ``--ray local`` finds Ray
initialised and uses it as it is.
"""

from __future__ import annotations

import operator
import os
import signal
import threading
import time
import uuid
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the Ray back-end needs: pip install 'utrack-core[ray]'")

from utrack_core.cli import main as utrack  # noqa: E402
from utrack_core.parallel import ParallelConfig, Task, run_tasks  # noqa: E402

from ..cli.test_track_workers import _folder, _same_files  # noqa: E402
from ..conftest import shared_path, write_video  # noqa: E402

RAY = ParallelConfig(ray_address="local", workers=2)


@pytest.fixture(scope="module", autouse=True)
def ray_instance():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_tasks_order_failures_and_a_killed_worker():
    tasks = [Task("a", (divmod, 7, 2)), Task("zero", (divmod, 1, 0)), Task("dies", (os.abort,))]
    tasks += [Task(f"later{i}", (divmod, 9, i + 1)) for i in range(3)]
    results = run_tasks(operator.call, tasks, config=RAY)
    assert [r.name for r in results] == [t.name for t in tasks]
    by_name = {r.name: r for r in results}
    assert by_name["zero"].error_type == "ZeroDivisionError"
    assert by_name["dies"].error_type == "WorkerDied"  # a Ray task dies alone
    assert [by_name[n].value for n in ("a", "later0", "later1", "later2")] == [
        (3, 1), (9, 0), (4, 1), (3, 0),
    ]  # fmt: skip


def test_setup_runs_once_per_actor_and_a_dead_actor_is_replaced():
    results = run_tasks(str, [Task(str(i)) for i in range(6)], config=RAY, setup=uuid.uuid4)
    assert all(r.ok for r in results)
    assert 1 <= len({r.value for r in results}) <= 2
    tasks = [Task("dies", (os.abort,))] + [Task(f"t{i}", (divmod, 5, 1)) for i in range(3)]
    results = run_tasks(
        lambda _state, f, *a: f(*a), tasks, config=ParallelConfig(ray_address="local", workers=1),
        setup=uuid.uuid4,
    )  # fmt: skip
    assert [r.error_type for r in results] == ["WorkerDied", None, None, None]


def _track(dets: Path, out: Path, *extra: str) -> int:
    args = ["track", "--tracker", "ut-bytetrack", "--detections", str(dets), "--output",
            str(out), "--quiet", *extra]  # fmt: skip
    return utrack(args)


def test_track_serial_workers_and_ray_write_the_same_bytes(tmp_path):
    dets = _folder(tmp_path, 4, 50)
    assert _track(dets, tmp_path / "s") == 0
    assert _track(dets, tmp_path / "w", "--workers", "2") == 0
    assert _track(dets, tmp_path / "r", "--ray", "local") == 0
    _same_files(tmp_path / "s", tmp_path / "w")
    _same_files(tmp_path / "s", tmp_path / "r")


def test_track_mot17_files_on_ray_equal_serial(tmp_path):
    src = shared_path("data", "MOT17", "detections", "yolox_x_ablation")
    dets = tmp_path / "dets"
    dets.mkdir()
    for name in ("MOT17-05-SDP.txt", "MOT17-09-SDP.txt"):
        (dets / name).write_bytes((src / name).read_bytes())
    assert _track(dets, tmp_path / "s") == 0
    assert _track(dets, tmp_path / "r", "--ray", "local") == 0
    _same_files(tmp_path / "s", tmp_path / "r")


def _kill_a_running_task(out: Path, stop: threading.Event, killed: list[int]) -> None:
    """SIGKILL one Ray worker while it runs a task (its title is ``ray::_call``)."""
    while not stop.is_set() and not killed:
        if out.is_dir() and any(out.glob("seq*.txt")):
            for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
                try:
                    if cmdline.read_bytes().startswith(b"ray::_call"):
                        os.kill(int(cmdline.parent.name), signal.SIGKILL)
                        killed.append(int(cmdline.parent.name))
                        return
                except OSError:
                    continue
        time.sleep(0.01)


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="finds workers in /proc")
def test_a_killed_ray_worker_then_a_rerun_gives_the_serial_files(tmp_path, capsys):
    dets = _folder(tmp_path, 6, 500)
    assert _track(dets, tmp_path / "s") == 0
    out = tmp_path / "r"
    stop, killed = threading.Event(), []
    killer = threading.Thread(target=_kill_a_running_task, args=(out, stop, killed))
    killer.start()
    try:
        status = _track(dets, out, "--ray", "local")
    finally:
        stop.set()
        killer.join()
    assert killed, "no running task to kill: the run ended too early"
    assert status == 1
    err = capsys.readouterr().err
    assert "worker process died" in err and "sequence(s) failed" in err
    # (the killed task's file may exist: a kill after its atomic write, before it returned)
    assert _track(dets, out, "--ray", "local") == 0  # resumes: only the missing ones
    _same_files(tmp_path / "s", out)


def test_detect_folder_on_ray_equals_single_runs(tmp_path, capsys):
    pytest.importorskip("torch", reason="probyolox needs torch")
    cv2 = pytest.importorskip("cv2", reason="reading videos needs opencv-python-headless")
    from probyolox.cli import main as probyolox

    capture = cv2.VideoCapture(str(shared_path("data", "opencv-samples", "vtest.avi")))
    frames = [capture.read()[1] for _ in range(3)]
    capture.release()
    videos = tmp_path / "videos"
    videos.mkdir()
    write_video(videos / "a.avi", frames[:2])
    write_video(videos / "b.avi", frames[2:])
    common = ["--checkpoint", "pets09-person", "--input-size", "320", "--no-progress"]
    for name in ("a", "b"):
        args = ["detect", *common, "--source", str(videos / f"{name}.avi"),
                "--output", str(tmp_path / "single" / f"{name}.txt")]  # fmt: skip
        assert probyolox(args) == 0
    args = ["detect", *common, "--source", str(videos), "--output", str(tmp_path / "r"),
            "--ray", "local"]  # fmt: skip
    assert probyolox(args) == 0
    assert "2 of 2 source(s) detected" in capsys.readouterr().out
    _same_files(tmp_path / "single", tmp_path / "r")
