"""Fingerprint what a fixed set of commands writes, to show a refactor changes no behaviour.

    python tests/behaviour_snapshot.py OUT.json     # before the change, then after; then compare the files

Runs, in a scratch folder, on one small generated house per split: a coverage
evaluation, a noise evaluation (eta > 0), a rollout with frames, a short PPO
run, a tiny localisation and SPL run, and `map optimize`; the oracle's
coverage and the pose-graph frontier under noise, so every map-based agent runs; then writes the
SHA-256 of every file they wrote. Wall times are the only thing allowed to
differ: JSON keys and CSV columns that hold them are dropped before hashing,
and a checkpoint is hashed by its policy (learn.checkpoint.policy_digest) and
counters without elapsed time. Not a test (pytest does not collect it): it
takes a minute or two.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

TIME_KEYS = {"time_s", "steps_per_s", "seconds", "wall_seconds", "wall_s", "elapsed_s", "created", "updated", "started", "finished", "at",
             "round_s_mean", "round_s_max", "rebuild_s_mean", "rebuild_s_max", "seconds_per_episode", "code_version"}  # fmt: skip

RECIPE = """
seed: 2
env: {max_steps: 30}
model: {variant: map_rgb, encoder: small}
stages:
  - {kind: ppo, total_steps: 60, n_envs: 1, rollouts_per_env: 2, workers: 0, epochs: 2, seq_len: 10, torch_threads: 1, init: scratch}
"""

COMMANDS = [
    ["houses", "generate", "--split", "train", "--count", "1"],
    ["houses", "generate", "--split", "test", "--count", "1"],
    ["eval", "--task", "coverage", "--agent", "frontier", "--steps", "80", "--runs", "1", "--episodes", "2", "--workers", "1", "--out", "out/coverage"],
    ["eval", "--task", "noise", "--agent", "frontier_tuned", "--noise", "0.05", "--steps", "80", "--runs", "1", "--episodes", "2", "--workers", "1", "--out", "out/noise"],
    ["eval", "--task", "coverage", "--agent", "oracle", "--steps", "80", "--runs", "1", "--episodes", "2", "--workers", "1", "--out", "out/oracle"],
    ["eval", "--task", "noise", "--agent", "frontier_pg", "--noise", "0.08", "--steps", "120", "--runs", "1", "--episodes", "1", "--workers", "1", "--out", "out/noise_pg"],
    ["rollout", "--house", "data/houses/test/test_000.json", "--agent", "frontier", "--steps", "120", "--noise", "0.05", "--save-frames", "--out", "out/rollout"],
    ["train", "--recipe", "tiny.yaml", "--out", "out/train"],
    ["eval", "--task", "localization", "--agent", "straight", "--houses", "1", "--queries", "3", "--workers", "1", "--out", "out/localization"],
    ["eval", "--task", "spl", "--agent", "straight", "--houses", "1", "--queries", "3", "--workers", "1", "--out", "out/spl/straight"],
    ["map", "optimize", "out/rollout", "--out", "out/posegraph"],
]


def _drop_times(value):
    if isinstance(value, dict):
        return {k: _drop_times(v) for k, v in value.items() if k not in TIME_KEYS}
    if isinstance(value, list):
        return [_drop_times(v) for v in value]
    return value


def _digest(path: Path) -> str:
    data = path.read_bytes()
    if path.suffix == ".json":
        data = json.dumps(_drop_times(json.loads(data)), sort_keys=True).encode()
    elif path.suffix == ".jsonl":
        data = "\n".join(json.dumps(_drop_times(json.loads(x)), sort_keys=True) for x in data.decode().splitlines()).encode()
    elif path.suffix == ".csv":
        rows = list(csv.DictReader(io.StringIO(data.decode())))
        data = json.dumps([_drop_times(r) for r in rows]).encode() if rows and set(rows[0]) & TIME_KEYS else data
    elif path.suffix == ".npz":  # zip members carry their write time: hash the arrays
        import numpy as np

        with np.load(path) as z:
            parts = [(k, z[k].tobytes() if z[k].dtype != object and k != "meta" else json.dumps(_drop_times(json.loads(str(z[k]))), sort_keys=True).encode())
                     for k in sorted(z.files)]  # fmt: skip
        data = b"".join(k.encode() + v for k, v in parts)
    elif path.suffix == ".pt":
        import torch

        from explorenav.learn.checkpoint import policy_digest

        counters = _drop_times(torch.load(path, map_location="cpu", weights_only=True).get("counters", {}))
        data = (policy_digest(path) + json.dumps(counters, sort_keys=True, default=str)).encode()
    return hashlib.sha256(data).hexdigest()


def snapshot(out_file: Path) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        (root / "tiny.yaml").write_text(RECIPE)
        env = {**os.environ, "PYTHONHASHSEED": "0"}
        for args in COMMANDS:
            done = subprocess.run([sys.executable, "-m", "explorenav.cli", *args], cwd=root, env=env, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"explorenav {' '.join(args)} failed:\n{done.stderr[-2000:]}")
        files = sorted(p for p in root.rglob("*") if p.is_file() and not p.name.startswith("."))
        manifest = {str(p.relative_to(root)): _digest(p) for p in files if p.name != "tiny.yaml"}
    out_file.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    found = snapshot(Path(sys.argv[1]))
    print(f"{len(found)} files fingerprinted -> {sys.argv[1]}")
