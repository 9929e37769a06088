"""Worker processes that never outlive the process that started them.

A parent killed with SIGKILL cannot tell its workers to stop: a pool's
workers would go on running queued jobs, then block on a pipe forever. Every
worker ExploreNav starts runs `watch_parent` first, which ends it within
about a second of its parent's death.
"""

from __future__ import annotations

import os
import threading
import time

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
