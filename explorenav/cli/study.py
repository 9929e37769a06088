"""`explorenav study`: the whole reproduction as one resumable plan."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.table import Table

from explorenav.cli.common import console, progress_console

study_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="The whole reproduction as one resumable plan of jobs: see what it costs, then run it here or on Ray.")


STUDY_HELP = "study file (YAML; the paper's: recipes/study/paper.yaml)"


@study_app.command("plan")
def study_plan(study: Path = typer.Argument(..., metavar="STUDY", help=STUDY_HELP), as_json: bool = typer.Option(False, "--json", help="print JSON")) -> None:
    """Every job with its state (done, running, ready, waiting, stale, blocked), its command and what the rest costs."""
    from explorenav.study.runner import plan, plan_json
    from explorenav.study.spec import load_study

    spec = load_study(study)
    report = plan_json(plan(spec))
    if as_json:
        print(json.dumps(report, indent=1))
        return
    colour = {"done": "green", "running": "cyan", "ready": "yellow", "waiting": "white", "stale": "magenta", "blocked": "red", "not needed": "dim"}
    t = Table(title=f"study {spec.name} ({study})")
    for col in ("job", "state", "detail", "CPUs", "CPU h left"):
        t.add_column(col, overflow="fold")
    for j in report["jobs"]:
        hours = "–" if j["state"] in ("done", "not needed") else ("unmeasured" if j["cpu_hours"] is None else f"{j['cpu_hours']:.2f}")
        t.add_row(j["id"], f"[{colour[j['state']]}]{j['state']}[/]", j["detail"], str(j["cpus"]), hours)
    console.print(t)
    r = report["remaining"]
    counts = ", ".join(f"{n} {k}" for k, n in report["counts"].items())
    console.print(f"{counts}. Left: {r['jobs']} jobs, {r['cpu_hours']:.1f} CPU hours measured ({r['wall_hours_one_at_a_time']:.1f} h one job at a time)"
                  + (f"; {len(r['jobs_without_estimate'])} jobs never measured: {', '.join(r['jobs_without_estimate'])}" if r["jobs_without_estimate"] else ""),
                  highlight=False)  # fmt: skip


@study_app.command("run")
def study_run(
    study: Path = typer.Argument(..., metavar="STUDY", help=STUDY_HELP),
    jobs: Optional[int] = typer.Option(None, help="jobs at once [default: 1 here; on Ray, what the cluster's CPUs allow]"),
    ray: Optional[str] = typer.Option(None, help="run each job as a Ray task: local (start Ray on this machine, bound to 127.0.0.1) or a cluster ADDRESS (host:port)"),
    only: list[str] = typer.Option([], help="run only this job, folder of jobs or pattern (noise/frontier, train/il_rl_rgb, coverage/il_rl_*); repeatable"),
    as_json: bool = typer.Option(False, "--json", help="print the outcome as JSON"),
) -> None:
    """Run what is not done, in dependency order; resumes after a kill; a failed job stops only the jobs that need it."""
    from explorenav.study.runner import run
    from explorenav.study.spec import load_study

    spec = load_study(study)
    say = lambda line: progress_console.print(line, highlight=False, markup=False, soft_wrap=True)  # noqa: E731
    outcome = run(spec, jobs, ray, say=say, only=tuple(only))
    if as_json:
        print(json.dumps(outcome, indent=1))
    else:
        console.print(f"study {spec.name}: {len(outcome['ran'])} ran, {len(outcome['failed'])} failed, {len(outcome['skipped'])} not run; "
                      f"{outcome['done']} of {outcome['jobs']} done", highlight=False)  # fmt: skip
        for jid, why in outcome["skipped"].items():
            console.print(f"  not run: {jid} ({why})", highlight=False, markup=False)
    if outcome["failed"]:
        raise typer.Exit(1)
