"""Worker processes that never outlive the process that started them.

A parent killed with SIGKILL cannot tell its workers to stop: a pool's
workers would go on running queued jobs, then block on a pipe forever. Every
worker ExploreNav starts runs `watch_parent` first, which ends it within
about a second of its parent's death.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Sequence

POLL_S = 0.5


def watch_parent(parent_pid: int) -> None:
    """End this process (os._exit) as soon as `parent_pid` is no longer its parent."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def pool_options() -> dict:
    """ProcessPoolExecutor keyword arguments: spawned workers that exit with this process."""
    from multiprocessing import get_context

    return {"mp_context": get_context("spawn"), "initializer": watch_parent, "initargs": (os.getpid(),)}


@contextmanager
def worker_pool(workers: int) -> Iterator:
    """A ProcessPoolExecutor of `workers` (pool_options) for the block. When the block ends in an error or
    an interrupt, the queued calls are dropped and the workers ended at once: the executor's own exit would
    wait for every queued call (minutes of episodes after a Ctrl-C), and its workers' calls in hand are lost
    anyway (they write nothing until they finish)."""
    from concurrent.futures import ProcessPoolExecutor

    pool = ProcessPoolExecutor(max_workers=workers, **pool_options())
    try:
        yield pool
    except BaseException:
        workers_now = list((pool._processes or {}).values())  # no public way to end them before Python 3.14
        pool.shutdown(wait=False, cancel_futures=True)
        for p in workers_now:
            p.terminate()
        end_processes(workers_now)
        raise
    pool.shutdown()


def run_each(work: Callable[[Any], Any], jobs: Sequence, workers: int, on_done: Callable[[Any, Any], None]) -> None:
    """Call `work(job)` for every job, and `on_done(job, result)` in this process as each finishes.

    workers <= 1: one after another, here. Else in a worker_pool of min(workers, len(jobs)) spawned
    processes, on_done in the order the jobs finish; `work` must then be a module-level function (the pool
    pickles it by name). An error or Ctrl-C in a job or in on_done ends the workers at once (worker_pool)."""
    if workers <= 1 or not jobs:
        for job in jobs:
            on_done(job, work(job))
        return
    from concurrent.futures import as_completed

    with worker_pool(min(workers, len(jobs))) as pool:
        futures = {pool.submit(work, job): job for job in jobs}
        for f in as_completed(futures):
            on_done(futures[f], f.result())


def gather(work: Callable[[Any], Any], jobs: Sequence, workers: int, size: Callable[[Any], int], progress: Callable[[int, int], None] | None = None,
           done: int = 0, total: int = 0) -> dict:  # fmt: skip
    """`run_each`, each job's result (a dict, or (key, value) pairs) merged into one dict, returned. After each
    job, `progress(done, total)`, `done` grown by `size(job)` (the items the job stands for)."""
    results: dict = {}

    def finished(job, result) -> None:
        nonlocal done
        results.update(result)
        done += size(job)
        if progress:
            progress(done, total)

    run_each(work, jobs, workers, finished)
    return results


def end_processes(processes: list, timeout_s: float = 5.0) -> None:
    """Wait until each of `processes` (already sent SIGTERM) is reaped, SIGKILL those left at `timeout_s`.

    `join(timeout)` can return while a process is still alive: its sentinel pipe closes as it exits, a moment
    before the kernel lets it be reaped. Polling `exitcode` until it is set closes that window."""
    deadline = time.monotonic() + timeout_s
    for p in processes:
        while p.exitcode is None and time.monotonic() < deadline:
            p.join(timeout=0.05)
        if p.exitcode is None:
            p.kill()
            p.join(timeout=1)


@contextmanager
def sigterm_interrupts() -> Iterator[None]:
    """For the block, SIGTERM raises KeyboardInterrupt in the main thread, as Ctrl-C does, so a run stopped
    either way ends its workers and says what it kept (elsewhere SIGTERM ends the process where it stands)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
