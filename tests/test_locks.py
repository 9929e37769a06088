"""Lock files (explorenav.locks): exactly one of many racing processes takes a lock, also over a dead holder's."""

from __future__ import annotations

import json
import multiprocessing
import os
import socket
import subprocess
import sys

from explorenav import locks

RACERS = 6
TRIALS = 120


def _race(folder: str, barrier, wins) -> None:
    """One racer: at each trial, all racers call acquire() on the trial's lock file at once."""
    mine = []
    for t in range(TRIALS):
        barrier.wait()
        if locks.acquire(os.path.join(folder, f"{t}.lock")):
            mine.append(t)
    wins.put(mine)


def test_exactly_one_of_many_racing_processes_takes_a_lock(tmp_path):
    """Trials over a missing lock file, a dead holder's record, and an empty file (a holder killed before
    writing its record): every time exactly one process wins."""
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True).stdout.strip()
    for t in range(TRIALS):
        if t % 3 == 1:
            (tmp_path / f"{t}.lock").write_text(json.dumps({"pid": int(dead), "host": socket.gethostname(), "started": "then"}))
        elif t % 3 == 2:
            (tmp_path / f"{t}.lock").write_text("")
    ctx = multiprocessing.get_context("fork")
    barrier, wins = ctx.Barrier(RACERS), ctx.Queue()
    racers = [ctx.Process(target=_race, args=(str(tmp_path), barrier, wins)) for _ in range(RACERS)]
    for p in racers:
        p.start()
    won = [t for _ in racers for t in wins.get(timeout=120)]
    for p in racers:
        p.join()
    winners = [won.count(t) for t in range(TRIALS)]
    assert winners == [1] * TRIALS, f"{sum(n != 1 for n in winners)} of {TRIALS} trials without exactly one winner"


def test_release_leaves_another_process_lock(tmp_path):
    path = tmp_path / "x.lock"
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        path.write_text(json.dumps({"pid": other.pid, "host": socket.gethostname(), "started": "now"}))
        assert not locks.acquire(path)
        locks.release(path)  # not ours: it stays
        assert locks.holder(path)["pid"] == other.pid
    finally:
        other.kill()
        other.wait()
    assert locks.acquire(path) and locks.holder(path)["pid"] == os.getpid()  # its holder is gone: free
    locks.release(path)
    assert not path.exists()
