"""Exploration agents: baselines and learned policies behind one interface."""

from __future__ import annotations

from pathlib import Path

from explorenav.agents.base import Agent
from explorenav.agents.frontier import FrontierAgent, OracleAgent
from explorenav.agents.random_agent import RandomAgent
from explorenav.agents.straight import StraightAgent
from explorenav.errors import ExploreNavError
from explorenav.houses.schema import House

BASELINES = {"random": RandomAgent, "straight": StraightAgent, "frontier": FrontierAgent, "oracle": OracleAgent}


HOUSE_AWARE = {"oracle"}  # baselines that are given the true house layout


def is_checkpoint_spec(spec: str) -> bool:
    """A spec naming a file (a trained policy) rather than a baseline."""
    return spec.endswith(".pt") or "/" in spec


def check_agent_spec(spec: str) -> None:
    """Fail with a one-line error unless `spec` is a baseline name or an existing checkpoint file."""
    if is_checkpoint_spec(spec):
        if not Path(spec).is_file():
            raise ExploreNavError(f"{spec}: checkpoint not found")
        return
    if spec not in BASELINES:
        raise ExploreNavError(f"unknown agent {spec!r} (known: {', '.join(sorted(BASELINES))}, or a checkpoint .pt path)")


def agent_label(spec: str) -> str:
    """A short folder-safe name for results: the baseline name, or the run folder of a checkpoint."""
    if not is_checkpoint_spec(spec):
        return spec
    p = Path(spec)
    run = p.parent.parent.name if p.parent.name in ("bc", "ppo") else p.parent.name
    return f"{run}-{p.parent.name}-{p.stem}" if p.parent.name in ("bc", "ppo") else p.stem


def make_agent(name: str, seed: int = 0, house: House | None = None, door_mode: str = "open") -> Agent:
    """An agent by baseline name or checkpoint path; `house` (with the env's door mode) reaches only
    agents allowed the true layout."""
    check_agent_spec(name)
    if is_checkpoint_spec(name):
        from explorenav.learn.agent import PolicyAgent

        return PolicyAgent(name, seed=seed)
    if name in HOUSE_AWARE:
        if house is None:
            raise ExploreNavError(f"agent {name!r} needs the house")
        return BASELINES[name](house=house, seed=seed, door_mode=door_mode)
    return BASELINES[name](seed=seed)


__all__ = ["Agent", "BASELINES", "agent_label", "check_agent_spec", "make_agent"]
