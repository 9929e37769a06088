"""Agent specs as the command line writes them: a baseline name, or a checkpoint PATH[#MODE].

Pure string and path logic, so every layer can name agents and their results
folders; building an agent from a spec is explorenav.tasks.agents.make_agent.
"""

from __future__ import annotations

from pathlib import Path

from explorenav.errors import ExploreNavError

# A checkpoint spec is PATH or PATH#MODE: actions sampled from the policy (the paper's
# evaluation, the default) or its argmax.
ACTION_MODES = ("sample", "argmax")


def is_checkpoint_spec(spec: str) -> bool:
    """A spec naming a file (a trained policy) rather than a baseline."""
    path = spec.partition("#")[0]
    return path.endswith(".pt") or "/" in path


def checkpoint_spec(spec: str) -> tuple[Path, str]:
    """PATH[#MODE] -> (path, mode); a one-line error for an unknown mode."""
    path, _, mode = spec.partition("#")
    mode = mode or "sample"
    if mode not in ACTION_MODES:
        raise ExploreNavError(f"{spec}: unknown action mode {mode!r} (use PATH, PATH#sample or PATH#argmax)")
    return Path(path), mode


def agent_label(spec: str) -> str:
    """A short folder-safe name for results: the baseline name, or the run folder of a checkpoint."""
    if not is_checkpoint_spec(spec):
        return spec
    p, mode = checkpoint_spec(spec)
    run = p.parent.parent.name if p.parent.name in ("bc", "ppo") else p.parent.name
    label = f"{run}-{p.parent.name}-{p.stem}" if p.parent.name in ("bc", "ppo") else p.stem
    return label if mode == "sample" else f"{label}-{mode}"
