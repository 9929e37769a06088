"""Evaluation results that stay true: one evaluation per results folder at a time, every episode read into a
summary checked to be its job's, another agent's file anywhere in a folder refused, damaged files rerun."""

from __future__ import annotations

import json
import os
import shutil
import signal

import pytest
from rich.console import Console
from typer.testing import CliRunner

import explorenav.tasks.evaluate as evaluate
from explorenav.cli import app
from explorenav.errors import ExploreNavError
from explorenav.tasks.evaluate import plan_jobs, run_jobs, summarise
from explorenav.tasks.results import EVAL_LOCK, agent_identity, check_results_owner

runner = CliRunner()
quiet = Console(quiet=True)


def _eval_args(root, out, *more: str) -> list[str]:
    return ["eval", "--task", "coverage", "--episodes-file", str(root / "episodes.json"), "--steps", "8", "--runs", "1", "--episodes", "2",
            "--workers", "1", "--out", str(out), *more]  # fmt: skip


def test_a_second_evaluation_into_a_running_ones_folder_is_refused(bench_set, monkeypatch):
    """The race of two evaluations into one folder: the second starts before the first has written an episode."""
    root, _ = bench_set
    out = root / "busy"
    real, second = evaluate.run_group, []

    def with_a_second_evaluation(group):
        if not second:
            second.append(None)  # once: the second's own episodes run unhindered
            second[0] = runner.invoke(app, _eval_args(root, out, "--agent", "straight", "--json"))
        return real(group)

    monkeypatch.setattr(evaluate, "run_group", with_a_second_evaluation)
    first = runner.invoke(app, _eval_args(root, out, "--agent", "random", "--json"))
    assert first.exit_code == 0, first.output
    err = second[0].exception
    assert isinstance(err, ExploreNavError) and f"results folder {out} is in use by pid {os.getpid()}" in str(err)
    assert json.loads(first.output[first.output.index("{") :])["agent"] == "random"
    assert [json.loads(p.read_text())["agent"] for p in sorted(out.glob("eta_*/run*/ep*.json"))] == ["random", "random"]
    assert not (out / EVAL_LOCK).exists()  # released when the run ends
    monkeypatch.setattr(evaluate, "run_group", real)
    assert runner.invoke(app, _eval_args(root, out, "--agent", "random")).exit_code == 0  # free again


def test_the_owner_check_reads_every_episode_file(bench_set):
    root, episodes = bench_set
    mine = plan_jobs("random", episodes[:2], root / "a", runs=1, steps=6, etas=(0.0,), door_mode="open")
    theirs = plan_jobs("straight", episodes[:2], root / "b", runs=1, steps=6, etas=(0.0,), door_mode="open")
    run_jobs(mine, 1, "x", quiet)
    run_jobs(theirs, 1, "x", quiet)
    shutil.copy(theirs[1].path, mine[1].path)  # the folder's second file is another agent's, its first is ours
    with pytest.raises(ExploreNavError, match="holds episodes of another agent") as err:
        check_results_owner(root / "a", agent_identity("random"))
    assert "ep001.json" in str(err.value) and "\n" not in str(err.value)
    before = os.stat(mine[1].path).st_mtime_ns
    with pytest.raises(ExploreNavError, match="holds episodes of another agent"):
        run_jobs(mine, 1, "x", quiet)  # not rerun over it either
    assert os.stat(mine[1].path).st_mtime_ns == before


def test_every_episode_read_into_a_summary_has_its_fingerprint_checked(bench_set):
    root, episodes = bench_set
    out = root / "fp"
    jobs = plan_jobs("random", episodes[:2], out, runs=2, steps=6, etas=(0.0,), door_mode="open")
    other_steps = plan_jobs("random", episodes[:2], root / "long", runs=1, steps=9, etas=(0.0,), door_mode="open")
    run_jobs(jobs, 1, "x", quiet)
    run_jobs(other_steps, 1, "x", quiet)
    shutil.rmtree(out / "parts")  # so that summarise reads the episode files
    cases = [(jobs[3].path, "was made by another job"),  # run 1's episode in run 0's place: same agent and steps
             (other_steps[1].path, "was made by another job"),  # 9 steps among 6 (was a traceback: inhomogeneous shape)
             (None, "unreadable episode file")]  # fmt: skip
    good = open(jobs[1].path, "rb").read()
    for source, message in cases:
        if source is None:
            open(jobs[1].path, "wb").write(good[:200])
        else:
            shutil.copy(source, jobs[1].path)
        with pytest.raises(ExploreNavError, match=message) as err:
            summarise(out, jobs, {})
        assert jobs[1].path in str(err.value) and "\n" not in str(err.value)
        assert not (out / "summary.json").exists()


def test_a_damaged_episode_file_under_a_current_summary_is_rerun(bench_set):
    root, _ = bench_set
    out = root / "cur"
    assert runner.invoke(app, _eval_args(root, out, "--agent", "random")).exit_code == 0
    ep = out / "eta_0.00" / "run0" / "ep001.json"
    good, summary = ep.read_bytes(), (out / "summary.json").read_bytes()
    ep.write_bytes(good[:300])  # truncated
    r = runner.invoke(app, _eval_args(root, out, "--agent", "random"))
    assert r.exit_code == 0, r.output
    assert "up to date" in r.output and "1 damaged episode file(s) rerun" in r.output
    assert ep.read_bytes() == good and (out / "summary.json").read_bytes() == summary
    (out / "eta_0.00" / "run0" / "ep000.json").unlink()  # a missing one stays missing: the summary holds it
    r = runner.invoke(app, _eval_args(root, out, "--agent", "random"))
    assert "nothing to run" in r.output and not (out / "eta_0.00" / "run0" / "ep000.json").exists()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_evaluation_ends_at_once_and_keeps_its_finished_episodes(bench_set, signum):
    """SIGINT or SIGTERM to the parent alone: its workers end within seconds (the queued episodes are not run),
    the finished episode files stay for the resume, and the last line counts them."""
    import io
    import multiprocessing
    import threading
    import time

    root, episodes = bench_set
    jobs = plan_jobs("random", episodes, root / "int", runs=1, steps=150, etas=(0.0,), door_mode="open")
    sent = []

    def interrupt_after_the_first_episode() -> None:
        while not any(os.path.exists(j.path) for j in jobs):
            time.sleep(0.02)
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signum)

    def unhandled(*_) -> None:
        raise RuntimeError("the signal reached the test: run_jobs did not handle it")  # not the whole test session killed

    threading.Thread(target=interrupt_after_the_first_episode, daemon=True).start()
    text, before = io.StringIO(), signal.signal(signal.SIGTERM, unhandled)
    # Python's own SIGINT handler, even where the suite was started in the background (a shell's `&` ignores SIGINT)
    before_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_jobs(jobs, 2, "x", Console(file=text, width=200))
    finally:
        signal.signal(signal.SIGTERM, before)
        signal.signal(signal.SIGINT, before_int)
    assert time.perf_counter() - sent[0] < 5
    assert not multiprocessing.active_children()  # the workers are gone
    kept = sum(os.path.exists(j.path) for j in jobs)
    assert 1 <= kept < len(jobs)  # the queued episodes did not run
    assert text.getvalue().splitlines()[-1].startswith(f"interrupted: {kept}/{len(jobs)} episodes finished and kept")
    assert sorted(j.status() for j in jobs) == ["done"] * kept + ["missing"] * (len(jobs) - kept)  # what a resume runs


@pytest.mark.parametrize("broken", ["weights of another model", "bad model_config"])
def test_a_checkpoint_that_cannot_build_its_policy_is_refused_before_any_episode(bench_set, broken):
    """Checked in the process that plans the jobs: no progress line, no results folder, one line naming the file."""
    from explorenav.learn.checkpoint import save_checkpoint
    from explorenav.learn.policy import PolicyNet
    from explorenav.learn.recipe import ModelConfig

    root, _ = bench_set
    cfg = ModelConfig(variant="map", encoder="small")
    config = ModelConfig(variant="map_rgb", encoder="small").model_dump(mode="json") if broken.startswith("weights") else {"variant": "bogus"}
    path = root / "bad.pt"
    save_checkpoint(path, {"stage": "ppo", "model_config": config, "rgb_size": 80, "model": PolicyNet(cfg, load_pretrained=False).state_dict()})
    out = root / "bad"
    r = runner.invoke(app, _eval_args(root, out, "--agent", str(path)))
    message = "weights do not fit its model_config" if broken.startswith("weights") else "bad model_config"
    assert isinstance(r.exception, ExploreNavError) and message in str(r.exception) and str(path) in str(r.exception)
    assert "episodes" not in r.output and not out.exists()


def test_a_folder_holding_only_another_agents_summary_is_refused(bench_set):
    """A fresh clone ships summaries without their episode files: another agent must not overwrite one."""
    root, episodes = bench_set
    out = root / "shipped"
    jobs = plan_jobs("random", episodes[:2], out, runs=1, steps=6, etas=(0.0,), door_mode="open")
    run_jobs(jobs, 1, "x", quiet)
    summary = summarise(out, jobs, {"agent": "random"})
    assert summary["agent_identity"] == agent_identity("random")
    shutil.rmtree(out / "eta_0.00")  # what a clone holds: the summary alone
    before = (out / "summary.json").read_bytes()
    with pytest.raises(ExploreNavError, match="holds the summary of another agent"):
        check_results_owner(out, agent_identity("straight"))
    check_results_owner(out, agent_identity("random"))  # its own agent may rerun into it
    assert (out / "summary.json").read_bytes() == before


@pytest.mark.parametrize("damage", [b"[1, 2]", b'"a string"', b"\xff\xfe\x00\x01"], ids=["JSON array", "JSON string", "not text"])
def test_a_result_file_that_is_not_a_json_object_is_made_again(bench_set, damage):
    """An episode, part or summary file that parses to another JSON value, or is not text, counts as not
    made (its job reruns), never a traceback."""
    from explorenav.tasks.downstream.house_jobs import result_matches
    from explorenav.io import write_json_atomic
    from explorenav.tasks.results import current_part, part_from_episodes, part_path, summary_is_current

    root, episodes = bench_set
    out = root / "hostile"
    jobs = plan_jobs("random", episodes[:2], out, runs=1, steps=6, etas=(0.0,), door_mode="open")
    run_jobs(jobs, 1, "x", quiet)
    summarise(out, jobs, {"agent": "random"})
    write_json_atomic(part_path(jobs[0]), part_from_episodes(jobs))  # as a killed evaluation leaves a finished pass
    assert summary_is_current(out, jobs) and current_part(jobs) is not None and result_matches(jobs[0].path)
    for path in (jobs[0].path, part_path(jobs[0]), out / "summary.json"):
        open(path, "wb").write(damage)
    assert jobs[0].status() == "unreadable" and current_part(jobs) is None and not summary_is_current(out, jobs)
    assert not result_matches(jobs[0].path)
    check_results_owner(out, agent_identity("random"))  # the damaged summary names no owner; ep001 still does
    assert run_jobs(jobs, 1, "x", quiet) == {"unreadable": 1}  # rerun, and made again
    assert json.loads(open(jobs[0].path).read())["fingerprint"]["steps"] == 6
