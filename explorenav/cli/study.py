"""`explorenav study`: the whole reproduction as one resumable plan."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from explorenav.cli.common import console, fail, progress_console

study_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="The whole reproduction as one resumable plan of jobs: see what it costs, then run it here or on Ray.")


STUDY_HELP = "study file (YAML; the paper's: recipes/study/paper.yaml)"


STATE_COLOUR = {"done": "green", "running": "cyan", "ready": "yellow", "waiting": "white", "stale": "magenta", "blocked": "red", "not needed": "dim"}
FINISHED = ("done", "not needed")  # what `study plan --left` leaves out


def plan_lines(jobs: list[dict], width: int) -> list[str]:
    """`study plan`'s table as rich markup lines no wider than `width` (where the job ids fit): job, state, CPUs,
    CPU hours left, and each job's detail on the line below, wrapped between words so no job id is split."""
    import textwrap

    from rich.markup import escape

    def hours(j: dict) -> str:
        return "–" if j["state"] in FINISHED else ("unmeasured" if j["cpu_hours"] is None else f"{j['cpu_hours']:.2f}")

    rows = [("job", "state", "CPUs", "CPU h left"), *((j["id"], j["state"], str(j["cpus"]), hours(j)) for j in jobs)]
    w = [max(len(r[k]) for r in rows) for k in range(4)]
    lines = ["[bold]" + escape(f"{'job':<{w[0]}}  {'state':<{w[1]}}  {'CPUs':>{w[2]}}  {'CPU h left':>{w[3]}}") + "[/]"]
    for j, (jid, state, cpus, left) in zip(jobs, rows[1:]):
        lines.append(f"{escape(jid):<{w[0]}}  [{STATE_COLOUR[state]}]{state:<{w[1]}}[/]  {cpus:>{w[2]}}  {left:>{w[3]}}")
        wrapped = textwrap.wrap(j["detail"], max(20, width - 4), break_long_words=False, break_on_hyphens=False)
        lines += [f"    [dim]{escape(part)}[/]" for part in wrapped]
    return lines


@study_app.command("plan")
def study_plan(
    study: Path = typer.Argument(..., metavar="STUDY", help=STUDY_HELP),
    left: bool = typer.Option(False, "--left", help="list only the jobs not finished (neither done nor not needed)"),
    as_json: bool = typer.Option(False, "--json", help="print JSON (each job also with its command, dependencies and hours)"),
) -> None:
    """Every job with its state (done, running, ready, waiting, stale, blocked, not needed), what is left of it, and what the rest costs."""
    from explorenav.study.runner import plan, plan_json
    from explorenav.study.spec import load_study

    spec = load_study(study)
    report = plan_json(plan(spec))
    if left:
        report["jobs"] = [j for j in report["jobs"] if j["state"] not in FINISHED]
    if as_json:
        print(json.dumps(report, indent=1))
        return
    console.print(f"study {spec.name} ({study})" + (": the jobs not finished" if left else ""), highlight=False, markup=False)
    for line in plan_lines(report["jobs"], console.width):
        console.print(line, highlight=False, soft_wrap=True)  # already fitted to the width: rich must not fold a job id
    r = report["remaining"]
    counts = ", ".join(f"{n} {k}" for k, n in report["counts"].items())
    console.print(f"{counts}. Left: {r['jobs']} jobs, {r['cpu_hours']:.1f} CPU hours measured ({r['wall_hours_one_at_a_time']:.1f} h one job at a time)"
                  + (f"; {len(r['jobs_without_estimate'])} jobs never measured: {', '.join(r['jobs_without_estimate'])}" if r["jobs_without_estimate"] else "")
                  + (f"; {len(r['results_on_disk'])} of these have results on disk that are checked, not rerun, once their houses exist"
                     " (`explorenav study run` generates them in seconds first)" if r["results_on_disk"] else ""),
                  highlight=False)  # fmt: skip


@study_app.command("run")
def study_run(
    study: Path = typer.Argument(..., metavar="STUDY", help=STUDY_HELP),
    jobs: Optional[int] = typer.Option(None, help="jobs at once [default: 1 here; on Ray, what the cluster's CPUs allow]"),
    ray: Optional[str] = typer.Option(None, help="run each job as a Ray task: local (start Ray on this machine, bound to 127.0.0.1) or a cluster ADDRESS (host:port)"),
    only: list[str] = typer.Option([], help="run only this job, folder of jobs or pattern (noise/frontier, train/il_rl_rgb, coverage/il_rl_*); repeatable"),
    with_deps: bool = typer.Option(False, "--with-deps", help="with --only: also run the jobs the chosen ones need that are not done"),
    as_json: bool = typer.Option(False, "--json", help="print the outcome as JSON"),
) -> None:
    """Run what is not done, in dependency order; resumes after a kill; a failed job stops only the jobs that need it."""
    from explorenav.study.runner import run
    from explorenav.study.spec import load_study

    if with_deps and not only:
        fail("--with-deps needs --only: without it every job not done runs already")
    spec = load_study(study)
    say = lambda line: progress_console.print(line, highlight=False, markup=False, soft_wrap=True)  # noqa: E731
    outcome = run(spec, jobs, ray, say=say, only=tuple(only), with_deps=with_deps)
    if as_json:
        print(json.dumps(outcome, indent=1))
    else:
        console.print(f"study {spec.name}: {len(outcome['ran'])} ran, {len(outcome['failed'])} failed, {len(outcome['skipped'])} not run; "
                      f"{outcome['done']} of {outcome['jobs']} done", highlight=False)  # fmt: skip
        for jid, why in outcome["skipped"].items():
            console.print(f"  not run: {jid} ({why})", highlight=False, markup=False)
    if outcome["failed"]:
        raise typer.Exit(1)
