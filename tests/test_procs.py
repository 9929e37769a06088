"""Worker processes exit soon after their parent is killed with SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

PARENT = r"""
import os, sys, time
from concurrent.futures import ProcessPoolExecutor
from explorenav.procs import pool_options

def job(_):
    time.sleep(60)

if __name__ == "__main__":
    with ProcessPoolExecutor(max_workers=2, **pool_options()) as pool:
        futures = [pool.submit(job, i) for i in range(8)]
        time.sleep(1.5)
        print(" ".join(str(p) for p in pool._processes), flush=True)
        time.sleep(60)
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ", 1)[1][0] != "Z"
    except FileNotFoundError:
        return False


def test_pool_workers_exit_when_their_parent_is_killed(tmp_path):
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        workers = [int(p) for p in parent.stdout.readline().split()]
        assert len(workers) == 2 and all(_alive(p) for p in workers)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 5.0
        while any(_alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(p) for p in workers), "pool workers outlived their parent"
    finally:
        if parent.poll() is None:
            parent.kill()


def test_leftovers_of_killed_writers_are_removed(tmp_path):
    from explorenav.io import remove_dead_partials, remove_stale_temps

    ckpt = tmp_path / "ppo" / "last.pt"
    ckpt.parent.mkdir()
    ckpt.write_bytes(b"good")
    torn = ckpt.parent / ".last.pt.k2j4x9.pt"  # what atomic_path leaves when the writer is killed
    torn.write_bytes(b"half")
    other = ckpt.parent / ".metrics.csv.abc.csv"
    other.write_text("x")
    assert remove_stale_temps(ckpt) == [torn] and ckpt.read_bytes() == b"good" and other.exists()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".dataset.partial-{dead.pid}-deadbeef"
    live = tmp_path / f".dataset.partial-{os.getpid()}-cafecafe"
    for d in (stale, live):
        (d / "chunks").mkdir(parents=True)
    assert remove_dead_partials(tmp_path, "dataset") == [stale]
    assert live.exists() and not stale.exists()


def _ignore_sigterm_and_sleep(ready) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    ready.set()
    time.sleep(60)


def test_end_processes_reaps_each_process_and_kills_one_that_ignores_sigterm():
    """After end_processes no process is left alive: one that ignores SIGTERM is killed at the timeout."""
    import multiprocessing

    from explorenav.procs import end_processes

    ctx = multiprocessing.get_context("spawn")
    ready = ctx.Event()
    stubborn, plain = ctx.Process(target=_ignore_sigterm_and_sleep, args=(ready,)), ctx.Process(target=time.sleep, args=(60,))
    stubborn.start(), plain.start()
    assert ready.wait(60)  # the stubborn one has set its handler
    for p in (stubborn, plain):
        p.terminate()
    t0 = time.monotonic()
    end_processes([stubborn, plain], timeout_s=1.0)
    assert time.monotonic() - t0 < 4
    assert stubborn.exitcode == -signal.SIGKILL and plain.exitcode == -signal.SIGTERM
    assert not multiprocessing.active_children()


def _square(x: int) -> int:
    return x * x


def test_run_each_reports_every_job_serially_and_in_a_pool():
    from explorenav.procs import run_each

    for workers in (1, 2):
        seen: dict[int, int] = {}
        run_each(_square, [1, 2, 3], workers, seen.__setitem__)
        assert seen == {1: 1, 2: 4, 3: 9}


def test_gather_merges_results_and_counts_progress_by_job_size():
    from explorenav.procs import gather

    calls = []
    merged = gather(lambda job: {job: len(job)}, ["ab", "cde"], 1, len, lambda done, total: calls.append((done, total)), done=1, total=6)
    assert merged == {"ab": 2, "cde": 3}
    assert calls == [(3, 6), (6, 6)]
