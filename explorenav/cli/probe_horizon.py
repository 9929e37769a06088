"""`explorenav probe horizon`: where an explorer's coverage stops growing over an episode, and why
(explorenav.analysis.horizon), registered on the `probe` group."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from explorenav.cli.common import check_out, console, fail, report_out
from explorenav.cli.probe import probe_app


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def _q(q: dict) -> str:
    return f"{q['median']:g} [{q['q25']:g}–{q['q75']:g}]"


def print_report(report: dict) -> None:
    for ag in report["agents"]:
        t = Table(title=f"{ag['results']} ({ag['agent']}): {ag['episodes']} episodes in {ag['houses']} houses × {ag['steps']} steps, "
                        f"windows of {report['window_steps']} steps, means over episodes")  # fmt: skip
        cols = ("steps", "cov gain m²", "cov % final", "dist m", "bumps", "rooms in", "start room %", "seen rooms %",
                "new rooms %", "room returns %", f"cell seen % ({report['cell_m']:g} m)", "cell returns %", "new cells")  # fmt: skip
        for col in cols:
            t.add_column(col, justify="right")
        for w in ag["windows"]:
            t.add_row(f"{w['start'] + 1}–{w['end']}", f"{w['coverage_gain_m2']:.2f}", _pct(w["coverage_share_of_final"]), f"{w['distance_m']:.1f}",
                      f"{w['collisions']:.1f}", f"{w['rooms_entered']:.2f}", _pct(w["start_room_share"]), _pct(w["seen_room_share"]),
                      _pct(w["new_room_share"]), _pct(w["room_return_share"]), _pct(w["cell_seen_share"]), _pct(w["cell_return_share"]),
                      f"{w['new_cells']:.1f}")  # fmt: skip
        console.print(t)
        reach = ag["step_to_share_of_final"]
        console.print(
            f"  final coverage {ag['final_coverage_m2']['mean']:.1f} m² (median [quartiles] {_q(ag['final_coverage_m2'])}); "
            f"step to 50% of it {_q(reach['50'])}, to 90% {_q(reach['90'])}\n"
            f"  rooms entered by step {ag['steps']}: {ag['rooms_entered']['mean']:.2f} of {ag['rooms_in_house_mean']:.2f}; never entered "
            f"{_pct(ag['rooms_never_entered_share']['mean'])}% of the rooms ({_pct(ag['rooms_never_entered_area_share']['mean'])}% of their "
            f"area); every room entered in {ag['episodes_every_room_entered']} episodes; {_pct(ag['start_room_share'])}% of all steps in "
            f"the start room",
            highlight=False,
            markup=False,
        )  # fmt: skip
    agents = report["agents"]
    houses = sorted(set.intersection(*(set(a["per_house"]) for a in agents))) if len(agents) > 1 else []
    if houses:
        half = agents[0]["steps"] // 2
        t = Table(title="per house (means over its starts): final coverage m² / gain after step "
                        f"{half} m² / rooms never entered %, each agent in turn")  # fmt: skip
        t.add_column("house")
        t.add_column("rooms", justify="right")
        for a in agents:
            t.add_column(Path(a["results"]).name, justify="right")
        for h in houses:
            cells = []
            for a in agents:
                p = a["per_house"][h]
                gain = next((v for k, v in p.items() if k.startswith("coverage_gain_after_")), float("nan"))
                cells.append(f"{p['final_coverage_m2']:.1f} / {gain:.1f} / {_pct(p['rooms_never_entered_share'])}")
            t.add_row(h, str(agents[0]["per_house"][h]["rooms"]), *cells)
        console.print(t)


@probe_app.command("horizon")
def horizon_cmd(
    results: list[Path] = typer.Argument(..., metavar="RESULTS_DIR...", help="evaluation results folders (explorenav eval --out), one per agent"),
    house_dir: Path = typer.Option(Path("data/houses"), help="houses root: each episode's house is HOUSE_DIR/ID.json or HOUSE_DIR/*/ID.json, the one its fingerprint names"),
    window: int = typer.Option(100, help="steps per window"),
    cell_m: float = typer.Option(0.5, help="grid cell of the fine revisit measure, m"),
    eta: float = typer.Option(0.0, help="noise level whose episodes are read (the folder's eta_ETA/)"),
    run: Optional[list[int]] = typer.Option(None, metavar="N", help="read only run N's episodes (eta_ETA/runN/), repeatable, so that folders "
                                                                     "with different numbers of runs are read alike [default: every run]"),
    out: Optional[Path] = typer.Option(None, help="also write the report to this JSON file"),
    plot: Optional[Path] = typer.Option(None, help="also draw the paths and coverage curves of --plot-episode into this folder "
                                                   "(horizon_trajectories.png, .pdf, .csv)"),
    plot_episode: Optional[list[int]] = typer.Option(None, help="benchmark episode index to draw (run 0), repeatable [default: 0, 5, 10: "
                                                                "the first start of three houses]"),
    mark_step: int = typer.Option(500, help="step marked on the paths and curves (the paper's training horizon); 0: none"),
    json_: bool = typer.Option(False, "--json", help="print only the JSON report on stdout"),
) -> None:
    """Coverage, distance, bumps, rooms entered, start-room share and revisits per window of steps, from rollouts' episode files."""
    from explorenav.analysis.horizon import horizon_report, load_episodes

    if window < 1:
        fail(f"--window must be at least 1 step, got {window}")
    if not cell_m > 0:
        fail(f"--cell-m must be positive, got {cell_m}")
    if mark_step < 0:
        fail(f"--mark-step must be 0 (none) or a step, got {mark_step}")
    if any(r < 0 for r in run or ()):
        fail(f"--run must be a run number (0, 1, ...), got {min(run)}")
    if plot_episode and plot is None:
        fail("--plot-episode needs --plot DIR")
    check_out(out, "file")
    check_out(plot, "folder", "--plot")
    runs = tuple(sorted(set(run or ())))
    report = horizon_report(results, house_dir, window, cell_m, eta, runs)  # bad input fails here, before anything is written
    if plot is not None:
        from explorenav.figures.trajectories import trajectories_figure

        all_eps = [load_episodes(f, eta, runs) for f in results]
        written = trajectories_figure(all_eps, [Path(f).name for f in results], house_dir, list(plot_episode or (0, 5, 10)), plot,
                                      mark_step or None)  # fmt: skip
        if not json_:
            console.print(f"wrote {', '.join(map(str, written))}", highlight=False)
    if report_out(report, out, json_, indent=1):
        return
    print_report(report)
