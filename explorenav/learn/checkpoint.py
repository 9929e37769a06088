"""Checkpoints: atomic torch files holding everything a run needs to continue.

A checkpoint is a dict (loadable with ``torch.load(..., weights_only=True)``):

  format        CHECKPOINT_FORMAT
  stage         "bc" or "ppo"
  model_config  ModelConfig as a dict; rgb_size: the RGB input resolution
  model         the PolicyNet state dict
  optimizer     the optimiser state dict
  counters      stage counters (iteration / epoch, env steps, updates, best score, ...)
  rng           python / numpy / torch RNG states (numpy state as lists, so weights_only works)
  extra         stage extras (curiosity forward model, reward normaliser, env seed rule)
  recipe        the fully resolved recipe; code_version; seed

Writes go through explorenav.io.atomic_path: a reader (or a resumed run)
never sees a half-written file.
"""

from __future__ import annotations

import random
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import torch

from explorenav.errors import ExploreNavError
from explorenav.io import atomic_path, load_torch_file

CHECKPOINT_FORMAT = "explorenav-policy/1"


# Paths whose edits change what a run computes; results and checkpoints under
# version control do not, so they must not mark a run "-dirty".
CODE_PATHS = ("explorenav", "recipes", "pyproject.toml")


def code_version() -> str:
    """`git describe` of the source tree, "-dirty" when code or recipes differ from it; else the package version."""
    import explorenav

    root = Path(explorenav.__file__).resolve().parent.parent
    try:
        described = _git(root, "describe", "--always", "--tags")
        if described:
            changed = _git(root, "status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS)
            return f"git:{described}{'-dirty' if changed else ''}"
    except (OSError, subprocess.SubprocessError):
        pass
    return f"explorenav {explorenav.__version__}"


def _git(root: Path, *args: str) -> str:
    out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=5, check=True)
    return out.stdout.strip()


def rng_state() -> dict:
    """The global python, numpy and torch RNG states, in weights_only-safe types."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    return {
        "python": _tuples_to_lists(random.getstate()),
        "numpy": {"kind": kind, "keys": keys.tolist(), "pos": int(pos), "has_gauss": int(has_gauss), "gauss": float(gauss)},
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
    }


def set_rng_state(state: dict) -> None:
    random.setstate(_lists_to_tuples(state["python"]))
    n = state["numpy"]
    np.random.set_state((n["kind"], np.asarray(n["keys"], dtype=np.uint32), n["pos"], n["has_gauss"], n["gauss"]))
    torch.set_rng_state(state["torch"])
    if state.get("cuda") and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _tuples_to_lists(x: Any) -> Any:
    return [_tuples_to_lists(v) for v in x] if isinstance(x, (tuple, list)) else x


def _lists_to_tuples(x: Any) -> Any:
    return tuple(_lists_to_tuples(v) for v in x) if isinstance(x, list) else x


def save_checkpoint(path: str | Path, payload: dict) -> None:
    """Write `payload` (see the module docstring) atomically to `path`."""
    payload = {"format": CHECKPOINT_FORMAT, **payload}
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def load_checkpoint(path: str | Path, what: str = "checkpoint") -> dict:
    """Read a checkpoint on the CPU; one-line ExploreNavError when missing, unreadable or foreign."""
    path = Path(path)
    if not path.is_file():
        raise ExploreNavError(f"{what} {path}: no such file")
    data = load_torch_file(path, what, "checkpoint")
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise ExploreNavError(f"{what} {path}: not an ExploreNav policy checkpoint (format {CHECKPOINT_FORMAT} expected)")
    for key in ("model_config", "model"):
        if key not in data:
            raise ExploreNavError(f"{what} {path}: checkpoint lacks {key!r}")
    if not isinstance(data["model"], dict):
        raise ExploreNavError(f"{what} {path}: its 'model' is not a state dict")
    # Every reader refuses NaN or Inf weights here: a resumed training would run on them and keep them as its "last good" checkpoint.
    bad = next((k for k, v in data["model"].items() if torch.is_tensor(v) and v.is_floating_point() and not bool(v.isfinite().all())), None)
    if bad is not None:
        raise ExploreNavError(f"{what} {path}: weights are not finite ({bad} holds NaN or Inf)")
    return data


def policy_digest(path: str | Path) -> str:
    """SHA-256 of what acts: the model config, the RGB size and every weight (name, dtype, shape, bytes).

    A training checkpoint and its weights-only file are the same agent; so are two checkpoints
    that differ only in their optimiser, counters or recorded wall time."""
    import hashlib
    import json

    data = load_checkpoint(path)
    h = hashlib.sha256(json.dumps({"model_config": data["model_config"], "rgb_size": int(data.get("rgb_size", 80))}, sort_keys=True).encode())
    for name, tensor in data["model"].items():
        t = tensor.detach().cpu().contiguous()
        h.update(f"{name}:{t.dtype}:{tuple(t.shape)}".encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


WEIGHTS_ONLY_KEYS = ("format", "stage", "model_config", "rgb_size", "model", "counters", "recipe", "code_version", "seed")


def write_weights_only(src: str | Path, dst: str | Path) -> None:
    """Copy of checkpoint `src` without what only a resumed run needs (optimiser, RNG states, stage extras).

    A curiosity run keeps its reward model (frozen features, forward model, return statistics; not
    its optimiser): small, and what a study of the agent's curiosity reward needs."""
    data = load_checkpoint(src)
    out = {k: v for k, v in data.items() if k in WEIGHTS_ONLY_KEYS and k != "format"}
    curiosity = (data.get("extra") or {}).get("curiosity")
    if curiosity:
        out["extra"] = {"curiosity": {k: v for k, v in curiosity.items() if k != "opt"}}
    save_checkpoint(dst, out)


def build_policy(data: dict, path: str | Path = "checkpoint"):
    """A PolicyNet (CPU, eval mode) from a loaded checkpoint dict."""
    from pydantic import ValidationError

    from explorenav.learn.policy import PolicyNet
    from explorenav.learn.recipe import ModelConfig

    try:
        cfg = ModelConfig.model_validate(data["model_config"])
    except ValidationError as err:
        raise ExploreNavError(f"checkpoint {path}: bad model_config ({err.errors()[0]['msg']})") from None
    net = PolicyNet(cfg, rgb_size=int(data.get("rgb_size", 80)), load_pretrained=False)
    try:
        net.load_state_dict(data["model"])
    except RuntimeError as err:
        raise ExploreNavError(f"checkpoint {path}: weights do not fit its model_config ({str(err).splitlines()[0][:160]})") from None
    return net.eval()
