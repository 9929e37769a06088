"""`explorenav figures`: every paper figure and the claims table."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from explorenav.cli.common import check_out, console, progress_console
from explorenav.config import DEFAULT_HOUSE_ROOT


def figures(
    results: Path = typer.Option(Path("results"), help="results root (results/TASK/AGENT)"),
    houses: Path = typer.Option(Path(DEFAULT_HOUSE_ROOT), help="house root with train/ and test/"),
    runs: list[Path] = typer.Option([Path("checkpoints"), Path("runs")], help="training run roots, searched for RUN/ppo/metrics.csv of finished PPO stages (the training curve); repeatable"),
    out: Path = typer.Option(Path("paper_figures"), help="output folder"),
    with_agents: list[str] = typer.Option([], "--with", metavar="LABEL", help="results label of another agent (yours: `eval --label`) to draw beside the paper's agents in the coverage and noise figures, not in their 'other agents' panel; repeatable"),
) -> None:
    """Regenerate every paper figure (PNG, PDF and CSV) from measured results."""
    from explorenav.figures.downstream import draw_downstream_figures
    from explorenav.figures.inputs import INPUTS_FILE, figure_inputs
    from explorenav.figures.paper import make_all
    from explorenav.io import write_json_atomic

    check_out(out, "folder")
    if not results.is_dir():
        progress_console.print(f"no results folder at {results.resolve()}: only the figures that need none are drawn (give --results)", highlight=False)
    drawn = {**make_all(results, houses, runs, out, tuple(with_agents)), **draw_downstream_figures(results, out)}
    write_json_atomic(out / INPUTS_FILE, figure_inputs(results, houses, runs))  # last: what these figures were drawn from
    t = Table(title=f"figures → {out} (results from {results.resolve()}, training runs from {', '.join(str(r) for r in runs)})")
    t.add_column("figure")
    t.add_column("status")
    for name, result in drawn.items():
        t.add_row(name, f"[yellow]skipped:[/] {result}" if isinstance(result, str) else f"[green]written[/] ({len(result)} files)")
    console.print(t)
