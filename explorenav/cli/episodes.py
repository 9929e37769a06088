"""`explorenav rollout` and `explorenav eval`: one episode, and the paper's evaluations."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from explorenav.agents import agent_label
from explorenav.cli.common import AGENT_ARG_HELP, LABEL_HELP, agent_spec, check_out, console, fail, progress_console
from explorenav.tasks.agents import baseline_names
from explorenav.tasks.episodes import DEFAULT_EPISODES_FILE
from explorenav.tasks.evaluation import DEFAULT_NOISE, DEFAULT_RUNS, DEFAULT_STEPS, DOWNSTREAM_TASKS, TEST_HOUSE_DIR, run_evaluation


# -- rollout ---------------------------------------------------------------------------------------
def _check_rollout_args(steps: int, seed: int, out: Path, video: Path | None) -> None:
    """One-line errors for impossible arguments, before anything is built or written."""
    if steps < 1:
        fail(f"--steps must be at least 1, got {steps}")
    if seed < 0:
        fail(f"--seed must be non-negative, got {seed}")
    check_out(out, "folder")
    if video is not None:
        if video.suffix != ".mp4":
            fail(f"--video {video}: write an .mp4 file")
        check_out(video, "file", "--video")


def _play_recorded(env, agent, steps: int, seed: int, recorder, video: Path | None, name: str):
    """One episode through `recorder` (frames, or None) and, with `video`, an .mp4 of it; a failed episode
    leaves no partial video behind."""
    from explorenav.tasks.rollout import RecorderGroup, run_episode

    clip = None
    if video is not None:
        from explorenav.tasks.video import VideoRecorder

        clip = VideoRecorder(env, video, name)
    try:
        record = run_episode(env, agent, steps, seed, recorder=RecorderGroup(recorder, clip))
    except BaseException:
        if clip is not None:
            clip.discard()
        raise
    if clip is not None:
        clip.close()
    return record


def rollout(
    house: Path = typer.Option(..., help="house file"),
    agent: str = typer.Option("random", help="baseline name, a checkpoint PATH.pt[#argmax], or an outside agent (package.module:factory, path/file.py:factory, sb3:PATH.zip[#argmax])"),
    agent_arg: list[str] = typer.Option([], "--agent-arg", help=AGENT_ARG_HELP),
    label: Optional[str] = typer.Option(None, help=LABEL_HELP),
    steps: int = typer.Option(500, help="episode length"),
    seed: int = typer.Option(0, help="seed of the start pose, the agent and the noise"),
    noise: float = typer.Option(0.0, help="odometry noise eta (0.1 = 10%)"),
    door_mode: str = typer.Option("open", help="open, passable or closed"),
    out: Path = typer.Option(Path("runs/rollout"), help="output folder"),
    save_frames: bool = typer.Option(False, "--save-frames", help="also write frames.npz (depth, RGB, true and estimated poses; ~0.5 MB per 1000 steps) for `explorenav map`"),
    video: Optional[Path] = typer.Option(None, help="also write the episode as an .mp4: the RGB view beside the agent's map, its path and the coverage so far"),
) -> None:
    """Run one episode; write trajectory.csv, map.png and summary.json (and frames.npz with --save-frames, a video with --video)."""
    from explorenav.tasks.agents import make_agent
    from explorenav.config import EnvConfig, validated
    from explorenav.env.explore_env import ExploreNavEnv
    from explorenav.houses.schema import load_house
    from explorenav.houses.world import World
    from explorenav.seeding import agent_seed
    from explorenav.tasks.rollout import rollout_summary, write_rollout

    agent = agent_spec(agent, agent_arg, label)
    _check_rollout_args(steps, seed, out, video)
    layout = load_house(house)  # a bad file fails here, before anything is written
    cfg = validated(EnvConfig, {"houses": (str(house),), "noise_eta": noise, "door_mode": door_mode, "max_steps": steps}, "rollout settings")
    the_agent = make_agent(agent, agent_seed(seed), world=World(layout, cfg.door_mode), noise_eta=noise)
    env = ExploreNavEnv(**cfg.model_dump())
    recorder = None
    if save_frames:
        from explorenav.slam.frames import FrameRecorder

        recorder = FrameRecorder(noise_eta=noise, house_file=house, door_mode=door_mode)
    record = _play_recorded(env, the_agent, steps, seed, recorder, video, agent_label(agent))
    summary = rollout_summary(record, house, agent, steps, seed, noise, door_mode)
    if recorder is not None:
        recorder.save(out)  # before summary.json, so a finished rollout always has its frames
    write_rollout(out, env, record, summary)
    env.close()
    console.print(f"{agent} on {record.house_id}: {summary['true_coverage_m2']:.1f} m² covered in {steps} steps, {summary['path_length_m']:.1f} m travelled, {summary['collisions']} collisions → {out}"
                  + (f" (video {video})" if video is not None else ""))


# -- eval ----------------------------------------------------------------------------------------
def _downstream_table(task: str, agent: str, summary: dict) -> Table:
    if task == "spl":
        t = Table(title=f"SPL — {agent}: {summary['houses']} houses × {summary['queries']} queries")
        for col in ("map", "radius m", "SPL", "success", "path ratio"):
            t.add_column(col)
        for key, name in (("no_exploration", "no exploration"), ("with_exploration", "with exploration")):
            for radius, v in summary[key]["by_radius"].items():
                t.add_row(name, radius, f"{v['spl']:.3f}", f"{v['success_rate']:.2f}", f"{v['path_ratio_mean']:.2f}")
        return t
    t = Table(title=f"localization — {agent}")
    for col in ("features", "threshold m", "top-1", "top-5"):
        t.add_column(col)
    for feat, v in summary["by_features"].items():
        for thr in ("1.0", "2.0"):
            if thr in v["at"]:
                t.add_row(feat, thr, f"{v['at'][thr]['top1']:.3f}", f"{v['at'][thr]['top5']:.3f}")
    return t


def evaluate(
    task: str = typer.Option(..., help="coverage, noise, affordance, localization or spl"),
    agent: Optional[str] = typer.Option(None, help=f"baseline name ({', '.join(baseline_names())}), a checkpoint PATH.pt[#argmax] (sampled actions by default, as the paper), "
                                        "or an outside agent: package.module:factory, path/file.py:factory, sb3:PATH.zip[#argmax] (docs/python.md)"),
    agent_arg: list[str] = typer.Option([], "--agent-arg", help=AGENT_ARG_HELP),
    label: Optional[str] = typer.Option(None, help=LABEL_HELP),
    steps: Optional[int] = typer.Option(None, help=f"coverage tasks: steps per episode [default: {DEFAULT_STEPS}]"),
    runs: Optional[int] = typer.Option(None, help=f"coverage tasks: passes over the episode set, each with its own seed [default: {DEFAULT_RUNS}]"),
    noise: Optional[str] = typer.Option(None, help=f"noise task: comma-separated eta values [default: {DEFAULT_NOISE}]"),
    episodes: Optional[int] = typer.Option(None, help="use only the first N episodes of the set"),
    workers: int = typer.Option(2, help="worker processes"),
    out: Optional[Path] = typer.Option(None, help="results folder [default: results/TASK/AGENT]"),
    episodes_file: Path = typer.Option(DEFAULT_EPISODES_FILE, help="benchmark episode set (made on first use)"),
    house_dir: Path = typer.Option(TEST_HOUSE_DIR, help="test houses, used when the episode set is made"),
    houses: Optional[int] = typer.Option(None, help="localization/spl: use only the first N test houses"),
    queries: Optional[int] = typer.Option(None, help="localization/spl: use only the first K queries per house"),
    split: str = typer.Option("test", help="test (the benchmark houses) or train (the training houses, with their own episode or query set: to choose a method, or measure a generalisation gap, without the test houses; results under results/TASK_train/)"),
    features: Optional[str] = typer.Option(None, help="localization: colour-layout (default), resnet18-imagenet or resnet18-random"),
    weights: Optional[Path] = typer.Option(None, help="localization: torchvision ResNet-18 ImageNet state dict"),
    save_frames: bool = typer.Option(
        False, "--save-frames", help="coverage/noise/affordance: also write each episode's frames (epNNN.frames.npz, ~0.5 MB per 1000 steps) for `explorenav map`"
    ),
    posegraph: bool = typer.Option(
        False,
        "--posegraph",
        help="noise task: evaluate frontier_pg, frontier exploration whose map is rebuilt from gtsam pose-graph-optimised poses "
        "(a loop-closure round every 50 steps, ~0.2-0.3 s each, and a ~0.3 s map rebuild after an accepted closure; docs/slam.md)",
    ),
    rotate_deg: Optional[float] = typer.Option(
        None, help="coverage task: the benchmark houses and starts turned on the floor by this many degrees (data/houses/test_rotated_DEG/)"
    ),
    as_json: bool = typer.Option(False, "--json", help="print the summary as JSON"),
) -> None:
    """Coverage of an agent on the benchmark episodes, or the downstream localization/SPL task; resumes a killed run."""
    if agent is not None:
        agent = agent_spec(agent, agent_arg, label)
    elif agent_arg or label is not None:
        fail("--agent-arg and --label need an --agent")
    summary, ran, out = run_evaluation(task, agent, steps, runs, noise, episodes, workers, out, episodes_file, house_dir, houses, queries, split,
                                       features, weights, save_frames, posegraph, rotate_deg, console=progress_console)  # fmt: skip
    if as_json:
        print(json.dumps(summary, indent=1))
        return
    if task in DOWNSTREAM_TASKS:
        console.print(_downstream_table(task, summary["agent"], summary))
        return
    _coverage_table(task, summary, summary["runs"], summary["steps"], ran, out)


def _coverage_table(task: str, summary: dict, runs: int, steps: int, ran: int, out: Path) -> None:
    """`eval`'s table of a coverage, noise or affordance summary, with the pose-graph costs of frontier_pg below it."""
    t = Table(title=f"{task} — {summary['agent']}: {summary['episodes']} episodes × {runs} runs × {steps} steps ({ran} run now) → {out}")
    t.add_column("η")
    checkpoints = [s for s in ("500", "1000") if s in next(iter(summary["by_eta"].values()))["at"]]
    for s in checkpoints:
        t.add_column(f"coverage@{s} m², mean (min–max)")
    t.add_column(f"final @{steps} m²")
    t.add_column("collisions")
    for eta, v in summary["by_eta"].items():
        cells = [f"{v['at'][s]['mean']:.1f} ({v['at'][s]['min']:.1f}–{v['at'][s]['max']:.1f})" for s in checkpoints]
        f = v["final"]
        t.add_row(eta, *cells, f"{f['mean']:.1f} ({f['min']:.1f}–{f['max']:.1f})", f"{v['collisions_mean']:.1f}")
    console.print(t)
    for eta, v in summary["by_eta"].items():
        if "posegraph_cost" in v:
            c = v["posegraph_cost"]
            console.print(
                f"pose graph η={eta}: {c['rounds_per_episode']:.1f} closure rounds/episode, {c['round_s_mean']:.3f} s each (max {c['round_s_max']:.2f}); "
                f"{c['rebuilds_per_episode']:.1f} map rebuilds/episode, {c['rebuild_s_mean']:.3f} s each (max {c['rebuild_s_max']:.2f}); "
                f"{c['closures_accepted_per_episode']:.1f} of {c['closures_tried_per_episode']:.1f} closures accepted/episode"
            )
