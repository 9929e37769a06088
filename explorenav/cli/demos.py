"""`explorenav demos`: generate, record, import, replay, show and summarise demonstrations."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from explorenav.cli.common import check_out, console, fail, progress_console
from explorenav.config import DEFAULT_HOUSE_ROOT

demos_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Demonstrations: generate, record, import, replay into a dataset.")


TRAIN_HOUSES = Path(DEFAULT_HOUSE_ROOT) / "train"


def _progress_callback(progress, label: str):
    task = progress.add_task(label, total=None)

    def update(done: int, total: int) -> None:
        progress.update(task, completed=done, total=total)

    return update


def _progress():
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(), console=progress_console)


@demos_app.command("generate")
def demos_generate(
    houses: Path = typer.Option(TRAIN_HOUSES, help="house folder to tour"),
    count: int = typer.Option(693, help="number of demos (spread over the houses)"),
    seed: int = typer.Option(0, help="seed; demo i is the same for a given seed whatever the worker count"),
    out: Path = typer.Option(Path("data/demos/oracle_train.jsonl"), help="JSON Lines file to write"),
    workers: int = typer.Option(2, help="worker processes"),
) -> None:
    """Human-like oracle exploration tours of the true layouts (docs/learning.md, Demonstrations)."""
    from explorenav.demos.generate import generate_demos
    from explorenav.demos.schema import write_demos

    if count < 1 or workers < 1:
        fail("--count and --workers must be at least 1")
    if seed < 0:
        fail(f"--seed must be non-negative, got {seed}")
    check_out(out, "file")
    with _progress() as progress:
        demos = generate_demos(houses, count, seed, progress=_progress_callback(progress, "generating demos"), workers=workers)
    write_demos(out, demos)
    steps = sum(len(d) for d in demos)
    console.print(f"wrote {len(demos)} demos ({steps} steps) to {out}")


@demos_app.command("record")
def demos_record(
    house: Path = typer.Option(..., help="house file"),
    out: Path = typer.Option(..., help="JSON Lines file; the demo is appended"),
    seed: int = typer.Option(0, help="seed of the start pose"),
) -> None:
    """Drive the agent from the keyboard: w/s/a/d move, q/e turn, u undo, x save and quit, Esc quit."""
    from explorenav.demos.record import record_demo

    if seed < 0:
        fail(f"--seed must be non-negative, got {seed}")
    check_out(out, "file")
    result = record_demo(house, out, seed, console)
    console.print(result["message"])


@demos_app.command("import")
def demos_import(
    files: list[Path] = typer.Argument(..., metavar="FILES", help="demo files: ours, or EmbodiedQA-style records"),
    houses: Path = typer.Option(TRAIN_HOUSES, help="house folder the demos refer to"),
    out: Path = typer.Option(..., help="JSON Lines file to write (only if something is kept)"),
    as_json: bool = typer.Option(False, "--json", help="print the report as JSON"),
) -> None:
    """Validate and convert external demos; drop those under 100 steps; report why records were dropped."""
    from explorenav.demos.importer import import_demos

    check_out(out, "file")
    _, report = import_demos(files, houses, out=out)
    if report["kept"] == 0:
        fail(f"demos import: kept none of the {report['records']} records ({report['dropped_by_reason']}); nothing written")
    if as_json:
        print(json.dumps(report, indent=1))
        return
    console.print(f"{report['records']} records: {report['kept']} kept, {report['dropped']} dropped {report['dropped_by_reason']}")
    for problem in report["problems"]:
        console.print(f"  {problem['where']}: {problem['message']}", highlight=False)


@demos_app.command("replay")
def demos_replay(
    demo_file: Path = typer.Argument(..., metavar="DEMO_FILE", help="demo JSON Lines file"),
    out: Path = typer.Option(Path("data/demos/dataset"), help="dataset folder to create"),
    houses: Path = typer.Option(TRAIN_HOUSES, help="house folder the demos refer to"),
    workers: int = typer.Option(2, help="worker processes"),
    overwrite: bool = typer.Option(False, help="replace an existing dataset"),
    door_mode: Optional[str] = typer.Option(None, help="replay every demo with this door mode (passable: door panels drawn, not solid) [default: each demo's own]"),
    as_json: bool = typer.Option(False, "--json", help="print the report as JSON"),
) -> None:
    """Re-simulate demos into a compressed, streamable dataset; demos whose poses diverge are dropped."""
    from explorenav.demos.replay import replay_demos

    check_out(out, "folder")
    with _progress() as progress:
        report = replay_demos(demo_file, houses, out, workers=workers, overwrite=overwrite, progress=_progress_callback(progress, "replaying demos"),
                              door_mode=door_mode)
    if as_json:
        print(json.dumps(report, indent=1))
        return
    console.print_json(data=report)


@demos_app.command("show")
def demos_show(
    demo_file: Path = typer.Argument(..., metavar="DEMO_FILE", help="demo JSON Lines file"),
    index: int = typer.Option(0, help="demo index (0-based)"),
    houses: Path = typer.Option(TRAIN_HOUSES, help="house folder"),
    out: Path = typer.Option(..., help="PNG to write"),
) -> None:
    """Draw a demo's path over its house layout."""
    from explorenav.demos.tools import draw_demo

    check_out(out, "file")
    draw_demo(demo_file, index, houses, out)
    console.print(f"wrote {out}")


@demos_app.command("stats")
def demos_stats(demo_file: Path = typer.Argument(..., metavar="DEMO_FILE", help="demo JSON Lines file"), as_json: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Count, length distribution and action histogram of a demo file."""
    from explorenav.demos.tools import demo_stats

    stats = demo_stats(demo_file)
    if as_json:
        print(json.dumps(stats, indent=1))
        return
    console.print_json(data=stats)
