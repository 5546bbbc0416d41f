"""One bounded parallel map for the long jobs (``label``, ``evaluate``).

Work is handed to spawned worker processes a bounded window at a time, so memory
stays flat however long the job, and an interrupted run loses at most the window.
Results come back as they complete (not in input order): callers that resume
record which job each result belongs to.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable, Iterator, Sequence, TypeVar

__all__ = ["bounded_map", "exit_with_parent"]

J = TypeVar("J")
R = TypeVar("R")


def exit_with_parent(parent: int, interval: float = 0.5) -> None:
    """In a worker process: exit at once when process ``parent`` is gone.

    A daemon thread polls the parent's id: a parent killed with SIGKILL cannot
    shut its pool down, and its workers would otherwise run on as orphans.
    """

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(interval)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _worker_init(parent: int, initializer: Callable[..., None] | None, initargs: Sequence[Any]) -> None:
    exit_with_parent(parent)
    if initializer is not None:
        initializer(*initargs)


def bounded_map(
    fn: Callable[..., R],
    jobs: Iterable[J],
    workers: int,
    *,
    args: Sequence[Any] = (),
    initializer: Callable[..., None] | None = None,
    initargs: Sequence[Any] = (),
    window: int | None = None,
) -> Iterator[R]:
    """``fn(job, *args)`` for every job, over ``workers`` spawned processes.

    ``workers <= 1`` runs in this process (``initializer`` first). At most
    ``window`` jobs (default ``2 * workers``) are in flight at once. Spawned, not
    forked: torch and OR-Tools threads do not survive a fork. Leaving the
    iterator early (an exception, an interrupt) cancels the jobs not started, and
    workers exit by themselves when this process dies (:func:`exit_with_parent`).
    """
    if workers <= 1:
        if initializer is not None:
            initializer(*initargs)
        for job in jobs:
            yield fn(job, *args)
        return
    limit = max(1, window if window is not None else 2 * workers)
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(os.getpid(), initializer, tuple(initargs)))
    try:
        todo = iter(jobs)
        running: set[Future[R]] = set()
        for job in todo:
            running.add(pool.submit(fn, job, *args))
            if len(running) >= limit:
                break
        while running:
            finished, running = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                nxt = next(todo, None)
                if nxt is not None:
                    running.add(pool.submit(fn, nxt, *args))
                yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
