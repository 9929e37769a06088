"""Commands do what they are told: options that do not apply are refused, help says what the command does."""

from __future__ import annotations

import json

import pytest
import typer
from typer.testing import CliRunner

from explorenav.cli import app
from explorenav.errors import ExploreNavError
from test_figures import fixture_results  # noqa: F401  (a fixture: results of every figure)

runner = CliRunner()


def _error(args: list) -> str:
    r = runner.invoke(app, [str(a) for a in args])
    assert isinstance(r.exception, ExploreNavError), r.output
    assert "\n" not in str(r.exception)
    return str(r.exception)


def _helps(group, path: tuple[str, ...] = ()):
    """(command path, its --help text) for every command of the CLI."""
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):  # a group (typer 0.29: not a click.Group)
            yield from _helps(cmd, (*path, name))
        else:
            yield (*path, name), runner.invoke(app, [*path, name, "--help"], terminal_width=100).output


@pytest.mark.parametrize("task", ["spl", "localization"])
@pytest.mark.parametrize("option", [["--steps", "200"], ["--runs", "1"]])
def test_downstream_tasks_refuse_steps_and_runs_before_any_work(task, option, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    msg = _error(["eval", "--task", task, "--agent", "random", *option])
    assert msg.startswith(f"{option[0]} apply to the coverage tasks, not --task {task}") and "1500 steps" in msg
    assert not any(tmp_path.iterdir())  # no query set, no results


def test_help_texts_name_every_baseline_and_no_missing_section():
    from explorenav.tasks.agents import baseline_names

    helps = dict(_helps(typer.main.get_command(app)))
    agent_help = " ".join(helps[("eval",)].split())
    assert all(name in agent_help for name in baseline_names()) and "frontier_tuned" in agent_help
    for path, text in helps.items():
        assert "<list[" not in text, path  # a repeatable option shows its element's type
        assert "see README" not in text and "every every_k" not in text, path
    assert "docs/slam.md" in agent_help
    stats = " ".join(helps[("houses", "stats")].split())
    assert "(mean, min, max)" in stats and "--json also gives each house's" in stats


def test_houses_stats_table_is_totals_and_json_has_each_house(tmp_path):
    from conftest import box_room, save, two_rooms

    save(box_room(), tmp_path)
    save(two_rooms(), tmp_path)
    table = runner.invoke(app, ["houses", "stats", str(tmp_path)], terminal_width=200).output
    assert "box" not in table and "two_rooms" not in table  # one row for the folder
    stats = json.loads(runner.invoke(app, ["houses", "stats", str(tmp_path), "--json"]).output)
    assert stats["count"] == 2 and set(stats["houses"]) == {"box", "two_rooms"}


def test_a_short_evaluation_names_the_checkpoint_it_has(bench_set):
    root, _ = bench_set
    args = ["eval", "--task", "coverage", "--agent", "straight", "--steps", "6", "--runs", "1", "--episodes", "1", "--workers", "1",
            "--episodes-file", root / "episodes.json", "--house-dir", root / "houses" / "test", "--out", root / "out", "--json"]  # fmt: skip
    r = runner.invoke(app, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    at = json.loads(r.stdout)["by_eta"]["0.00"]["at"]
    assert list(at) == ["6"] and at["6"] == json.loads(r.stdout)["by_eta"]["0.00"]["final"]


def test_study_plan_fits_80_columns_without_splitting_a_job_id():
    from explorenav.cli.study import plan_lines

    long_id = "localization_train/frontier_tuned/resnet18-random"
    detail = "needs " + ", ".join(f"localization_train/frontier_tuned/colour-layout-{k}" for k in range(4)) + " and 13 more"
    jobs = [{"id": long_id, "state": "waiting", "cpus": 12, "cpu_hours": None, "detail": detail},
            {"id": "figures", "state": "ready", "cpus": 1, "cpu_hours": 12.5, "detail": ""}]  # fmt: skip
    from rich.console import Console

    console = Console(width=80, color_system=None)
    with console.capture() as cap:
        for line in plan_lines(jobs, 80):
            console.print(line, highlight=False, soft_wrap=True)
    lines = cap.get().splitlines()
    assert max(map(len, lines)) <= 80 and len(lines) > 3  # the detail wraps onto lines of its own
    assert lines[1].startswith(long_id) and "unmeasured" in lines[1] and lines[-1].split()[:2] == ["figures", "ready"]
    text = " ".join(lines)
    assert all(f"colour-layout-{k}" in text for k in range(4))  # names wrap whole, between words


def test_study_plan_left_lists_only_what_is_not_done(tmp_path, monkeypatch):
    from rich.console import Console
    from test_study import _write_study

    import explorenav.cli.study as study_cli

    monkeypatch.chdir(tmp_path)
    _write_study(tmp_path)
    assert runner.invoke(app, ["houses", "generate", "--split", "test", "--count", "1"]).exit_code == 0
    monkeypatch.setattr(study_cli, "console", Console(width=80))
    full = runner.invoke(app, ["study", "plan", "study.yaml"]).output
    left = runner.invoke(app, ["study", "plan", "study.yaml", "--left"]).output
    assert "houses/test" in full and "houses/test" not in left and "houses/train" in left and "coverage/random" in left
    assert max(map(len, full.splitlines())) <= 80
    jobs = json.loads(runner.invoke(app, ["study", "plan", "study.yaml", "--left", "--json"]).output)["jobs"]
    assert jobs and all(j["state"] not in ("done", "not needed") for j in jobs) and "houses/test" not in {j["id"] for j in jobs}
    assert "command" in jobs[0]  # only --json has the command; the table's help does not promise it
    assert "its command" not in runner.invoke(app, ["study", "plan", "--help"]).output.split("Options:")[0]  # the docstring


def test_figures_list_what_they_wrote_and_take_several_results_roots(fixture_results, monkeypatch):
    import csv

    import explorenav.tasks.snapshots as snapshots
    from test_figures import STEPS, _coverage, _write

    root = fixture_results
    monkeypatch.setattr(snapshots, "SNAPSHOT_CHECKPOINT", root / "absent.pt")  # frontier snapshots: no torch, fast
    monkeypatch.setattr(snapshots, "SNAPSHOT_STEPS", STEPS)
    mine = root / "mine"
    _write(mine, "coverage", "random", _coverage(45.0, agent="random"))  # replaces the first root's random
    _write(mine, "coverage", "straight", _coverage(35.0, agent="straight"))  # one the first root lacks
    args = ["figures", "--results", root / "results", "--results", mine, "--houses", root / "houses", "--runs", root / "runs", "--out", root / "figs"]
    r = runner.invoke(app, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    assert "coverage_vs_time.png, coverage_vs_time.pdf, coverage_vs_time.csv" in r.stdout and "inputs.json" in r.stdout
    assert f"coverage/random: drawn from {mine / 'coverage/random/summary.json'}, not {root / 'results/coverage/random/summary.json'}" in r.stderr
    with open(root / "figs" / "coverage_vs_time.csv") as f:
        rows = list(csv.DictReader(f))
    assert {"straight", "random", "frontier_tuned"} <= {row["agent"] for row in rows}
    inputs = json.loads((root / "figs" / "inputs.json").read_text())
    assert str(mine / "coverage/random/summary.json") in inputs and str(root / "results/coverage/frontier_tuned/summary.json") in inputs
    assert str(root / "results/coverage/random/summary.json") not in inputs and not any("explorenav-results-" in k for k in inputs)
    broken = mine / "coverage/straight/summary.json"
    broken.write_text('{"agent": "straight", "broken')
    r = runner.invoke(app, [str(a) for a in args])
    assert r.exit_code != 0 and str(broken) in str(r.exception) and "explorenav-results-" not in str(r.exception)


def test_figures_refuse_a_folder_another_figures_run_is_writing(fixture_results):
    import socket
    import subprocess
    import time

    from explorenav.figures.inputs import FIGURES_LOCK

    out = fixture_results / "busy"
    out.mkdir()
    other = subprocess.Popen(["sleep", "60"])
    try:
        (out / FIGURES_LOCK).write_text(json.dumps({"pid": other.pid, "host": socket.gethostname(), "started": time.strftime("%Y")}))
        args = ["figures", "--results", fixture_results / "results", "--houses", fixture_results / "houses", "--out", out]
        r = runner.invoke(app, [str(a) for a in args])
        assert r.exit_code != 0 and f"figures folder {out} is in use by pid {other.pid}" in str(r.exception)
        assert sorted(p.name for p in out.iterdir()) == [FIGURES_LOCK]  # nothing drawn, the other run's lock kept
    finally:
        other.kill()
        other.wait()
    fresh, broken = fixture_results / "fresh", fixture_results / "broken/coverage/random/summary.json"
    broken.parent.mkdir(parents=True)
    broken.write_text("{")
    r = runner.invoke(app, ["figures", "--results", str(fixture_results / "broken"), "--houses", str(fixture_results / "houses"), "--out", str(fresh)])
    assert r.exit_code != 0 and not fresh.exists()  # a failed run leaves no folder behind
