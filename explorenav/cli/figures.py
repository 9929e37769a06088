"""`explorenav figures`: every paper figure and the claims table."""

from __future__ import annotations

import tempfile
from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from explorenav.cli.common import check_out, console, progress_console
from explorenav.config import DEFAULT_HOUSE_ROOT
from explorenav.errors import ExploreNavError


def merged_results(roots: list[Path], into: Path) -> dict[str, str]:
    """One results tree for the figures from several roots: INTO/TASK/LABEL/summary.json links to the last root's
    summary of that TASK/LABEL, and stderr says where a later root's replaces an earlier's. Returns {link: summary}."""
    from explorenav.figures.inputs import DRAWN_TASKS

    chosen: dict[tuple[str, str], Path] = {}
    for root in roots:
        for summary in sorted(p for task in DRAWN_TASKS for p in (root / task).glob("*/summary.json")):
            key = (summary.parent.parent.name, summary.parent.name)
            if key in chosen:
                progress_console.print(f"{key[0]}/{key[1]}: drawn from {summary}, not {chosen[key]}", highlight=False, markup=False)
            chosen[key] = summary
    links = {}
    for (task, label), summary in chosen.items():
        link = into / task / label / "summary.json"
        link.parent.mkdir(parents=True, exist_ok=True)
        link.symlink_to(summary.resolve())
        links[str(link)] = str(summary)
    return links


def _unlinked(message: str, links: dict[str, str]) -> str:
    """`message` with every link of `merged_results` replaced by the summary it links to."""
    for link, summary in sorted(links.items(), key=lambda kv: -len(kv[0])):
        message = message.replace(link, summary)
    return message


def figures(
    results: list[Path] = typer.Option([Path("results")], help="results root (ROOT/TASK/AGENT/summary.json); repeatable, a later root's "
                                       "TASK/AGENT drawn instead of an earlier one's (said on stderr): --results results --results runs/quick_eval"),
    houses: Path = typer.Option(Path(DEFAULT_HOUSE_ROOT), help="house root with train/ and test/"),
    runs: list[Path] = typer.Option([Path("checkpoints"), Path("runs")], help="training run roots, searched for RUN/ppo/metrics.csv of finished PPO stages (the training curve); repeatable"),
    out: Path = typer.Option(Path("paper_figures"), help="output folder"),
    with_agents: list[str] = typer.Option([], "--with", metavar="LABEL", help="results label of another agent (yours: `eval --label`) to draw beside the paper's agents in the coverage and noise figures, not in their 'other agents' panel; repeatable"),
) -> None:
    """Regenerate every paper figure (PNG, PDF and CSV) from measured results."""
    from explorenav import locks
    from explorenav.figures.downstream import draw_downstream_figures
    from explorenav.figures.inputs import FIGURES_LOCK, INPUTS_FILE, figure_inputs
    from explorenav.figures.paper import check_inputs, draw_all
    from explorenav.io import write_json_atomic
    from explorenav.tasks.snapshots import snapshot_episode

    check_out(out, "folder")
    for root in results:
        if not root.is_dir():
            progress_console.print(f"no results folder at {root.resolve()}: only the figures that need none are drawn (give --results)", highlight=False)
    # one run at a time: two into one folder would mix their figures under one inputs.json
    with locks.folder_held(out, FIGURES_LOCK, f"figures folder {out}"):
        with tempfile.TemporaryDirectory(prefix="explorenav-results-") as tmp:
            # several roots: the figures read one tree of links, and inputs.json names the files linked to
            root, links = (results[0], {}) if len(results) == 1 else (Path(tmp), merged_results(results, Path(tmp)))
            try:
                check_inputs(root, with_agents)  # before the snapshot episode is played
                # read before anything is drawn: a damaged run meta.json stops here
                inputs = dict(sorted((links.get(path, path), sha) for path, sha in figure_inputs(root, houses, runs).items()))
                snapshots = snapshot_episode(houses)
                drawn = {**draw_all(root, houses, runs, out, tuple(with_agents), snapshots), **draw_downstream_figures(root, out)}
            except ExploreNavError as err:  # name the user's file, not its link in the temporary tree
                raise ExploreNavError(_unlinked(str(err), links)) from None
        write_json_atomic(out / INPUTS_FILE, inputs)  # last: what these figures were drawn from
    t = Table(title=f"figures → {out} (results from {', '.join(str(r) for r in results)}, training runs from {', '.join(str(r) for r in runs)})")
    t.add_column("figure")
    t.add_column("status")
    for name, result in drawn.items():
        wrote = ", ".join(escape(str(p.relative_to(out) if p.is_relative_to(out) else p)) for p in result) if not isinstance(result, str) else ""
        t.add_row(name, f"[yellow]skipped:[/] {escape(result)}" if isinstance(result, str) else f"[green]wrote[/] {wrote}")
    console.print(t)
    console.print(f"and {out / INPUTS_FILE}: the digest of every file they were drawn from", highlight=False, markup=False)
