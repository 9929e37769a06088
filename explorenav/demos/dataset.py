"""The replayed demonstration dataset behavioural cloning reads (written by explorenav.demos.replay).

Layout of a dataset folder (format "explorenav.demo_dataset", version 1):

    DATASET/index.json                 written last: its presence means the set is complete
    DATASET/chunks/d00042/000.npz      steps 0-99 of demo d00042 (np.savez_compressed)
    DATASET/chunks/d00042/001.npz      steps 100-199, ...

Each chunk holds, for its steps t (the observation BEFORE action t):
    rgb, coarse_map, fine_map  (n, 80, 80, 3) uint8   the policy inputs of ExploreNav-v0
    bump                       (n,) uint8              1 if the move that led to step t bumped
    action                     (n,) uint8              the demonstrated action at step t
    pose                       (n, 3) float64          true pose at step t
    true_coverage_m2           (n,) float32            true coverage at step t

index.json: {"schema", "version", "chunk_steps", "image_size", "demo_file",
"demo_file_sha256", "house_dir", "val_fraction", "split_seed", "demos": [{"id",
"index" (0-based position in the demo file), "line", "key" (content hash),
"house_id", "source", "length", "split" ("train"|"val"), "chunks": [file, ...],
"final_pose", "collisions", "true_coverage_m2": {"final", "at": {step: m²}},
"max_divergence_m"}], "dropped": [...], "stats": {...}}.

`DemoDataset` streams: it keeps at most a few decoded chunks in memory, never
the whole set. Batches are dicts of numpy arrays:

    rgb, coarse_map, fine_map  (..., 80, 80, 3) uint8
    bump                       (..., 1) float32
    action                     (...,) int64
    mask                       (...,) bool    False on padding past a demo's end

with leading shape (T,) for `segments` and (K, T) for `windows`. For parallel
readers, `windows(..., shard=(i, n))` splits one shuffled order n ways, and
`window_starts` + `window` give random access (a map-style torch Dataset).
Decoding costs about 0.2-0.3 ms a step on one core, so a fast GPU learner
wants several reader processes.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from collections import OrderedDict
from pathlib import Path
from typing import Iterator

import numpy as np

from explorenav.errors import ExploreNavError
from explorenav.io import TEXT, WHOLE, shape_problem

DATASET_SCHEMA = "explorenav.demo_dataset"
DATASET_VERSION = 1
INDEX_FILE = "index.json"
SPLITS = ("train", "val")
IMAGE_KEYS = ("rgb", "coarse_map", "fine_map")
CHUNK_CACHE = 6  # decoded chunks kept (~6 MB each for 100 steps at 80x80)


def split_of(key: str, seed: int, val_fraction: float) -> str:
    """Seeded hash split: the same demo (content key) always lands in the same split for a seed."""
    import hashlib

    h = int(hashlib.sha256(f"{seed}:{key}".encode()).hexdigest()[:12], 16) / float(1 << 48)
    return "val" if h < val_fraction else "train"


# What the readers of an index take (DemoDataset, BC): checked on load, so a damaged index is one line.
INDEX_SHAPE = {"chunk_steps": WHOLE, "image_size": WHOLE, "demos": [{"id": TEXT, "length": WHOLE, "split": TEXT, "chunks": [TEXT]}]}


def load_index(path: str | Path) -> dict:
    path = Path(path)
    index_file = path / INDEX_FILE
    if not path.is_dir():
        raise ExploreNavError(f"{path}: no such demo dataset (make one with `explorenav demos replay`)")
    if not index_file.is_file():
        raise ExploreNavError(f"{path}: not a complete demo dataset (no {INDEX_FILE}; was the replay interrupted?)")
    try:
        index = json.loads(index_file.read_text())
    except json.JSONDecodeError as err:
        raise ExploreNavError(f"{index_file}: malformed JSON at line {err.lineno}: {err.msg}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ExploreNavError(f"{index_file}: unreadable demo dataset index ({type(err).__name__})") from None
    if not isinstance(index, dict) or index.get("schema") != DATASET_SCHEMA:
        raise ExploreNavError(f"{index_file}: not a demo dataset index (schema {DATASET_SCHEMA!r} expected)")
    if index.get("version") != DATASET_VERSION:
        raise ExploreNavError(f"{index_file}: unsupported demo dataset version {index.get('version')!r} (this ExploreNav reads {DATASET_VERSION})")
    if (where := shape_problem(index, INDEX_SHAPE)) is not None:
        raise ExploreNavError(f"{index_file}: not a demo dataset index ({where}); replay the demos again")
    return index


class DemoDataset:
    """A replayed demo dataset, read lazily. See the module docstring for shapes and dtypes."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.index = load_index(self.path)
        self.chunk_steps = int(self.index["chunk_steps"])
        self.entries: list[dict] = self.index["demos"]
        for e in self.entries:
            for f in e["chunks"]:
                if not (self.path / f).is_file():
                    raise ExploreNavError(f"{self.path}: chunk {f} of demo {e['id']} is missing; replay the demos again")
        self._cache: OrderedDict[str, dict[str, np.ndarray]] = OrderedDict()

    def door_modes(self) -> set[str]:
        """The door modes the demos were replayed with (an entry's own; older indexes: the index's, else open)."""
        return {e.get("door_mode") or self.index.get("door_mode") or "open" for e in self.entries}

    # -- sizes ---------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.entries)

    def demos(self, split: str | None = None) -> list[dict]:
        if split is None:
            return list(self.entries)
        _check_split(split)
        return [e for e in self.entries if e["split"] == split]

    def num_steps(self, split: str | None = None) -> int:
        return sum(e["length"] for e in self.demos(split))

    def num_segments(self, split: str, seq_len: int = 20) -> int:
        _check_len(seq_len, "seq_len")
        return sum(-(-e["length"] // seq_len) for e in self.demos(split))

    def num_windows(self, split: str, window_segments: int, seq_len: int = 20) -> int:
        _check_len(seq_len, "seq_len")
        _check_len(window_segments, "window_segments")
        span = seq_len * window_segments
        return sum(-(-e["length"] // span) for e in self.demos(split))

    def stats(self) -> dict:
        out = {"path": str(self.path), "demos": len(self), "steps": self.num_steps()}
        for split in SPLITS:
            entries = self.demos(split)
            out[split] = {"demos": len(entries), "steps": sum(e["length"] for e in entries)}
        actions = np.zeros(6, np.int64)
        for e in self.entries:
            actions += np.asarray(e.get("action_counts", [0] * 6), np.int64)
        from explorenav.sim.actions import ACTION_NAMES

        out["actions"] = dict(zip(ACTION_NAMES, actions.tolist()))
        out["size_bytes"] = sum((self.path / f).stat().st_size for e in self.entries for f in e["chunks"])
        return out

    # -- reading -------------------------------------------------------------------------------
    def _chunk(self, file: str, keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """A chunk's arrays, `keys` only (None = all): each array is its own compressed member, so a
        model that reads only RGB decodes a third of the images."""
        data = self._cache.get(file, {})
        if file in self._cache:
            self._cache.move_to_end(file)
        missing = None if keys is None else [k for k in keys if k not in data]
        if file in self._cache and (missing == [] or (keys is None and data.get("_all"))):
            return data
        try:
            with np.load(self.path / file) as z:
                wanted = z.files if keys is None else [k for k in missing if k in z.files]
                data = {**data, **{k: z[k] for k in wanted}}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as err:  # missing, truncated, bit-rotten
            raise ExploreNavError(f"{self.path / file}: unreadable dataset chunk ({err.__class__.__name__}: {err})") from None
        if keys is None:
            data["_all"] = True
        self._cache[file] = data
        while len(self._cache) > CHUNK_CACHE:
            self._cache.popitem(last=False)
        return data

    def steps(self, entry: dict, start: int, stop: int, keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """Raw chunk arrays of steps [start, stop) of one demo (stop clipped to its length)."""
        stop = min(stop, entry["length"])
        parts: dict[str, list[np.ndarray]] = {}
        c0, c1 = start // self.chunk_steps, -(-stop // self.chunk_steps)
        for c in range(c0, c1):
            data = self._chunk(entry["chunks"][c], keys)
            lo = max(start - c * self.chunk_steps, 0)
            hi = min(stop - c * self.chunk_steps, self.chunk_steps)
            for k, v in data.items():
                if k != "_all" and (keys is None or k in keys):
                    parts.setdefault(k, []).append(v[lo:hi])
        return {k: np.concatenate(v) for k, v in parts.items()}

    def demo(self, i: int) -> dict[str, np.ndarray]:
        """All steps of demo i (one demo in memory, for tools and tests)."""
        e = self.entries[i]
        return self.steps(e, 0, e["length"])

    def _padded(self, entry: dict, start: int, span: int, image_keys: tuple[str, ...] = IMAGE_KEYS) -> dict[str, np.ndarray]:
        raw = self.steps(entry, start, start + span, keys=(*image_keys, "bump", "action"))
        n = len(raw["action"])
        out = {}
        for k in image_keys:
            a = np.zeros((span, *raw[k].shape[1:]), np.uint8)
            a[:n] = raw[k]
            out[k] = a
        bump = np.zeros((span, 1), np.float32)
        bump[:n, 0] = raw["bump"]
        action = np.zeros(span, np.int64)
        action[:n] = raw["action"]
        mask = np.zeros(span, bool)
        mask[:n] = True
        out.update(bump=bump, action=action, mask=mask)
        return out

    def window_starts(self, split: str, window_segments: int, seq_len: int = 20, rng: np.random.Generator | None = None) -> list[tuple[int, int]]:
        """(demo position in `entries`, start step) of every window of a split; shuffled by `rng` when given.

        With `window` this gives random access, e.g. for a map-style torch Dataset
        read by several DataLoader workers (decoding chunks costs ~0.2 ms a step).
        """
        _check_split(split)
        _check_len(seq_len, "seq_len")
        _check_len(window_segments, "window_segments")
        return self._starts(split, seq_len * window_segments, rng)

    def window(self, demo: int, start: int, window_segments: int, seq_len: int = 20, image_keys: tuple[str, ...] = IMAGE_KEYS) -> dict[str, np.ndarray]:
        """The window of K = window_segments T = seq_len segments of demo `demo` from step `start`; arrays (K, T, ...).
        Only `image_keys` of the images are decoded and returned."""
        _check_len(seq_len, "seq_len")
        _check_len(window_segments, "window_segments")
        flat = self._padded(self.entries[demo], start, seq_len * window_segments, tuple(image_keys))
        return {k: v.reshape(window_segments, seq_len, *v.shape[1:]) for k, v in flat.items()}

    def _starts(self, split: str, span: int, rng: np.random.Generator | None) -> list[tuple[int, int]]:
        items = [(i, s) for i, e in enumerate(self.entries) if e["split"] == split for s in range(0, e["length"], span)]
        if rng is not None:
            order = rng.permutation(len(items))
            items = [items[k] for k in order]
        return items

    def segments(
        self, split: str, seq_len: int = 20, rng: np.random.Generator | None = None, shard: tuple[int, int] | None = None
    ) -> Iterator[dict[str, np.ndarray]]:
        """Every demo cut into consecutive seq_len-step segments (the last one padded); arrays (T, ...).

        Shuffled by `rng` when given, else in file order. `shard=(i, n)` keeps
        every n-th item from the i-th (one of n parallel readers).
        """
        _check_split(split)
        _check_len(seq_len, "seq_len")
        for demo, start in _sharded(self._starts(split, seq_len, rng), shard):
            yield self._padded(self.entries[demo], start, seq_len)

    def windows(
        self,
        split: str,
        window_segments: int,
        seq_len: int = 20,
        rng: np.random.Generator | None = None,
        shard: tuple[int, int] | None = None,
        image_keys: tuple[str, ...] = IMAGE_KEYS,
    ) -> Iterator[dict[str, np.ndarray]]:
        """K = window_segments consecutive T = seq_len segments of one demo per item; arrays (K, T, ...).

        Each demo is cut into windows of K*T steps from its start (the last one
        padded, mask False past the demo's end); the order of all windows of the
        split is shuffled by `rng` (file order when None). `shard=(i, n)` keeps
        every n-th window from the i-th, after shuffling (one of n parallel readers
        given the same rng seed). `image_keys`: the images to decode (a model's inputs).
        """
        for demo, start in _sharded(self.window_starts(split, window_segments, seq_len, rng), shard):
            yield self.window(demo, start, window_segments, seq_len, image_keys)


def _sharded(items: list, shard: tuple[int, int] | None) -> list:
    if shard is None:
        return items
    i, n = shard
    if not (isinstance(n, int) and n >= 1 and isinstance(i, int) and 0 <= i < n):
        raise ExploreNavError(f"shard must be (i, n) with 0 <= i < n, got {shard!r}")
    return items[i::n]


def _check_split(split: str) -> None:
    if split not in SPLITS:
        raise ExploreNavError(f"unknown split {split!r} (expected train or val)")


def _check_len(n: int, what: str) -> None:
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ExploreNavError(f"{what} must be a positive integer, got {n!r}")
