"""Lock files that say who is working in a folder, and that a killed process does not leave held.

A lock is a small JSON file ({pid, host, started}) created with O_EXCL. It is
held while that process lives: on the same host a dead pid frees it; a lock
from another host is taken at its word (the folder may be on a shared
filesystem that host is using).
"""

from __future__ import annotations

import json
import os
import socket
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from explorenav.errors import ExploreNavError


def holder(path: str | Path) -> dict | None:
    """The live holder of the lock at `path` ({pid, host, started}), or None."""
    try:
        found = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    if found.get("host") == socket.gethostname():
        try:
            os.kill(int(found["pid"]), 0)
        except (OSError, ValueError, KeyError):
            return None  # its process is gone
    return found


def acquire(path: str | Path) -> bool:
    """Take the lock for this process; False when a live process holds it."""
    path = Path(path)
    if holder(path) is not None:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    path.unlink(missing_ok=True)  # a dead holder's
    try:
        fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False  # another process took it between our check and now
    with os.fdopen(fd, "w") as f:
        json.dump({"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}, f)
    return True


def release(path: str | Path) -> None:
    Path(path).unlink(missing_ok=True)


def describe(found: dict) -> str:
    return f"pid {found.get('pid')} on {found.get('host')} since {found.get('started')}"


@contextmanager
def held(path: str | Path, what: str) -> Iterator[None]:
    """Hold the lock at `path` for the block; a one-line error naming `what` when someone else holds it."""
    if not acquire(path):
        found = holder(path)
        raise ExploreNavError(f"{what} is in use by {describe(found) if found else 'another process'}")
    try:
        yield
    finally:
        release(path)
