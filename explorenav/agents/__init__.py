"""Exploration agents that need nothing but the env's observations (and, for the oracle, the house).

Learned policies (explorenav.learn.agent) and the pose-graph frontier
(explorenav.slam.agent) build on these; explorenav.tasks.agents builds any of
them from a command-line spec.
"""

from __future__ import annotations

from explorenav.agents.base import Agent
from explorenav.agents.frontier import PaperFrontierAgent
from explorenav.agents.frontier_tuned import FrontierAgent
from explorenav.agents.oracle import OracleAgent
from explorenav.agents.random_agent import RandomAgent
from explorenav.agents.straight import StraightAgent
from explorenav.agents.spec import ACTION_MODES, agent_label, checkpoint_spec, is_checkpoint_spec

# frontier: the paper's baseline (§4.1); frontier_tuned: ExploreNav's stronger variant.
BASELINES = {"random": RandomAgent, "straight": StraightAgent, "frontier": PaperFrontierAgent, "frontier_tuned": FrontierAgent, "oracle": OracleAgent}

__all__ = ["ACTION_MODES", "Agent", "BASELINES", "agent_label", "checkpoint_spec", "is_checkpoint_spec"]
