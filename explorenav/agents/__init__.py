"""Exploration agents: baselines and learned policies behind one interface."""

from __future__ import annotations

from explorenav.agents.base import Agent
from explorenav.agents.random_agent import RandomAgent
from explorenav.errors import ExploreNavError
from explorenav.houses.schema import House

BASELINES = {"random": RandomAgent}


HOUSE_AWARE = {"oracle"}  # baselines that are given the true house layout


def check_agent_spec(name: str) -> None:
    """Fail with a one-line error unless `name` names an agent."""
    if name not in BASELINES:
        raise ExploreNavError(f"unknown agent {name!r} (known: {', '.join(sorted(BASELINES))})")


def make_agent(name: str, seed: int = 0, house: House | None = None) -> Agent:
    """An agent by name; `house` is handed only to agents allowed to see the true layout."""
    check_agent_spec(name)
    if name in HOUSE_AWARE:
        if house is None:
            raise ExploreNavError(f"agent {name!r} needs the house")
        return BASELINES[name](house=house, seed=seed)
    return BASELINES[name](seed=seed)


__all__ = ["Agent", "BASELINES", "check_agent_spec", "make_agent"]
