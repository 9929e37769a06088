"""One agent, one episode: the loop every task shares, and what it records."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple, Protocol

import numpy as np

from explorenav.agents.base import Agent
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.io import write_json_atomic, write_text_atomic
from explorenav.sim.actions import ACTION_NAMES


class StepRow(NamedTuple):
    """One step of an episode, as trajectory.csv writes it: the true pose (metres, radians), the agent's
    estimate of it, whether the move was refused, and the coverage of its own and of the true map (m²)."""

    step: int
    action: str  # "" at step 0 (no action yet)
    x_m: float
    y_m: float
    yaw_rad: float
    est_x_m: float
    est_y_m: float
    est_yaw_rad: float
    bump: int
    coverage_m2: float
    true_coverage_m2: float


TRAJECTORY_FIELDS = StepRow._fields


@dataclass
class EpisodeRecord:
    """Per-step rows (StepRow); row 0 is the start (no action yet)."""

    house_id: str
    rows: list[StepRow] = field(default_factory=list)

    @property
    def final(self) -> dict:
        return self.rows[-1]._asdict()

    def column(self, name: str) -> np.ndarray:
        """(steps + 1,) one StepRow field over the episode, float64, the start first."""
        return np.array([getattr(r, name) for r in self.rows], dtype=np.float64)

    def poses(self) -> np.ndarray:
        """(steps + 1, 3) true poses x_m, y_m, yaw_rad, the start first."""
        return np.array([(r.x_m, r.y_m, r.yaw_rad) for r in self.rows], dtype=np.float64)

    def collisions(self) -> int:
        """How many moves were refused."""
        return sum(r.bump for r in self.rows)

    def action_counts(self) -> dict[str, int]:
        """How often each action was taken (every action named, 0 for one never taken)."""
        taken = [r.action for r in self.rows[1:]]
        return {name: taken.count(name) for name in ACTION_NAMES}

    def xy_m(self) -> np.ndarray:
        """(steps + 1, 2) true positions, metres, the start first."""
        return np.array([(r.x_m, r.y_m) for r in self.rows], dtype=np.float64)

    def path_length_m(self) -> float:
        """Distance the true pose travelled, metres (a blocked move adds nothing)."""
        return float(np.linalg.norm(np.diff(self.xy_m(), axis=0), axis=1).sum())

    def trajectory_csv(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(TRAJECTORY_FIELDS)
        for r in self.rows:
            w.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in r])
        return buf.getvalue()


def _row(step: int, action: str, info: dict, obs: dict, bump: bool) -> StepRow:
    x, y, yaw = info["pose"]
    ex, ey, eyaw = (float(v) for v in obs["pose_estimate"])
    return StepRow(step, action, x, y, yaw, ex, ey, eyaw, int(bump), info["coverage_m2"], info["true_coverage_m2"])


class StepRecorder(Protocol):
    """Sees every (obs, info) of an episode, the reset one first (e.g. explorenav.slam.frames.FrameRecorder)."""

    def add(self, obs: dict, info: dict) -> None: ...


class RecorderGroup:
    """Several recorders (frames, a video) fed as one; None entries are skipped."""

    def __init__(self, *recorders: StepRecorder | None):
        self.recorders = [r for r in recorders if r is not None]

    def add(self, obs: dict, info: dict) -> None:
        for r in self.recorders:
            r.add(obs, info)


class BatchAgent(Protocol):
    """Acts in G episodes at once (e.g. explorenav.learn.agent.PolicyBatch): lists hold one entry per episode."""

    def reset_batch(self, obs: list[dict], infos: list[dict]) -> None: ...

    def act_batch(self, obs: list[dict]) -> list[int]: ...

    def episode_extras(self) -> list[dict]:
        """After the episodes: extra fields for each one's result file (e.g. a cost the agent measured)."""
        ...


class OneEpisode:
    """An Agent as a BatchAgent of one episode. An agent that measures something of its own per episode
    offers it as `episode_extras() -> dict` (PoseGraphFrontierAgent: its pose-graph cost)."""

    def __init__(self, agent: Agent):
        self.agent = agent

    def reset_batch(self, obs: list[dict], infos: list[dict]) -> None:
        self.agent.reset(obs[0], infos[0])

    def act_batch(self, obs: list[dict]) -> list[int]:
        return [self.agent.act(obs[0])]

    def episode_extras(self) -> list[dict]:
        extras = getattr(self.agent, "episode_extras", None)  # optional: most agents measure nothing of their own
        return [extras() if extras is not None else {}]


def run_episode(
    env: ExploreNavEnv, agent: Agent, steps: int, seed: int, options: dict | None = None, recorder: StepRecorder | None = None
) -> EpisodeRecord:
    """Reset with `seed` (and `options`), then let `agent` act for `steps` steps; `recorder` gets every observation."""
    return run_episodes([env], OneEpisode(agent), steps, [seed], [options], [recorder])[0]


def run_episodes(
    envs: list[ExploreNavEnv], agent: BatchAgent, steps: int, seeds: list[int], options: list[dict | None], recorders: list[StepRecorder | None]
) -> list[EpisodeRecord]:
    """G episodes side by side, one env each, stepped together: episode g resets envs[g] with seeds[g] and
    options[g], and `agent` gets the G observations of a step at once; recorders[g] sees episode g's."""
    first = [env.reset(seed=seed, options=opt) for env, seed, opt in zip(envs, seeds, options)]
    obs, infos = [o for o, _ in first], [i for _, i in first]
    agent.reset_batch(obs, infos)
    records = []
    for g in range(len(envs)):
        if recorders[g] is not None:
            recorders[g].add(obs[g], infos[g])
        records.append(EpisodeRecord(infos[g]["house_id"], [_row(0, "", infos[g], obs[g], False)]))
    for t in range(1, steps + 1):
        actions = agent.act_batch(obs)
        for g, (env, action) in enumerate(zip(envs, actions)):
            obs[g], _, _, _, info = env.step(action)
            if recorders[g] is not None:
                recorders[g].add(obs[g], info)
            records[g].rows.append(_row(t, ACTION_NAMES[action], info, obs[g], bool(obs[g]["bump"][0])))
    return records


def rollout_map(env: ExploreNavEnv, record: EpisodeRecord, title: str):
    """A matplotlib figure of the episode: the true map, north up, to scale, with the true path from its start
    to its end pose (explorenav.houses.topdown.rollout_figure)."""
    from explorenav.houses.topdown import rollout_figure

    labels, spec = env.map_view("true")
    return rollout_figure(env.house_layout(env.house_path), labels, spec, record.poses(), title)


def rollout_summary(record: EpisodeRecord, house: Path, agent: str, steps: int, seed: int, noise_eta: float, door_mode: str) -> dict:
    """summary.json of `explorenav rollout`: the settings, the final coverage (m², true and the agent's own),
    collisions, the true path length (m) and the action counts."""
    final = record.final
    return {
        "house": str(house),
        "house_id": record.house_id,
        "agent": agent,
        "steps": steps,
        "seed": seed,
        "noise_eta": noise_eta,
        "door_mode": door_mode,
        "true_coverage_m2": round(final["true_coverage_m2"], 4),
        "coverage_m2": round(final["coverage_m2"], 4),
        "collisions": record.collisions(),
        "path_length_m": round(record.path_length_m(), 4),
        "actions": record.action_counts(),
    }


def write_rollout(out_dir: Path, env: ExploreNavEnv, record: EpisodeRecord, summary: dict) -> None:
    """trajectory.csv, map.png (titled with the house, the agent's label, the steps and the coverage) and summary.json."""
    import matplotlib.pyplot as plt

    from explorenav.agents import agent_label
    from explorenav.houses.topdown import save_figure

    out_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out_dir / "trajectory.csv", record.trajectory_csv())
    title = f"{record.house_id}: {agent_label(summary['agent'])}, {len(record.rows) - 1} steps, {record.final['true_coverage_m2']:.1f} m² covered"
    fig = rollout_map(env, record, title)
    save_figure(fig, out_dir / "map.png")
    plt.close(fig)
    write_json_atomic(out_dir / "summary.json", summary)
