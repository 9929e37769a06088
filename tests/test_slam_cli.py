"""SLAM wiring: --save-frames, `explorenav map`, the frontier_pg agent, eval resume with frames, the noise figure."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import save, two_rooms
from typer.testing import CliRunner

from explorenav.cli import app
from explorenav.errors import ExploreNavError

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture
def saved_rollout(tmp_path):
    house = save(two_rooms(), tmp_path)
    out = tmp_path / "ro"
    r = run("rollout", "--house", house, "--agent", "frontier", "--steps", 40, "--noise", 0.05, "--seed", 1, "--out", out, "--save-frames")
    assert r.exit_code == 0, r.output
    return out


def test_rollout_save_frames_feeds_map_reconstruct_and_optimize(saved_rollout, tmp_path):
    from explorenav.slam.frames import load_frames

    frames = load_frames(saved_rollout)
    assert frames.num_frames == 41 and frames.noise_eta == 0.05 and frames.house_id == "two_rooms"
    assert frames.house_file.endswith("two_rooms.json")
    summary = json.loads((saved_rollout / "summary.json").read_text())
    assert os.stat(saved_rollout / "frames.npz").st_mtime_ns <= os.stat(saved_rollout / "summary.json").st_mtime_ns
    # The recorded true poses are the trajectory's.
    rows = (saved_rollout / "trajectory.csv").read_text().splitlines()[1:]
    assert float(rows[-1].split(",")[2]) == pytest.approx(frames.true_poses[-1, 0], abs=1e-4)
    assert summary["steps"] == 40

    rec = tmp_path / "rec"
    r = run("map", "reconstruct", saved_rollout, "--poses", "estimated", "--out", rec, "--voxel-m", 0.1, "--json")
    assert r.exit_code == 0, r.output
    report = json.loads(r.output)
    assert report["poses"] == "estimated" and report["voxel_m"] == 0.1 and report["points"] > report["voxels"] > 0
    assert 0 < report["map"]["cloud"]["iou_free"] <= 1
    for name in ("cloud_estimated.ply", "map_estimated.png", "reconstruct_estimated.json"):
        assert (rec / name).is_file()
    r = run("map", "reconstruct", saved_rollout / "summary.json", "--poses", "true", "--out", rec)
    assert r.exit_code == 0, r.output
    assert "IoU" in r.output and (rec / "cloud_true.ply").is_file()

    r = run("map", "optimize", saved_rollout, "--json")
    assert r.exit_code == 0, r.output
    report = json.loads(r.output)
    assert set(report["ate_rmse_m"]) == {"dead_reckoning", "optimized"}
    assert {"proposed", "accepted"} <= set(report["closures"]) and "final_heading_error_deg" in report
    assert (saved_rollout / "posegraph.json").is_file() and (saved_rollout / "poses_optimized.csv").is_file()
    r = run("map", "optimize", saved_rollout)
    assert r.exit_code == 0 and "ATE RMSE" in r.output and "closures:" in r.output


def test_map_commands_without_frames_say_save_frames(two_rooms_path, tmp_path):
    out = tmp_path / "ro"
    r = run("rollout", "--house", two_rooms_path, "--steps", 5, "--out", out)
    assert r.exit_code == 0 and not (out / "frames.npz").exists()
    for args in (("map", "reconstruct", out, "--out", tmp_path / "rec"), ("map", "optimize", out, "--out", tmp_path / "rec")):
        r = run(*args)
        assert isinstance(r.exception, ExploreNavError), r.output
        assert "--save-frames" in str(r.exception) and "\n" not in str(r.exception)
    assert not (tmp_path / "rec").exists()


def test_map_reconstruct_bad_arguments_write_nothing(saved_rollout, tmp_path):
    rec = tmp_path / "rec"
    for args, message in (
        (("--poses", "guessed"), "--poses must be one of"),
        (("--voxel-m", 0), "--voxel-m must be positive"),
        (("--house", tmp_path / "nowhere.json"), "nowhere.json"),
    ):
        r = run("map", "reconstruct", saved_rollout, "--out", rec, *args)
        assert isinstance(r.exception, ExploreNavError) and message in str(r.exception), r.output
    r = run("map", "reconstruct", tmp_path / "missing", "--out", rec)
    assert isinstance(r.exception, ExploreNavError) and "no such episode" in str(r.exception)
    assert not rec.exists()


def test_frontier_pg_is_a_lazy_baseline_with_the_noise_eta():
    from explorenav.agents import agent_label
    from explorenav.tasks.agents import check_agent_spec, make_agent

    check_agent_spec("frontier_pg")
    assert agent_label("frontier_pg") == "frontier_pg"
    agent = make_agent("frontier_pg", seed=3, noise_eta=0.07)
    assert agent.name == "frontier_pg" and agent.noise_eta == 0.07 and agent.params.every_k == 50
    assert make_agent("frontier_pg", seed=3).noise_eta == 0.10  # its own default without an eta
    assert make_agent("frontier", seed=3, noise_eta=0.07).name == "frontier"  # others ignore it
    with pytest.raises(ExploreNavError, match="frontier_pg"):
        check_agent_spec("nobody")
    code = "import sys, explorenav.agents; print('gtsam' in sys.modules, 'open3d' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_eval_job_passes_the_noise_eta_and_records_the_pose_graph_cost(bench_set, monkeypatch):
    import explorenav.tasks.agents as agents
    from explorenav.tasks.evaluate import plan_jobs, run_group

    root, episodes = bench_set
    seen = []
    real = agents.make_agent

    def spy(*args, **kwargs):
        seen.append(kwargs.get("noise_eta"))
        return real(*args, **kwargs)

    monkeypatch.setattr(agents, "make_agent", spy)
    (job,) = plan_jobs("frontier_pg", episodes[:1], root / "res", runs=1, steps=12, etas=(0.06,), door_mode="open")
    ep = json.loads(open(run_group((job,))[0]).read())
    assert seen == [0.06]
    assert ep["agent"] == "frontier_pg" and ep["posegraph_cost"]["rounds"] == 0  # 12 steps < every_k


def test_eval_resume_with_save_frames_reruns_episodes_without_frames(bench_set):
    from rich.console import Console

    from explorenav.slam.frames import load_frames
    from explorenav.tasks.evaluate import plan_jobs, run_jobs, summarise

    root, episodes = bench_set
    out, console = root / "res", Console(quiet=True)
    plain = plan_jobs("random", episodes[:3], out, runs=1, steps=10, etas=(0.05,), door_mode="open")
    assert sum(run_jobs(plain[:2], 1, "x", console).values()) == 2  # an earlier run without frames, killed after 2 of 3
    with_frames = plan_jobs("random", episodes[:3], out, runs=1, steps=10, etas=(0.05,), door_mode="open", save_frames=True)
    assert with_frames[0].frames_path.endswith("eta_0.05/run0/ep000.frames.npz")
    before = [json.loads(open(j.path).read()) for j in plain[:2]]
    assert sum(run_jobs(with_frames, 1, "x", console).values()) == 3  # the two without frames and the missing one
    assert sum(run_jobs(with_frames, 1, "x", console).values()) == 0
    for job in with_frames:
        frames = load_frames(job.path)
        assert frames.num_frames == 11 and frames.noise_eta == 0.05
        assert os.stat(job.frames_path).st_mtime_ns <= os.stat(job.path).st_mtime_ns
    assert [json.loads(open(j.path).read()) for j in plain[:2]] == before  # the rerun is the same episode
    assert summarise(out, with_frames, {"task": "noise"})["episodes"] == 3


def test_eval_posegraph_shorthand_and_frames(bench_set):
    root, _ = bench_set
    base = ["--episodes-file", root / "episodes.json", "--steps", 8, "--runs", 1, "--episodes", 1, "--workers", 1]
    out = root / "results" / "noise" / "frontier_pg"
    r = run("eval", "--task", "noise", "--posegraph", "--noise", "0.1", "--out", out, "--save-frames", "--json", *base)
    assert r.exit_code == 0, r.output
    summary = json.loads(r.output[r.output.index("{") :])
    assert summary["agent"] == "frontier_pg" and "posegraph_cost" in summary["by_eta"]["0.10"]
    assert (out / "eta_0.10" / "run0" / "ep000.frames.npz").is_file()
    for args, message in (
        (("--task", "coverage", "--posegraph"), "--posegraph applies to --task noise only"),
        (("--task", "noise", "--posegraph", "--agent", "random"), "cannot be combined with --agent random"),
        (("--task", "noise"), "--agent is required"),
        (("--task", "spl", "--agent", "random", "--save-frames"), "--save-frames applies to"),
    ):
        r = run("eval", *args, "--out", root / "bad", *base)
        assert isinstance(r.exception, ExploreNavError) and message in str(r.exception), r.output
    assert not (root / "bad").exists()


def test_noise_figure_draws_frontier_plus_pose_graph(tmp_path):
    from explorenav.figures.paper import coverage_vs_noise

    def summary(agent, finals, episodes):
        by_eta = {eta: {"final": {"mean": m, "min": m - 1, "max": m + 1}} for eta, m in finals.items()}
        return {"agent": agent, "steps": 1000, "runs": 1, "episodes": episodes, "by_eta": by_eta}

    for folder, agent, finals, n in (
        ("frontier", "frontier", {"0.00": 192.0, "0.04": 190.0, "0.10": 180.0}, 100),
        ("frontier_pg", "frontier_pg", {"0.04": 191.0, "0.10": 186.0}, 20),
        ("frontier_first20", "frontier", {"0.10": 170.0}, 20),  # a subset run, drawn as its agent
    ):
        (tmp_path / "results" / "noise" / folder).mkdir(parents=True)
        (tmp_path / "results" / "noise" / folder / "summary.json").write_text(json.dumps(summary(agent, finals, n)))
    paths = coverage_vs_noise(tmp_path / "results", tmp_path / "figs")
    assert {p.suffix for p in paths} == {".png", ".pdf", ".csv"}
    rows = (tmp_path / "figs" / "coverage_vs_noise.csv").read_text().splitlines()
    assert rows[0] == "agent,curve,eta,steps,episodes,runs,mean_m2,min_m2,max_m2"
    pg = [r for r in rows if r.startswith("frontier_pg,")]
    assert pg == ["frontier_pg,frontier_tuned + pose graph,0.04,1000,20,1,191.0,190.0,192.0", "frontier_pg,frontier_tuned + pose graph,0.10,1000,20,1,186.0,185.0,187.0"]
    assert sum(r.startswith("frontier,frontier,") for r in rows) == 3
    assert "frontier_first20,frontier,0.10,1000,20,1,170.0,169.0,171.0" in rows


def test_map_study_scores_every_noisy_episode_and_resumes(bench_set):
    from rich.console import Console

    from explorenav.tasks.evaluate import plan_jobs, run_jobs

    root, episodes = bench_set
    ev, out = root / "ev", root / "study"
    run_jobs(plan_jobs("random", episodes[:1], ev, runs=1, steps=30, etas=(0.0,), door_mode="open"), 1, "x", Console(quiet=True))
    r = run("map", "study", ev, "--out", out)
    assert isinstance(r.exception, ExploreNavError) and "no episodes with η > 0" in str(r.exception) and not out.exists()
    run_jobs(plan_jobs("random", episodes[:2], ev, runs=1, steps=30, etas=(0.08,), door_mode="open"), 1, "x", Console(quiet=True))
    r = run("map", "study", ev, "--out", out)
    assert isinstance(r.exception, ExploreNavError) and "2 of 2 episodes have no frames" in str(r.exception) and not out.exists()
    jobs = plan_jobs("random", episodes[:2], ev, runs=1, steps=30, etas=(0.08,), door_mode="open", save_frames=True)
    run_jobs(jobs, 1, "x", Console(quiet=True))
    r = subprocess.run([sys.executable, "-m", "explorenav.cli", "map", "study", ev, "--out", out, "--json"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads(r.stdout)  # stdout is the JSON document alone; progress went to stderr
    s = summary["by_eta"]["0.08"]
    assert list(summary["by_eta"]) == ["0.08"] and s["episodes"] == 2  # the eta 0 episode is not scored
    assert s["optimized_better"] + s["optimized_worse"] <= 2 and s["closures"]["accepted"] <= s["closures"]["proposed"]
    assert 0 < s["iou_median"]["cloud"]["true"]["free"] <= 1 and s["iou_median"]["cloud"]["true"]["free"] >= s["iou_median"]["cloud"]["estimated"]["free"] - 0.05
    lines = (out / "episodes.csv").read_text().splitlines()
    assert len(lines) == 3 and lines[0].startswith("eta,run,episode,house_id,ate_dead_reckoning_m")
    assert json.loads((out / "summary.json").read_text()) == summary
    # a re-run reuses each row made from the same frames; a re-recorded episode is scored again
    rows = sorted((out / "rows").glob("*.json"))
    stamps = [os.stat(p).st_mtime_ns for p in rows]
    assert run("map", "study", ev, "--out", out).exit_code == 0
    assert [os.stat(p).st_mtime_ns for p in rows] == stamps
    frames = jobs[1].frames_path
    os.utime(frames)  # same bytes: still reused
    data = open(frames, "rb").read()
    open(frames, "wb").write(data + b"\0")  # other bytes: the row is redone (np.load ignores trailing bytes)
    assert run("map", "study", ev, "--out", out).exit_code == 0
    assert [os.stat(p).st_mtime_ns for p in rows][0] == stamps[0] and os.stat(rows[1]).st_mtime_ns != stamps[1]
    rows[0].write_text("[]")  # JSON, but not a row: redone, not a traceback
    assert run("map", "study", ev, "--out", out).exit_code == 0
    assert "frames_sha256" in json.loads(rows[0].read_text())
