"""The agent interface every task uses: baselines and learned checkpoints alike."""

from __future__ import annotations

from typing import Any, Protocol


class Agent(Protocol):
    """An exploration agent. `obs` and `info` are ExploreNav-v0's (see explorenav.env.explore_env)."""

    name: str

    def reset(self, obs: dict[str, Any], info: dict[str, Any]) -> None:
        """Start a new episode; `obs` is the first observation."""

    def act(self, obs: dict[str, Any]) -> int:
        """The next action, an int in [0, 6)."""
