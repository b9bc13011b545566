"""utrack_core.parallel: the serial and local-process back-ends (Ray: tests/parallel/).

Task functions are builtins (divmod, operator.call, os.abort, uuid.uuid4), so spawned
workers unpickle them without importing this test module.
"""

from __future__ import annotations

import functools
import operator
import os
import uuid

import pytest

from utrack_core.parallel import ParallelConfig, Task, run_tasks

SERIAL = ParallelConfig()
TWO = ParallelConfig(workers=2)


@pytest.mark.parametrize("config", [SERIAL, TWO], ids=["serial", "processes"])
def test_results_in_task_order_with_failures_by_name(config):
    tasks = [Task(f"t{i}", (divmod, 10 + i, 3 - i)) for i in range(5)]  # t3: divide by 0
    seen: list[str] = []
    results = run_tasks(
        operator.call, tasks, config=config, on_result=lambda r: seen.append(r.name)
    )
    assert [r.name for r in results] == [f"t{i}" for i in range(5)]
    assert [r.value for r in results] == [(3, 1), (5, 1), (12, 0), None, (-14, 0)]
    bad = results[3]
    assert not bad.ok and bad.error_type == "ZeroDivisionError"
    assert "division" in str(bad.error)
    assert sorted(seen) == sorted(r.name for r in results)  # progress: once per task


def test_serial_equals_processes_and_kwargs_reach_the_function():
    tasks = [Task(str(n), (n,), {"base": 2}) for n in ("101", "111", "1")]
    assert [r.value for r in run_tasks(int, tasks)] == [5, 7, 1]
    serial = [(r.name, r.value) for r in run_tasks(int, tasks)]
    parallel = [(r.name, r.value) for r in run_tasks(int, tasks, config=TWO)]
    assert serial == parallel


@pytest.mark.parametrize(("config", "most"), [(SERIAL, 1), (TWO, 2)], ids=["serial", "processes"])
def test_setup_runs_once_per_worker(config, most):
    # every setup call returns a new UUID, so the distinct values count the setups
    results = run_tasks(str, [Task(str(i)) for i in range(6)], config=config, setup=uuid.uuid4)
    assert all(r.ok for r in results)
    assert 1 <= len({r.value for r in results}) <= most


def test_setup_failure_fails_each_task_with_its_message():
    setup = functools.partial(int, "not a number")
    results = run_tasks(str, [Task("a"), Task("b")], config=TWO, setup=setup)
    assert [r.error_type for r in results] == ["ValueError", "ValueError"]
    assert all("not a number" in str(r.error) for r in results)
    with pytest.raises(ValueError, match="not a number"):  # serial: raised as is
        run_tasks(str, [Task("a")], setup=setup)


def test_a_killed_worker_fails_its_task_not_the_run():
    # os.abort kills the worker process; later tasks run on a rebuilt pool
    tasks = [Task("ok1", (divmod, 7, 2)), Task("dies", (os.abort,))]
    tasks += [Task(f"later{i}", (divmod, 9, i + 1)) for i in range(4)]
    results = run_tasks(operator.call, tasks, config=TWO)
    by_name = {r.name: r for r in results}
    assert by_name["dies"].error_type == "WorkerDied"
    assert "worker process died" in str(by_name["dies"].error)
    lost = [r.name for r in results if not r.ok]
    # at most the two tasks in flight when the worker died are lost (the pool is rebuilt)
    assert len(lost) <= 2, lost
    assert all(by_name[n].error_type == "WorkerDied" for n in lost)
    expected = {"ok1": (3, 1), **{f"later{i}": divmod(9, i + 1) for i in range(4)}}
    for name, value in expected.items():
        assert by_name[name].value == (None if name in lost else value)


def test_a_pool_broken_between_tasks_requeues_the_task_it_refused(monkeypatch):
    # A worker may die after `wait` returned and before the next submit: the executor then
    # refuses the submit itself (BrokenProcessPool). That task never started, so it runs on
    # the next pool instead of failing the whole run. A stand-in executor that runs tasks
    # in this process makes the timing exact.
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool

    from utrack_core import parallel

    monkeypatch.setattr(parallel, "_PROCESS_STATE", None)  # restored after the test
    pools = []

    class Executor:
        def __init__(self, workers, mp_context=None, initializer=None, initargs=()):
            initializer(*initargs)
            self.submits = 0
            pools.append(self)

        def submit(self, fn, *args):
            self.submits += 1
            if len(pools) == 1 and self.submits == 3:
                raise BrokenProcessPool("A child process terminated abruptly")
            future = Future()
            future.set_result(fn(*args))
            return future

        def shutdown(self, wait=True, cancel_futures=False):
            pass

    monkeypatch.setattr(parallel, "ProcessPoolExecutor", Executor)
    tasks = [Task(f"t{i}", (divmod, 9, i + 1)) for i in range(5)]
    results = run_tasks(operator.call, tasks, config=TWO)
    assert [r.name for r in results] == [t.name for t in tasks]
    assert [r.value for r in results] == [divmod(9, i + 1) for i in range(5)]
    assert len(pools) == 2 and pools[1].submits == 3  # t2 (refused), t3 and t4


def test_duplicate_names_and_bad_configs_are_refused():
    with pytest.raises(ValueError, match=r"task names must be unique, repeated: \['a'\]"):
        run_tasks(divmod, [Task("a", (1, 1)), Task("a", (2, 1))])
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        ParallelConfig(workers=0)
    with pytest.raises(ValueError, match="needs a ray_address"):
        ParallelConfig(workers=None)
    with pytest.raises(ValueError, match="gpus_per_worker must be >= 0"):
        ParallelConfig(gpus_per_worker=-1)
    assert run_tasks(divmod, []) == []
    assert [c.backend for c in (SERIAL, TWO, ParallelConfig(ray_address="auto"))] == [
        "serial",
        "processes",
        "ray",
    ]


def test_ray_backend_without_ray_says_what_to_install(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` fail
    with pytest.raises(ImportError, match=r"pip install 'utrack-core\[ray\]'"):
        run_tasks(divmod, [Task("a", (1, 1))], config=ParallelConfig(ray_address="local"))
