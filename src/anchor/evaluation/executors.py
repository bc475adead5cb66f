"""Run a picklable trial function over many jobs: in-process, on local processes, or on Ray.

Every executor returns the results in job order whatever order they finish in, so a report does
not depend on scheduling; with a deterministic trial function the local and Ray executors give
identical results for the same jobs.
"""

from __future__ import annotations

import abc
import concurrent.futures as cf
import multiprocessing
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from types import FrameType
from typing import Any, TypeVar

from anchor.errors import AnchorValueError, require

__all__ = ["Executor", "LocalExecutor", "RayExecutor", "make_executor"]

J = TypeVar("J")
R = TypeVar("R")

Progress = Callable[[int], object]
"""Called with the number of newly finished jobs."""


class Executor(abc.ABC):
    """Maps a trial function over jobs."""

    def map(
        self, fn: Callable[[J], R], jobs: Sequence[J], progress: Progress | None = None
    ) -> list[R]:
        """Apply ``fn`` to every job; results in job order.

        Args:
            fn: A picklable (module-level) function of one job.
            jobs: Picklable jobs.
            progress: Optional callback, called with 1 each time a job finishes.

        Returns:
            ``[fn(job) for job in jobs]``, computed in parallel where the executor can.
        """
        if not jobs:
            return []
        return self._map(fn, list(jobs), progress or (lambda _n: None))

    @abc.abstractmethod
    def _map(self, fn: Callable[[J], R], jobs: list[J], progress: Progress) -> list[R]:
        """The hook: compute the results in job order."""

    @property
    @abc.abstractmethod
    def name(self) -> str:
        """A short name for the report (``"local"``, ``"ray"``)."""


def _exit_on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise SystemExit(128 + signum)


@contextmanager
def _sigterm_as_exit() -> Iterator[None]:
    """Turn SIGTERM into ``SystemExit`` (main thread only), so pools shut their workers down.

    Python's default SIGTERM action ends the process without unwinding, which leaves a process
    pool's workers running (waiting for work that never comes).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _exit_on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class LocalExecutor(Executor):
    """A pool of local worker processes (``workers == 1`` runs in this process).

    A SIGTERM to the parent while a pool is running cancels the pending jobs, waits for the
    running ones and shuts the workers down (the process then exits with status 143).

    Args:
        workers: Number of processes (>= 1); defaults to the CPU count.
    """

    def __init__(self, workers: int | None = None) -> None:
        count = (os.cpu_count() or 1) if workers is None else workers
        if int(count) < 1:
            raise AnchorValueError(f"workers must be >= 1, got {workers}")
        self.workers = int(count)

    @property
    def name(self) -> str:
        """``"local"``."""
        return "local"

    def _map(self, fn: Callable[[J], R], jobs: list[J], progress: Progress) -> list[R]:
        if self.workers == 1 or len(jobs) == 1:
            out = []
            for job in jobs:
                out.append(fn(job))
                progress(1)
            return out
        results: dict[int, R] = {}
        ctx = multiprocessing.get_context("spawn")
        with (
            _sigterm_as_exit(),
            cf.ProcessPoolExecutor(
                max_workers=min(self.workers, len(jobs)), mp_context=ctx
            ) as pool,
        ):
            futures = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
            try:
                for fut in cf.as_completed(futures):
                    results[futures[fut]] = fut.result()
                    progress(1)
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
        return [results[i] for i in range(len(jobs))]


class RayExecutor(Executor):
    """Ray tasks, one CPU each, on the cluster ``ray.init()`` finds.

    ``ray.init()`` reads the cluster address from the ``RAY_ADDRESS`` environment variable; without
    it a local cluster of ``workers`` CPUs is started here and shut down afterwards. Needs the
    ``ray`` extra (``pip install 'anchor-robotics[ray]'``).

    Args:
        workers: CPUs of the local cluster started when ``RAY_ADDRESS`` is unset.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers
        self._ray: Any = require("ray", "ray")

    @property
    def name(self) -> str:
        """``"ray"``."""
        return "ray"

    def _map(self, fn: Callable[[J], R], jobs: list[J], progress: Progress) -> list[R]:
        ray = self._ray
        started = False
        if not ray.is_initialized():
            if os.environ.get("RAY_ADDRESS"):
                ray.init(log_to_driver=False)
            else:
                ray.init(
                    num_cpus=self.workers or os.cpu_count() or 1,
                    include_dashboard=False,
                    log_to_driver=False,
                )
            started = True
        try:
            remote = ray.remote(num_cpus=1)(fn)
            refs = [remote.remote(job) for job in jobs]
            index = {ref: i for i, ref in enumerate(refs)}
            results: dict[int, R] = {}
            pending = list(refs)
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    results[index[ref]] = ray.get(ref)
                    progress(1)
            return [results[i] for i in range(len(jobs))]
        finally:
            if started:
                ray.shutdown()


def make_executor(kind: str, workers: int | None = None) -> Executor:
    """``"local"`` or ``"ray"``.

    Raises:
        AnchorValueError: An unknown kind.
        AnchorDependencyError: ``"ray"`` without the ``ray`` extra installed.
    """
    if kind == "local":
        return LocalExecutor(workers)
    if kind == "ray":
        return RayExecutor(workers)
    raise AnchorValueError(f"unknown executor {kind!r}; choose 'local' or 'ray'")
