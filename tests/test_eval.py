"""The coverage evaluation harness and the figures drawn from its results."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from conftest import assert_figure_files, save, two_rooms
from typer.testing import CliRunner

from explorenav.cli import app
from explorenav.errors import ExploreNavError
from explorenav.tasks.episodes import load_episode_set
from explorenav.tasks.evaluate import plan_jobs, run_jobs, summarise

runner = CliRunner()


def test_episode_set_is_fixed_and_checked(bench_set):
    root, episodes = bench_set
    assert len(episodes) == 10  # 2 houses x 5 starts
    assert load_episode_set(root / "episodes.json") == episodes
    # a changed house invalidates the set instead of silently changing the benchmark
    path = episodes[0]["house_file"]
    with open(path, "a") as f:
        f.write(" ")
    with pytest.raises(ExploreNavError, match="changed since the episode set was made"):
        load_episode_set(root / "episodes.json")


@pytest.mark.parametrize("edit,message", [
    (lambda d: d["episodes"][1].__setitem__("index", 0), r"episodes\[1\] has index 0, not a distinct episode index"),
    (lambda d: d["episodes"][0].__setitem__("start_pose", [1.0, 2.0]), "episode 0 has start_pose"),
    (lambda d: d["episodes"][0].__setitem__("start_pose", [1.0, "x", 0.0]), "episode 0 has start_pose"),
    (lambda d: d["episodes"][2].pop("house_file"), r"episodes\[2\] lacks its house_file"),
    (lambda d: d.__setitem__("episodes", []), "no episodes in the episode set"),
], ids=["index-repeated", "pose-short", "pose-text", "no-house", "empty"])
def test_an_edited_episode_set_is_refused_in_one_line(bench_set, tmp_path, edit, message):
    root, _ = bench_set
    data = json.loads((root / "episodes.json").read_text())
    edit(data)
    (tmp_path / "edited.json").write_text(json.dumps(data))
    with pytest.raises(ExploreNavError, match=message) as err:
        load_episode_set(tmp_path / "edited.json")
    assert "\n" not in str(err.value)


def test_results_resume_after_interruption(bench_set):
    from rich.console import Console

    root, episodes = bench_set
    out = root / "res"
    jobs = plan_jobs("random", episodes[:4], out, runs=2, steps=15, etas=(0.0,), door_mode="open")
    console = Console(quiet=True)
    assert sum(run_jobs(jobs[:5], 1, "x", console).values()) == 5  # "killed" after 5 of 8
    stamps = {j.path: os.stat(j.path).st_mtime_ns for j in jobs[:5]}
    assert sum(run_jobs(jobs, 1, "x", console).values()) == 3  # only the missing ones run
    assert all(os.stat(p).st_mtime_ns == t for p, t in stamps.items())
    summary = summarise(out, jobs, {"task": "coverage", "agent": "random"})
    ep = json.loads(open(jobs[0].path).read())
    assert len(ep["true_coverage_m2"]) == 16 and len(ep["trajectory"]) == 16
    assert summary["episodes"] == 4 and summary["runs"] == 2
    f = summary["by_eta"]["0.00"]["final"]
    assert f["min"] <= f["mean"] <= f["max"] and f["mean"] > 0


def test_eval_cli_and_figures(bench_set):
    root, _ = bench_set
    base = ["--episodes-file", str(root / "episodes.json"), "--steps", "12", "--runs", "1", "--episodes", "2", "--workers", "1"]
    for task, agent in (("coverage", "random"), ("affordance", "random")):
        r = runner.invoke(app, ["eval", "--task", task, "--agent", agent, "--out", str(root / "results" / task / agent), *base])
        assert r.exit_code == 0, r.output
    r = runner.invoke(app, ["eval", "--task", "noise", "--agent", "random", "--noise", "0,0.1", "--out", str(root / "results" / "noise" / "random"), "--json", *base])
    summary = json.loads(r.output[r.output.index("{") :])
    assert set(summary["by_eta"]) == {"0.00", "0.10"}
    out = root / "figs"
    r = runner.invoke(app, ["figures", "--results", str(root / "results"), "--houses", str(root / "houses"), "--runs", str(root / "runs"), "--out", str(out)])
    assert r.exit_code == 0, r.output
    for name in ("coverage_vs_time", "coverage_vs_noise", "affordance_mismatch"):
        rows = assert_figure_files(out, name)
        if name != "affordance_mismatch":  # that one draws the paper's affordance agents only
            assert "random" in {r["agent"] for r in rows}, name  # the agent evaluated above is drawn
    assert "skipped" in r.output  # house layouts need 3+3 houses: named, not faked


def test_eval_on_training_houses_has_its_own_episode_set_and_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    train = tmp_path / "data/houses/train"
    train.mkdir(parents=True)
    save(two_rooms(), train)
    r = runner.invoke(app, ["eval", "--task", "coverage", "--split", "train", "--agent", "random", "--steps", "8", "--runs", "1", "--episodes", "2",
                            "--workers", "1", "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    assert json.loads(r.output[r.output.index("{") :])["episodes"] == 2
    assert (tmp_path / "results/coverage_train/random/summary.json").is_file() and not (tmp_path / "results/coverage").exists()
    made = load_episode_set(tmp_path / "data/episodes/train_coverage.json")
    assert {Path(e["house_file"]).parent for e in made} == {Path("data/houses/train")} and not (tmp_path / "data/episodes/test_coverage.json").exists()


@pytest.mark.parametrize(
    "args,message",
    [
        (["--agent", "nobody"], "unknown agent 'nobody'"),
        (["--task", "noise", "--noise", "0,abc"], "'abc' is not a number"),
        (["--task", "noise", "--noise", "0,2"], "outside [0, 1]"),
        (["--noise", "0.1"], "--noise applies to --task noise only"),
        (["--steps", "0"], "--steps must be at least 1"),
        (["--split", "val"], "--split must be test or train, got 'val'"),
        (["--split", "train", "--episodes-file", "mine.json"], "--split train uses the training houses' episode set"),
    ],
)
def test_eval_bad_arguments(args, message, tmp_path):
    full = ["eval", "--task", "coverage", "--agent", "random", "--out", str(tmp_path / "r")]
    for i in range(0, len(args), 2):
        if args[i] in full:
            full[full.index(args[i]) + 1] = args[i + 1]
        else:
            full += args[i : i + 2]
    r = runner.invoke(app, full)
    assert isinstance(r.exception, ExploreNavError) and message in str(r.exception)
    assert not (tmp_path / "r").exists()


def test_training_curve_from_metrics(tmp_path, monkeypatch):
    import explorenav.figures.training as training

    monkeypatch.setattr(training, "TRAINING_CURVE_WINDOW_EPISODES", 8)  # 2 iterations of 4 episodes
    def run(folder, metrics: str, status: str = "done"):
        (folder / "ppo").mkdir(parents=True)
        (folder / "ppo" / "metrics.csv").write_text("iteration,steps,episodes,true_coverage_m2\n" + metrics)
        (folder / "meta.json").write_text(json.dumps({"stages": {"ppo": {"status": status}}}))
        (folder / "recipe.resolved.yaml").write_text("model: {}\nstages: [{kind: ppo, init: scratch}]\n")

    run(tmp_path / "runs" / "cpu" / "il_rl_map_rgb", "1,2000,4,20.0\n2,4000,8,24.0\n3,6000,12,28.0\n")
    run(tmp_path / "checkpoints" / "rl_map", "1,2000,4,10.0\n")
    run(tmp_path / "checkpoints" / "rl_rgb", "1,2000,4,15.0\n", status="running")  # still training: not drawn
    training_curves = training.training_curves
    paths = training_curves([tmp_path / "runs", tmp_path / "checkpoints"], tmp_path / "figs")  # several roots, as `figures --runs`
    assert {p.suffix for p in paths} == {".png", ".pdf", ".csv"}
    rows = (tmp_path / "figs" / "training_curve.csv").read_text().splitlines()
    # panel by panel: IL+RL, then RL only
    assert rows[1:] == ["cpu/il_rl_map_rgb,2000,20.0,20.0", "cpu/il_rl_map_rgb,4000,24.0,22.0", "cpu/il_rl_map_rgb,6000,28.0,26.0", "rl_map,2000,10.0,10.0"]
    assert "no finished PPO stage" in training_curves(tmp_path / "nothing", tmp_path / "figs")
    from explorenav.figures.inputs import figure_inputs

    assert not any("rl_rgb" in p for p in figure_inputs(tmp_path / "results", tmp_path / "houses", [tmp_path / "checkpoints"]))


def test_episodes_are_reused_only_by_the_job_that_made_them(bench_set):
    """Fingerprints: other steps or a truncated file rerun the episode; another agent's folder is refused."""
    from rich.console import Console

    from explorenav.tasks.results import agent_identity, check_results_owner

    root, episodes = bench_set
    out = root / "fp"
    console = Console(quiet=True)
    jobs = plan_jobs("random", episodes[:2], out, runs=1, steps=10, etas=(0.0,), door_mode="open")
    assert run_jobs(jobs, 1, "x", console) == {"missing": 2}
    assert run_jobs(jobs, 1, "x", console) == {}
    longer = plan_jobs("random", episodes[:2], out, runs=1, steps=14, etas=(0.0,), door_mode="open")
    assert run_jobs(longer, 1, "x", console) == {"stale": 2}  # was an IndexError in summarise
    assert summarise(out, longer, {})["steps"] == 14
    Path(longer[1].path).write_text('{"house_id": "test_0')  # truncated by a kill
    assert run_jobs(longer, 1, "x", console) == {"unreadable": 1}
    assert json.loads(Path(longer[1].path).read_text())["fingerprint"]["steps"] == 14
    check_results_owner(out, agent_identity("random"))
    with pytest.raises(ExploreNavError, match="holds episodes of another agent") as err:
        check_results_owner(out, agent_identity("frontier"))
    assert "\n" not in str(err.value)


def test_eval_cli_refuses_to_mix_agents_in_one_folder(bench_set):
    root, _ = bench_set
    base = ["--episodes-file", str(root / "episodes.json"), "--steps", "8", "--runs", "1", "--episodes", "1", "--workers", "1", "--out", str(root / "mix")]
    assert runner.invoke(app, ["eval", "--task", "coverage", "--agent", "random", *base]).exit_code == 0
    r = runner.invoke(app, ["eval", "--task", "coverage", "--agent", "frontier", *base])
    assert isinstance(r.exception, ExploreNavError) and "holds episodes of another agent" in str(r.exception)


def test_noise_sweep_takes_eta_zero_from_the_coverage_results(bench_set):
    """A noise sweep's eta = 0 episodes are the coverage task's: taken from its current summary, and
    byte-identical when the sweep has to run them itself."""
    import shutil

    root, _ = bench_set
    cov, noise = root / "results" / "coverage" / "random", root / "results" / "noise" / "random"
    base = ["--episodes-file", str(root / "episodes.json"), "--steps", "10", "--runs", "1", "--episodes", "2", "--workers", "1"]
    assert runner.invoke(app, ["eval", "--task", "coverage", "--agent", "random", "--out", str(cov), *base]).exit_code == 0
    r = runner.invoke(app, ["eval", "--task", "noise", "--agent", "random", "--noise", "0,0.1", "--out", str(noise), "--json", *base])
    row = json.loads(r.output[r.output.index("{") :])["by_eta"]["0.00"]
    assert not (noise / "eta_0.00").exists() and len(list((noise / "eta_0.10" / "run0").glob("ep*.json"))) == 2
    assert row.pop("source") == str(cov / "summary.json")
    assert row == {k: v for k, v in json.loads((cov / "summary.json").read_text())["by_eta"]["0.00"].items() if k != "curve"}
    (cov / "summary.json").unlink()  # no current coverage results: the sweep runs eta = 0 itself
    shutil.rmtree(noise)
    assert runner.invoke(app, ["eval", "--task", "noise", "--agent", "random", "--noise", "0,0.1", "--out", str(noise), *base]).exit_code == 0
    for ep in sorted((cov / "eta_0.00" / "run0").glob("ep*.json")):
        assert (noise / "eta_0.00" / "run0" / ep.name).read_bytes() == ep.read_bytes()


def test_a_finished_pass_carries_over_without_its_episode_files(bench_set, monkeypatch):
    """OUT/parts/: each finished (eta, run) pass leaves a small aggregate, so a sweep stopped between passes
    resumes on a fresh checkout (no episode files) with only the passes left, and sums up the same."""
    import shutil

    from rich.console import Console

    import explorenav.tasks.evaluate as evaluate

    root, episodes = bench_set
    console = Console(quiet=True)
    a, b = root / "a", root / "b"
    jobs = plan_jobs("random", episodes[:3], a, runs=2, steps=12, etas=(0.0, 0.1), door_mode="open", task="noise")
    real, calls = evaluate.run_group, []

    def killed_after_four(group):
        if len(calls) == 4:
            raise KeyboardInterrupt
        calls.append(group)
        return real(group)

    monkeypatch.setattr(evaluate, "run_group", killed_after_four)
    with pytest.raises(KeyboardInterrupt):  # stopped after the first pass and one episode
        run_jobs(jobs, 1, "x", console)
    monkeypatch.setattr(evaluate, "run_group", real)
    assert sorted(p.name for p in (a / "parts").iterdir()) == ["eta_0.00_run0.json"]
    for d in a.glob("eta_*"):
        shutil.rmtree(d)  # a fresh checkout: committed parts, no episode files
    assert run_jobs(jobs, 1, "x", console) == {"missing": 9}
    assert len(list((a / "parts").iterdir())) == 4
    whole = plan_jobs("random", episodes[:3], b, runs=2, steps=12, etas=(0.0, 0.1), door_mode="open", task="noise")
    run_jobs(whole, 1, "x", console)
    assert summarise(a, jobs, {}) == summarise(b, whole, {})
    assert not (a / "parts").exists()  # summary.json holds them now
    stale = plan_jobs("random", episodes[:3], root / "c", runs=1, steps=12, etas=(0.0,), door_mode="open")
    run_jobs(stale[:3], 1, "x", console)
    longer = plan_jobs("random", episodes[:3], root / "c", runs=1, steps=14, etas=(0.0,), door_mode="open")
    assert run_jobs(longer, 1, "x", console) == {"stale": 3}  # a part of other jobs is not theirs


def test_summary_keeps_each_episodes_coverage_at_the_checkpoint_steps_before_the_last(bench_set):
    """For pairing agents by house at step 500 of 1000-step episodes, as at the end."""
    from rich.console import Console

    root, episodes = bench_set
    out = root / "at500"
    jobs = plan_jobs("random", episodes[:2], out, runs=2, steps=501, etas=(0.0,), door_mode="open")
    run_jobs(jobs, 1, "x", Console(quiet=True))
    row = summarise(out, jobs, {})["by_eta"]["0.00"]
    files = {(j.run, j.index): json.loads(Path(j.path).read_text())["true_coverage_m2"] for j in jobs}
    index = row["final_by_episode"]["index"]
    assert row["at_by_episode"]["500"] == [[round(files[run, i][500], 3) for i in index] for run in (0, 1)]
    assert row["final_by_episode"]["runs"] == [[round(files[run, i][501], 3) for i in index] for run in (0, 1)]
    short = plan_jobs("random", episodes[:2], root / "short", runs=1, steps=20, etas=(0.0,), door_mode="open")
    run_jobs(short, 1, "x", Console(quiet=True))
    assert "at_by_episode" not in summarise(root / "short", short, {})["by_eta"]["0.00"]  # no checkpoint step before its last


def test_each_summary_row_names_its_episode_set_whoever_played_it(bench_set):
    """by_eta rows carry episodes_digest: equal for two agents on one episode set, different for another
    length; `compare` pairs two evaluations by it. A current summary from before the digest gets it when
    its evaluation is run again, with nothing rerun and nothing else changed."""
    from explorenav.analysis.compare import same_episodes

    root, _ = bench_set
    base = ["--episodes-file", str(root / "episodes.json"), "--runs", "1", "--episodes", "2", "--workers", "1"]
    summary = {}
    for name, agent, steps in (("random", "random", "10"), ("straight", "straight", "10"), ("short", "random", "8")):
        out = root / "results" / "coverage" / name
        assert runner.invoke(app, ["eval", "--task", "coverage", "--agent", agent, "--steps", steps, "--out", str(out), *base]).exit_code == 0
        summary[name] = json.loads((out / "summary.json").read_text())
    digest = {name: s["by_eta"]["0.00"]["episodes_digest"] for name, s in summary.items()}
    assert digest["random"] == digest["straight"] != digest["short"]
    assert same_episodes(summary["random"], summary["straight"]) and not same_episodes(summary["random"], summary["short"])
    path = root / "results" / "coverage" / "straight" / "summary.json"
    old = {**summary["straight"], "by_eta": {e: {k: v for k, v in row.items() if k != "episodes_digest"} for e, row in summary["straight"]["by_eta"].items()}}
    path.write_text(json.dumps(old))  # as summaries were written before the digest
    for ep in (path.parent / "eta_0.00" / "run0").glob("ep*.json"):
        ep.unlink()  # a fresh clone: the summary only
    r = runner.invoke(app, ["eval", "--task", "coverage", "--agent", "straight", "--steps", "10", "--out", str(path.parent), *base])
    assert r.exit_code == 0 and "nothing to run" in r.output
    assert json.loads(path.read_text()) == summary["straight"] and not list((path.parent / "eta_0.00" / "run0").glob("ep*.json"))
