"""Where a campaign's rollouts run: one `concurrent.futures.Executor` interface.

- ``serial``: in this process, one after the other (`SerialExecutor`);
- ``process`` (the default): a process pool of ``jobs`` workers, started with
  ``spawn`` (no fork of a process that holds threads or CasADi state); the
  compiled kernels are shared through the on-disk kernel cache, so each is
  built once per machine;
- ``ray``: Ray tasks (`RayExecutor`, the optional extra ``rtaa[ray]``), on a
  local cluster of ``jobs`` CPUs, or on an existing cluster at ``address``.

A rollout's record depends on its job alone (`rtaa.bench.rollout`), so the
results are the same whatever the executor and the number of jobs.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from typing import Any, ParamSpec, TypeVar

from rtaa.errors import ExecutorUnavailable, UnknownName

__all__ = ["EXECUTORS", "RayExecutor", "SerialExecutor", "make_executor"]

P = ParamSpec("P")
T = TypeVar("T")

EXECUTORS = ("serial", "process", "ray")
"""The executor names ``--executor`` takes."""


class SerialExecutor(Executor):
    """Runs each submitted call at once, in this process; its future is already done."""

    def submit(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        """Run `fn(*args, **kwargs)` now; the future holds its result or its exception."""
        future: Future[T] = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as error:  # the caller sees it through the future
            future.set_exception(error)
        return future


class RayExecutor(Executor):
    """Ray tasks behind the futures interface (`ObjectRef.future()`).

    Starts a local Ray runtime with `jobs` CPUs, or joins the cluster at `address`
    ("auto", "ray://host:10001", ...); shuts down only a runtime it started.
    """

    def __init__(self, jobs: int | None = None, address: str | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise ExecutorUnavailable(
                "the ray executor needs Ray: pip install 'rtaa[ray]'") from None
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            try:
                ray.init(address=address, num_cpus=None if address else jobs,
                         include_dashboard=False, log_to_driver=False,
                         configure_logging=False)
            except (ConnectionError, RuntimeError, ValueError) as error:
                raise ExecutorUnavailable(f"cannot start or join Ray: {error}") from None
        self._tasks: dict[Callable[..., Any], Any] = {}

    def submit(self, fn: Callable[P, T], /, *args: P.args, **kwargs: P.kwargs) -> Future[T]:
        """Run `fn` as a Ray task; its future resolves when the task ends."""
        task = self._tasks.get(fn)
        if task is None:
            task = self._tasks[fn] = self._ray.remote(fn)
        future: Future[T] = task.remote(*args, **kwargs).future()
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Shut the local runtime down if this executor started it."""
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()


def make_executor(name: str, jobs: int = 1, address: str | None = None) -> Executor:
    """The executor called `name` (`EXECUTORS`) with `jobs` workers; `UnknownName` for an
    unknown name, `ExecutorUnavailable` when it cannot start."""
    if name == "serial":
        return SerialExecutor()
    if name == "process":
        return ProcessPoolExecutor(max_workers=max(jobs, 1),
                                   mp_context=multiprocessing.get_context("spawn"))
    if name == "ray":
        return RayExecutor(jobs, address)
    raise UnknownName("executor", name, EXECUTORS, "known")
