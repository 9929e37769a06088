"""`explorenav bench`: throughput benchmarks (not tests)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from explorenav.cli.common import AGENT_ARG_HELP, LABEL_HELP, agent_spec, console, fail
from explorenav.config import DEFAULT_HOUSE_ROOT

bench_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Measure throughput (benchmarks, not tests).")


def _report(result: dict, as_json: bool) -> None:
    """The benchmark's result: one JSON document on stdout with --json, else pretty-printed."""
    if as_json:
        print(json.dumps(result))
    else:
        console.print_json(data=result)


@bench_app.command("env")
def bench_env_cmd(
    house: Optional[Path] = typer.Option(None, help=f"house file [default: first of {DEFAULT_HOUSE_ROOT}/test]"),
    steps: int = typer.Option(2000, help="timed steps"),
    image_size: int = typer.Option(80, help="image resolution"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
) -> None:
    """Render frames/s, full env steps/s and their ratio, on one core."""
    from explorenav.bench import bench_env
    from explorenav.houses.schema import house_files, load_house

    if steps < 1:
        fail(f"--steps must be at least 1, got {steps}")
    house = house or house_files(Path(DEFAULT_HOUSE_ROOT) / "test")[0]
    load_house(house)
    result = bench_env(house, steps, image_size)
    if as_json:
        print(json.dumps(result))
        return
    t = Table(title=f"env benchmark on {house.name} ({image_size}×{image_size}, {steps} steps)")
    for col in ("render fps", "env steps/s", "ratio", "non-render ms/step"):
        t.add_column(col)
    t.add_row(f"{result['render_fps']:.0f}", f"{result['env_steps_per_s']:.0f}", f"{result['ratio']:.2f}", f"{result['non_render_ms_per_step']:.2f}")
    console.print(t)


@bench_app.command("train")
def bench_train_cmd(
    recipe: Path = typer.Option(..., help="YAML recipe with a ppo stage"),
    set_: list[str] = typer.Option([], "--set", help="override a recipe key (repeatable)"),
    steps: int = typer.Option(4000, help="env steps to time (whole PPO iterations)"),
    device: Optional[str] = typer.Option(None, help="cpu or cuda"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
) -> None:
    """End-to-end PPO env-steps/s (rollout and update together) and where the time goes."""
    from explorenav.bench import bench_train

    result = bench_train(recipe, set_, steps, device)
    _report(result, as_json)


@bench_app.command("bc")
def bench_bc_cmd(
    recipe: Path = typer.Option(..., help="YAML recipe with a bc stage"),
    set_: list[str] = typer.Option([], "--set", help="override a recipe key (repeatable)"),
    updates: int = typer.Option(40, help="optimiser steps to time"),
    val_windows: int = typer.Option(32, help="validation windows to time"),
    device: Optional[str] = typer.Option(None, help="cpu or cuda"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
) -> None:
    """Behavioural-cloning samples/s (demonstrated steps a second) and where the time goes."""
    from explorenav.bench import bench_bc

    result = bench_bc(recipe, set_, updates, val_windows, device)
    _report(result, as_json)


@bench_app.command("eval")
def bench_eval_cmd(
    agent: str = typer.Option(..., help="policy checkpoint (.pt), or any agent spec `eval` takes (an outside agent plays one episode at a time either way)"),
    agent_arg: list[str] = typer.Option([], "--agent-arg", help=AGENT_ARG_HELP),
    label: Optional[str] = typer.Option(None, help=LABEL_HELP),
    steps: int = typer.Option(300, help="steps an episode"),
    as_json: bool = typer.Option(False, "--json", help="print JSON"),
) -> None:
    """An agent's evaluation: the first benchmark house's episodes as `eval` plays them (a learned agent's side by side) against one at a time."""
    from explorenav.bench import bench_eval
    from explorenav.tasks.agents import check_agent_spec
    from explorenav.tasks.episodes import DEFAULT_EPISODES_FILE, load_episode_set
    from explorenav.tasks.evaluate import POLICY_BATCH

    if steps < 1:
        fail(f"--steps must be at least 1, got {steps}")
    agent = agent_spec(agent, agent_arg, label)
    check_agent_spec(agent)
    episodes = load_episode_set(DEFAULT_EPISODES_FILE)[:POLICY_BATCH]
    result = bench_eval(agent, episodes, steps)
    _report(result, as_json)

