"""Exploration agents: baselines and learned policies behind one interface."""

from __future__ import annotations

from importlib import import_module
from pathlib import Path

from explorenav.agents.base import Agent
from explorenav.agents.frontier import FrontierAgent, OracleAgent
from explorenav.agents.frontier_paper import PaperFrontierAgent
from explorenav.agents.random_agent import RandomAgent
from explorenav.agents.straight import StraightAgent
from explorenav.errors import ExploreNavError
from explorenav.houses.schema import House

# frontier: the paper's baseline (§4.1); frontier_tuned: ExploreNav's stronger variant.
BASELINES = {"random": RandomAgent, "straight": StraightAgent, "frontier": PaperFrontierAgent, "frontier_tuned": FrontierAgent, "oracle": OracleAgent}

# Baselines imported on first use (module:class), so importing agents does not import gtsam/open3d.
LAZY_BASELINES = {"frontier_pg": "explorenav.slam.agent:PoseGraphFrontierAgent"}

HOUSE_AWARE = {"oracle"}  # baselines that are given the true house layout
NOISE_AWARE = {"frontier_pg"}  # baselines told the env's odometry noise eta (their pose-graph sigmas)


def baseline_names() -> list[str]:
    return sorted({*BASELINES, *LAZY_BASELINES})


def baseline_class(name: str) -> type:
    if name in BASELINES:
        return BASELINES[name]
    module, cls = LAZY_BASELINES[name].split(":")
    return getattr(import_module(module), cls)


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


def check_agent_spec(spec: str) -> None:
    """Fail with a one-line error unless `spec` is a baseline name or an existing checkpoint file."""
    if is_checkpoint_spec(spec):
        path, _ = checkpoint_spec(spec)
        if not path.is_file():
            raise ExploreNavError(f"{path}: checkpoint not found")
        return
    if spec not in BASELINES and spec not in LAZY_BASELINES:
        raise ExploreNavError(f"unknown agent {spec!r} (known: {', '.join(baseline_names())}, or a checkpoint .pt path)")


def agent_label(spec: str) -> str:
    """A short folder-safe name for results: the baseline name, or the run folder of a checkpoint."""
    if not is_checkpoint_spec(spec):
        return spec
    p, mode = checkpoint_spec(spec)
    run = p.parent.parent.name if p.parent.name in ("bc", "ppo") else p.parent.name
    label = f"{run}-{p.parent.name}-{p.stem}" if p.parent.name in ("bc", "ppo") else p.stem
    return label if mode == "sample" else f"{label}-{mode}"


def make_agent(name: str, seed: int = 0, house: House | None = None, door_mode: str = "open", noise_eta: float | None = None) -> Agent:
    """An agent by baseline name or checkpoint path; `house` (with the env's door mode) reaches only
    agents allowed the true layout, `noise_eta` (the env's odometry noise) only NOISE_AWARE ones
    (None: their own default)."""
    check_agent_spec(name)
    if is_checkpoint_spec(name):
        from explorenav.learn.agent import PolicyAgent

        path, mode = checkpoint_spec(name)
        return PolicyAgent(path, seed=seed, deterministic=mode == "argmax")
    cls = baseline_class(name)
    if name in HOUSE_AWARE:
        if house is None:
            raise ExploreNavError(f"agent {name!r} needs the house")
        return cls(house=house, seed=seed, door_mode=door_mode)
    if name in NOISE_AWARE and noise_eta is not None:
        return cls(seed=seed, noise_eta=noise_eta)
    return cls(seed=seed)


__all__ = ["ACTION_MODES", "Agent", "BASELINES", "checkpoint_spec", "LAZY_BASELINES", "agent_label", "baseline_names", "check_agent_spec", "make_agent"]
