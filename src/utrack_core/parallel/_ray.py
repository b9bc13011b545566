"""The Ray back-end of :func:`utrack_core.parallel.run_tasks` (private).

Ray is imported inside the functions, so importing this module (or ``utrack_core``) never
loads it. Without a `setup`, every task is a Ray task (``num_cpus``/``num_gpus`` per
task); with one, ``workers`` actors each run `setup` once (e.g. load a detector) and then
take tasks one at a time. Tasks and actors are never retried or restarted by Ray
(``max_retries=0``, ``max_restarts=0``): a task whose worker dies is reported, and a dead
actor is replaced by a fresh one for the remaining tasks.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable
from typing import Any

from ..errors import UtrackError
from . import (
    RAY_INSTALL_HINT,
    Outcome,
    ParallelConfig,
    ResultCallback,
    Task,
    TaskResult,
    _call,
    _died,
    _result,
    _WorkerState,
)

__all__ = ["run_on_ray"]

logger = logging.getLogger(__name__)


def import_ray() -> Any:
    """Import Ray or raise an ImportError that says what to install."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError(
            f"--ray needs the optional dependency Ray ({exc}); install it with: {RAY_INSTALL_HINT}"
        ) from exc
    return ray


def _capacity(ray: Any, config: ParallelConfig) -> int:
    """Workers the cluster can hold at once with the requested resources per worker."""
    total = ray.cluster_resources()
    limits = []
    for key, need in (("CPU", config.cpus_per_worker), ("GPU", config.gpus_per_worker)):
        if need > 0:
            have = float(total.get(key, 0.0))
            if have < need:
                raise UtrackError(
                    f"the Ray cluster has {have:g} {key}(s) in all; each worker asks for "
                    f"{need:g} (lower --{key.lower()}s-per-worker or add nodes with {key}s)"
                )
            limits.append(math.floor(have / need + 1e-9))
    return min(limits) if limits else 1


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def run_on_ray(
    func: Callable[..., Any],
    tasks: list[Task],
    config: ParallelConfig,
    setup: Callable[[], Any] | None,
    report: ResultCallback,
) -> list[TaskResult]:
    """Run the tasks on Ray (see :func:`utrack_core.parallel.run_tasks`)."""
    ray = import_ray()
    started = not ray.is_initialized()
    if started:
        ray.init(address=config.ray_address)
    try:
        capacity = _capacity(ray, config)
        workers = min(config.workers or capacity, len(tasks))
        if workers > capacity:
            logger.warning(
                "the Ray cluster holds %d worker(s) of the requested size; using %d, not %d",
                capacity,
                capacity,
                workers,
            )
            workers = capacity
        if setup is None:
            return _run_ray_tasks(ray, func, tasks, config, workers, report)
        return _run_ray_actors(ray, func, tasks, config, setup, workers, report)
    finally:
        if started:
            ray.shutdown()


def _run_ray_tasks(
    ray: Any,
    func: Callable[..., Any],
    tasks: list[Task],
    config: ParallelConfig,
    workers: int,
    report: ResultCallback,
) -> list[TaskResult]:
    remote = ray.remote(_call).options(
        num_cpus=config.cpus_per_worker, num_gpus=config.gpus_per_worker, max_retries=0
    )
    results: dict[int, TaskResult] = {}
    queue = deque(range(len(tasks)))
    pending: dict[Any, int] = {}
    while queue or pending:
        while queue and len(pending) < workers:
            i = queue.popleft()
            pending[remote.remote(func, None, tasks[i], False)] = i
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            i = pending.pop(ref)
            try:
                outcome: Outcome = ray.get(ref)
                results[i] = _result(tasks[i], outcome)
            except ray.exceptions.RayError as exc:
                results[i] = _died(tasks[i], _first_line(exc))
                logger.warning("%s: %s", tasks[i].name, results[i].error)
            report(results[i])
    return [results[i] for i in range(len(tasks))]


def _run_ray_actors(
    ray: Any,
    func: Callable[..., Any],
    tasks: list[Task],
    config: ParallelConfig,
    setup: Callable[[], Any],
    workers: int,
    report: ResultCallback,
) -> list[TaskResult]:
    actor_class = ray.remote(_WorkerState).options(
        num_cpus=config.cpus_per_worker,
        num_gpus=config.gpus_per_worker,
        max_restarts=0,
        max_task_retries=0,
    )
    idle = [actor_class.remote(setup) for _ in range(workers)]
    results: dict[int, TaskResult] = {}
    queue = deque(range(len(tasks)))
    pending: dict[Any, tuple[int, Any]] = {}
    try:
        while queue or pending:
            while queue and idle:
                actor, i = idle.pop(), queue.popleft()
                pending[actor.run.remote(func, tasks[i], True)] = (i, actor)
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                i, actor = pending.pop(ref)
                try:
                    results[i] = _result(tasks[i], ray.get(ref))
                    idle.append(actor)
                except ray.exceptions.RayError as exc:
                    results[i] = _died(tasks[i], _first_line(exc))
                    logger.warning("%s: %s; starting a new worker", tasks[i].name, results[i].error)
                    ray.kill(actor, no_restart=True)
                    if queue:
                        idle.append(actor_class.remote(setup))
                report(results[i])
    finally:
        for actor in idle + [a for _, a in pending.values()]:
            ray.kill(actor, no_restart=True)
    return [results[i] for i in range(len(tasks))]
