"""Building an agent from its command-line spec: any baseline, the pose-graph frontier, a checkpoint, or an outside agent.

Every task builds its agents here, so `--agent` means the same everywhere.
The pose-graph frontier (gtsam, open3d) and learned policies (torch) are
imported only when one is built, so listing or checking specs stays cheap.
"""

from __future__ import annotations

from explorenav.agents import BASELINES, Agent
from explorenav.agents.spec import checkpoint_spec, is_checkpoint_spec, outside_spec
from explorenav.errors import ExploreNavError
from explorenav.houses.world import World

POSEGRAPH_FRONTIER = "frontier_pg"  # frontier_tuned on its own pose-graph estimate (explorenav.slam.agent)
HOUSE_AWARE = {"oracle"}  # baselines that are given the true house layout
NOISE_AWARE = {POSEGRAPH_FRONTIER}  # baselines told the env's odometry noise eta (their pose-graph sigmas)


def baseline_names() -> list[str]:
    return sorted({*BASELINES, POSEGRAPH_FRONTIER})


def _baseline_class(name: str) -> type:
    if name == POSEGRAPH_FRONTIER:
        from explorenav.slam.agent import PoseGraphFrontierAgent

        return PoseGraphFrontierAgent
    return BASELINES[name]


def check_agent_spec(spec: str) -> None:
    """Fail with a one-line error unless `spec` is a baseline name, an existing checkpoint file, or an outside
    agent that imports and builds an object with the agent protocol (one is built, before any work)."""
    outside = outside_spec(spec)
    if outside is not None:
        if outside.label in baseline_names():
            raise ExploreNavError(f"{spec}: its results label {outside.label!r} is a built-in agent's; choose another with --label")
        from explorenav.agents.outside import build_outside_agent

        build_outside_agent(spec, seed=0)
        return
    if is_checkpoint_spec(spec):
        path, _ = checkpoint_spec(spec)
        if not path.is_file():
            raise ExploreNavError(f"{path}: checkpoint not found")
        return
    if spec not in baseline_names():
        raise ExploreNavError(f"unknown agent {spec!r} (known: {', '.join(baseline_names())}; or a checkpoint PATH.pt, "
                              "package.module:factory, path/file.py:factory, sb3:PATH.zip)")  # fmt: skip


def make_agent(name: str, seed: int = 0, world: World | None = None, noise_eta: float | None = None) -> Agent:
    """An agent by baseline name or checkpoint path; `world` (the house with the env's door mode) reaches only
    agents allowed the true layout, `noise_eta` (the env's odometry noise) only NOISE_AWARE ones
    (None: their own default)."""
    if outside_spec(name) is not None:
        from explorenav.agents.outside import build_outside_agent

        return build_outside_agent(name, seed)
    check_agent_spec(name)
    if is_checkpoint_spec(name):
        from explorenav.learn.agent import PolicyAgent

        path, mode = checkpoint_spec(name)
        return PolicyAgent(path, seed=seed, deterministic=mode == "argmax")
    cls = _baseline_class(name)
    if name in HOUSE_AWARE:
        if world is None:
            raise ExploreNavError(f"agent {name!r} needs the house")
        return cls(world=world, seed=seed)
    if name in NOISE_AWARE and noise_eta is not None:
        return cls(seed=seed, noise_eta=noise_eta)
    return cls(seed=seed)
