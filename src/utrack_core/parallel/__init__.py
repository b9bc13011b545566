"""Run independent tasks (one per sequence or video) serially, on local processes, or on Ray.

One interface, three back-ends, chosen by a :class:`ParallelConfig`:

* ``workers=1`` (default): in this process, one task after the other;
* ``workers=N``: a pool of ``N`` local worker processes (``spawn`` start method, so no
  state of the parent, such as torch's thread pools, is inherited half-initialised);
* ``ray_address``: tasks (or, with a `setup`, one actor per worker) on a Ray cluster
  (``"local"`` starts a Ray instance on this machine, ``"auto"`` or ``host:port`` joins a
  running one). Ray is the optional extra ``pip install 'utrack-core[ray]'``, imported
  only here and only when a Ray back-end is asked for.

What every back-end guarantees (the command lines rely on it):

* Results come back in task order and do not depend on the back-end: each task runs the
  same function on the same arguments. Tasks that write files write them themselves,
  atomically (:func:`utrack_core.io.atomic.atomic_write`), from whichever worker ran them.
* A task that raises is reported by name in its :class:`TaskResult`; the other tasks run
  on. A worker process that dies (killed, out of memory, segfault) fails the task(s) it was
  running, not the run: the local pool is rebuilt for the tasks not started yet, and a Ray
  actor is replaced. Tasks are never retried, so a crash is reported rather than repeated;
  the callers' resume logic (finished outputs are skipped) makes a rerun finish the job.
* `setup` (e.g. loading a detector) runs once per worker, not once per task; its failure
  fails every task of that worker with the setup error's message.
* ``on_result`` is called in the calling process as each task finishes (progress).
* The parallel back-ends start the tasks in descending :attr:`Task.cost` (ties in task
  order): with tasks of unequal length, the longest ones started last would leave the
  other workers idle at the end (:func:`start_order`). The serial back-end keeps the task
  order; results come back in task order either way.
"""

from __future__ import annotations

import logging
import multiprocessing
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "RAY_INSTALL_HINT",
    "ParallelConfig",
    "Task",
    "TaskResult",
    "run_tasks",
    "start_order",
]

logger = logging.getLogger(__name__)

#: What to install for the Ray back-end.
RAY_INSTALL_HINT = "pip install 'utrack-core[ray]'"

#: Message of a task whose worker process died under it.
WORKER_DIED = (
    "the worker process died while this ran (killed, out of memory or crashed; "
    "with several workers it may have been another task of the same worker pool)"
)


@dataclass(frozen=True, slots=True, kw_only=True)
class ParallelConfig:
    """Where tasks run.

    Attributes
    ----------
    workers : int or None
        Local: worker processes (1 = in this process, the default). Ray: tasks or actors
        at a time; None = as many as the cluster's CPUs (GPUs with `gpus_per_worker`)
        allow.
    ray_address : str or None
        None: local back-ends. ``"local"``: start a Ray instance on this machine for the
        run; ``"auto"``: join the cluster this machine belongs to; ``"host:port"`` or
        ``"ray://host:10001"``: join that cluster. An already initialised Ray connection
        (``ray.init`` called by the user) is used as it is.
    cpus_per_worker : float
        CPUs Ray reserves per task or actor (not used locally).
    gpus_per_worker : float
        GPUs Ray reserves per task or actor (0: CPU only; fractions share a GPU).
    """

    workers: int | None = 1
    ray_address: str | None = None
    cpus_per_worker: float = 1.0
    gpus_per_worker: float = 0.0

    def __post_init__(self) -> None:
        if self.workers is not None and (
            isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1
        ):
            raise ValueError(f"workers must be an integer >= 1 (or None), got {self.workers!r}")
        if self.workers is None and self.ray_address is None:
            raise ValueError("workers=None (as many as the cluster allows) needs a ray_address")
        if self.ray_address is not None and not self.ray_address.strip():
            raise ValueError("ray_address must be 'local', 'auto' or a cluster address, got ''")
        if not self.cpus_per_worker >= 0:
            raise ValueError(f"cpus_per_worker must be >= 0, got {self.cpus_per_worker}")
        if not self.gpus_per_worker >= 0:
            raise ValueError(f"gpus_per_worker must be >= 0, got {self.gpus_per_worker}")

    @property
    def backend(self) -> str:
        """``"serial"``, ``"processes"`` or ``"ray"``."""
        if self.ray_address is not None:
            return "ray"
        return "serial" if self.workers == 1 else "processes"


@dataclass(frozen=True, slots=True)
class Task:
    """One unit of work.

    Attributes
    ----------
    name : str
        Reported in progress and failures (the sequence or source name).
    args : tuple
        Positional arguments of the task function; picklable for the parallel back-ends.
    kwargs : mapping
        Keyword arguments of the task function; picklable likewise.
    cost : float
        Expected work, in any unit shared by the tasks of one run (frames of a sequence);
        the parallel back-ends start the costliest first. Default 0: task order.
    """

    name: str
    args: tuple[Any, ...] = ()
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    cost: float = 0.0


@dataclass(frozen=True, slots=True)
class TaskResult:
    """The outcome of one task.

    Attributes
    ----------
    name : str
        The task's name.
    value : Any
        What the task function returned (None on failure).
    error : str or None
        None on success; else the exception's message (or :data:`WORKER_DIED`).
    error_type : str or None
        The exception's class name (``"WorkerDied"`` for a dead worker).
    seconds : float
        Wall time of the task in its worker (0 when the worker died).
    """

    name: str
    value: Any = None
    error: str | None = None
    error_type: str | None = None
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True when the task returned."""
        return self.error is None


Outcome = tuple[bool, Any, str | None, float]  # (ok, value or message, error type, seconds)
ResultCallback = Callable[[TaskResult], None]


def _call(func: Callable[..., Any], state: Any, task: Task, stateful: bool) -> Outcome:
    """Run one task, turning an exception into data (exceptions need not pickle)."""
    start = time.perf_counter()
    try:
        args = (state, *task.args) if stateful else task.args
        value = func(*args, **task.kwargs)
    except Exception as exc:
        return False, str(exc) or repr(exc), type(exc).__name__, time.perf_counter() - start
    return True, value, None, time.perf_counter() - start


class _WorkerState:
    """What a worker's `setup` produced, or why it failed (failing each task with it)."""

    def __init__(self, setup: Callable[[], Any] | None) -> None:
        self.value: Any = None
        self.error: tuple[str, str] | None = None
        if setup is not None:
            try:
                self.value = setup()
            except Exception as exc:
                self.error = (str(exc) or repr(exc), type(exc).__name__)

    def run(self, func: Callable[..., Any], task: Task, stateful: bool) -> Outcome:
        if self.error is not None:
            return False, self.error[0], self.error[1], 0.0
        return _call(func, self.value, task, stateful)


# The state of a local worker process, set once by the pool's initializer. A module-level
# variable is the only place ProcessPoolExecutor offers for per-process state; it exists
# in worker processes only, never in the calling process.
_PROCESS_STATE: _WorkerState | None = None


def _init_process(setup: Callable[[], Any] | None) -> None:
    global _PROCESS_STATE
    _PROCESS_STATE = _WorkerState(setup)


def _run_in_process(func: Callable[..., Any], task: Task, stateful: bool) -> Outcome:
    if _PROCESS_STATE is None:  # pragma: no cover - the initializer always ran
        raise RuntimeError("worker process was not initialised")
    return _PROCESS_STATE.run(func, task, stateful)


def _result(task: Task, outcome: Outcome) -> TaskResult:
    ok, value, error_type, seconds = outcome
    if ok:
        return TaskResult(task.name, value, seconds=seconds)
    return TaskResult(task.name, None, str(value), error_type, seconds)


def _died(task: Task, detail: str = "") -> TaskResult:
    message = WORKER_DIED + (f": {detail}" if detail else "")
    return TaskResult(task.name, None, message, "WorkerDied")


def start_order(tasks: Sequence[Task]) -> list[int]:
    """Return the positions of `tasks` in the order the parallel back-ends start them.

    Longest processing time first (LPT): descending :attr:`Task.cost`, ties in task
    order. With 2 workers and sequences of 300, 300, 300, 300 and 1200 frames in task
    order, the 1200 start last and run alone: 1800 frames on the busier worker; longest
    first gives 1200 and 1200. LPT is within 4/3 of the best split, not always better
    than a lucky task order.

    Examples
    --------
    >>> start_order([Task("a", cost=5), Task("b", cost=9), Task("c", cost=5), Task("d")])
    [1, 0, 2, 3]
    """
    return sorted(range(len(tasks)), key=lambda i: (-tasks[i].cost, i))


def run_tasks(
    func: Callable[..., Any],
    tasks: Sequence[Task],
    *,
    config: ParallelConfig | None = None,
    setup: Callable[[], Any] | None = None,
    on_result: ResultCallback | None = None,
) -> list[TaskResult]:
    """Run ``func(*task.args, **task.kwargs)`` (``func(setup(), ...)``) for every task.

    Parameters
    ----------
    func : callable
        A module-level function (the parallel back-ends pickle it by reference).
    tasks : sequence of Task
        Independent tasks.
    config : ParallelConfig, optional
        Where to run; default serially in this process.
    setup : callable, optional
        Called without arguments once per worker (in this process when serial); its result
        is passed to `func` as the first argument. Must pickle for the parallel back-ends
        (a module-level function or a :func:`functools.partial` of one).
    on_result : callable, optional
        ``on_result(TaskResult)`` in this process as each task finishes, in completion
        order.

    Returns
    -------
    list of TaskResult
        One per task, in the order of `tasks`.

    Raises
    ------
    ValueError
        If two tasks share a name.
    ImportError
        If a Ray back-end is asked for and Ray is not installed.
    Exception
        In the serial back-end, whatever `setup` raises (the others report it per task).

    Examples
    --------
    >>> results = run_tasks(divmod, [Task("a", (7, 2)), Task("b", (1, 0))])
    >>> [(r.name, r.value, r.error_type) for r in results]
    [('a', (3, 1), None), ('b', None, 'ZeroDivisionError')]
    """
    config = ParallelConfig() if config is None else config
    names = [t.name for t in tasks]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"task names must be unique, repeated: {dup}")
    report = on_result if on_result is not None else (lambda _r: None)
    if not tasks:
        return []
    if config.backend == "ray":
        from ._ray import run_on_ray

        order = start_order(tasks)
        started = run_on_ray(func, [tasks[i] for i in order], config, setup, report)
        by_position = dict(zip(order, started, strict=True))
        return [by_position[i] for i in range(len(tasks))]
    workers = min(config.workers or 1, len(tasks))
    if workers == 1:  # serial, or a pool of one: the same work without the processes
        return _run_serial(func, tasks, setup, report)
    return _run_processes(func, list(tasks), setup, workers, report)


def _run_serial(
    func: Callable[..., Any],
    tasks: Sequence[Task],
    setup: Callable[[], Any] | None,
    report: ResultCallback,
) -> list[TaskResult]:
    state = None if setup is None else setup()
    results = []
    for task in tasks:
        result = _result(task, _call(func, state, task, setup is not None))
        report(result)
        results.append(result)
    return results


def _run_processes(
    func: Callable[..., Any],
    tasks: list[Task],
    setup: Callable[[], Any] | None,
    workers: int,
    report: ResultCallback,
) -> list[TaskResult]:
    # At most `workers` tasks are in flight, so a dying worker takes down only tasks that
    # were running (ProcessPoolExecutor fails every pending future when one worker dies).
    results: dict[int, TaskResult] = {}
    queue = deque(start_order(tasks))
    context = multiprocessing.get_context("spawn")
    while queue:
        pool = ProcessPoolExecutor(
            workers, mp_context=context, initializer=_init_process, initargs=(setup,)
        )
        running: dict[Future[Outcome], int] = {}
        broken = False
        try:
            while (queue and not broken) or running:
                while queue and not broken and len(running) < workers:
                    i = queue.popleft()
                    try:
                        future = pool.submit(_run_in_process, func, tasks[i], setup is not None)
                    except BrokenProcessPool:
                        # A worker died after the last wait returned: this task never
                        # started. It goes back first in line, for the next pool.
                        queue.appendleft(i)
                        broken = True
                        break
                    running[future] = i
                if not running:
                    break
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    i = running.pop(future)
                    try:
                        results[i] = _result(tasks[i], future.result())
                    except BrokenProcessPool:
                        broken = True
                        results[i] = _died(tasks[i])
                        logger.warning("%s: %s", tasks[i].name, WORKER_DIED)
                    report(results[i])
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
    return [results[i] for i in range(len(tasks))]
