"""Lock files that say who is working in a folder, and that a killed process does not leave held.

A lock is a small JSON file ({pid, host, started}). It is held while that
process lives: on the same host a dead pid frees it; a lock from another host
is taken at its word (the folder may be on a shared filesystem that host is
using).

Taking, breaking and releasing a lock happen under an exclusive `fcntl.lockf`
on the lock file itself, so two processes never both see it free: the one that
gets the fcntl lock first writes its record, the other then reads it. The
fcntl lock lasts only for that check-and-write; the record says who holds the
lock afterwards.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import time
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Iterator

from explorenav.errors import ExploreNavError


def _record() -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname(), "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def _live(found: dict | None) -> dict | None:
    """`found` when its process may still hold the lock, None when it is not a holder or its process is gone."""
    if not isinstance(found, dict):
        return None
    if found.get("host") == socket.gethostname():
        try:
            os.kill(int(found["pid"]), 0)
        except (OSError, ValueError, KeyError, TypeError):
            return None  # its process is gone
    return found


def _read(fd: int) -> dict | None:
    """The record in the open lock file (None when empty or not JSON: a holder that died before writing it)."""
    os.lseek(fd, 0, os.SEEK_SET)
    chunks = []
    while chunk := os.read(fd, 65536):
        chunks.append(chunk)
    try:
        return json.loads(b"".join(chunks))
    except ValueError:
        return None


@contextmanager
def _locked(path: Path, create: bool) -> Iterator[int | None]:
    """The lock file open and fcntl-locked for the block (None when it does not exist and `create` is False).

    Retries when the file was released (unlinked) between our open and our fcntl lock: the lock we got
    is then on a file nobody else will look at."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | (os.O_CREAT if create else 0), 0o644)
        except FileNotFoundError:
            yield None
            return
        try:
            fcntl.lockf(fd, fcntl.LOCK_EX)
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(path))
            except FileNotFoundError:
                same = False
            if same:
                yield fd
                return
        finally:
            os.close(fd)  # closing it drops the fcntl lock


def holder(path: str | Path) -> dict | None:
    """The live holder of the lock at `path` ({pid, host, started}), or None."""
    with _locked(Path(path), create=False) as fd:
        return None if fd is None else _live(_read(fd))


def acquire(path: str | Path) -> bool:
    """Take the lock for this process; False when a live process holds it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _locked(path, create=True) as fd:
        if _live(_read(fd)) is not None:
            return False
        record = json.dumps(_record()).encode()
        os.ftruncate(fd, 0)  # a dead holder's record
        os.pwrite(fd, record, 0)
    return True


def release(path: str | Path) -> None:
    """Drop the lock if this process holds it; another process's lock stays."""
    path = Path(path)
    with _locked(path, create=False) as fd:
        found = None if fd is None else _read(fd)
        if isinstance(found, dict) and (found.get("pid"), found.get("host")) == (os.getpid(), socket.gethostname()):
            path.unlink()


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


@contextmanager
def folder_held(folder: str | Path, lock_name: str, what: str) -> Iterator[None]:
    """`held` on FOLDER/`lock_name` for the block; a folder made only for the lock is removed again when
    nothing was left in it (a refused or failed run leaves no empty output folder behind)."""
    folder = Path(folder)
    made = not folder.exists()
    try:
        with held(folder / lock_name, what):
            yield
    finally:
        if made:
            with suppress(OSError):
                folder.rmdir()
