"""Streaming demo windows for behavioural cloning, optionally decoded in reader processes.

No torch here: reader processes (spawned) import only numpy and the dataset module.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from explorenav.errors import ExploreNavError
from explorenav.procs import end_processes


def open_demo_dataset(path: str | Path):
    """explorenav.demos.dataset.DemoDataset over `path`; a one-line error when it cannot be opened."""
    try:
        from explorenav.demos.dataset import DemoDataset
    except ImportError as err:
        raise ExploreNavError(f"bc: demo datasets are not available in this build ({err})") from None
    if not Path(path).exists():
        raise ExploreNavError(f"bc: demo dataset {path}: no such file or folder (record or convert demonstrations first)")
    return DemoDataset(path)


def _put(queue, item, parent: int) -> bool:
    """Put, waiting while the trainer is alive; False once it is gone (this process is then orphaned)."""
    import queue as queue_mod

    while True:
        try:
            queue.put(item, timeout=2.0)
            return True
        except queue_mod.Full:
            if os.getppid() != parent:
                return False


def _reader(path: str, split: str, window_segments: int, seq_len: int, seed: int, shard: tuple[int, int], queue, parent: int, image_keys: tuple[str, ...]) -> None:
    """Loader process: windows of one shard of the split, in the shared shuffled order, then None."""
    from explorenav.procs import watch_parent

    watch_parent(parent)
    try:
        ds = open_demo_dataset(path)
        for w in ds.windows(split, window_segments=window_segments, seq_len=seq_len, rng=np.random.default_rng(seed), shard=shard, image_keys=image_keys):
            if not _put(queue, w, parent):
                return
        _put(queue, None, parent)
    except BaseException as err:  # noqa: BLE001 - reported by the trainer
        _put(queue, ("error", f"{type(err).__name__}: {err}".splitlines()[0]), parent)


def _prefetched(items, depth: int):
    """Iterate `items` in a background thread, up to `depth` ahead: chunk decoding (zlib) releases
    the GIL, so it overlaps the model's work without the pickling a loader process costs."""
    import queue as queue_mod
    import threading

    q: queue_mod.Queue = queue_mod.Queue(maxsize=depth)
    stop = threading.Event()
    done = object()

    def fill() -> None:
        try:
            for item in items:
                while not stop.is_set():
                    try:
                        q.put(("item", item), timeout=0.5)
                        break
                    except queue_mod.Full:
                        pass
                if stop.is_set():
                    return
            q.put(("item", done))
        except BaseException as err:  # noqa: BLE001 - re-raised in the consumer
            q.put(("error", err))

    thread = threading.Thread(target=fill, name="demo-prefetch", daemon=True)
    thread.start()
    try:
        while True:
            kind, item = q.get()
            if kind == "error":
                raise item
            if item is done:
                return
            yield item
    finally:
        stop.set()
        thread.join(timeout=5)


class WindowStream:
    """Iterate `dataset.windows(split, ...)` in the order an rng seeded with `seed` gives, decoding in
    `workers` processes (0 = in a prefetch thread of this process). Worker i reads shard (i, n); taking
    one window from each worker in turn restores the unsharded order exactly, so the stream is the same
    for any number of workers."""

    PREFETCH = 8  # windows decoded ahead by the in-process prefetch thread

    def __init__(self, dataset: Any, path: str, split: str, window_segments: int, seq_len: int, seed: int, workers: int,
                 image_keys: tuple[str, ...] = ("rgb", "coarse_map", "fine_map")):  # fmt: skip
        """image_keys: the images to decode, a model's inputs (the others are never decompressed)."""
        self.args = (split, window_segments, seq_len, seed)
        self.image_keys = tuple(image_keys)
        self.dataset, self.path, self.workers = dataset, path, workers
        self.procs: list = []

    def __iter__(self):
        split, K, T, seed = self.args
        if self.workers == 0:
            windows = self.dataset.windows(split, window_segments=K, seq_len=T, rng=np.random.default_rng(seed), image_keys=self.image_keys)
            yield from _prefetched(windows, self.PREFETCH)
            return
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        queues = [ctx.Queue(maxsize=4) for _ in range(self.workers)]
        self.procs = [
            ctx.Process(target=_reader, args=(self.path, split, K, T, seed, (i, self.workers), q, os.getpid(), self.image_keys), daemon=True)
            for i, q in enumerate(queues)
        ]
        for p in self.procs:
            p.start()
        try:
            live = list(range(self.workers))
            while live:
                for i in list(live):
                    item = queues[i].get()
                    if item is None:
                        live.remove(i)
                    elif isinstance(item, tuple):
                        raise ExploreNavError(f"bc: demo reader failed: {item[1]}")
                    else:
                        yield item
        finally:
            self.close()

    def close(self) -> None:
        for p in self.procs:
            if p.is_alive():
                p.terminate()
        end_processes(self.procs)
        self.procs = []
