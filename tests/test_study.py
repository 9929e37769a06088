"""`explorenav study`: a tiny study planned, run here, run on a two-node Ray cluster, killed and resumed."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch

from explorenav.errors import ExploreNavError
from explorenav.study.jobs import expand
from explorenav.study.runner import depth_first, plan, plan_json, run, selected
from explorenav.study.spec import load_study

RECIPE = """
seed: 1
env: {max_steps: 20}
model: {variant: map, encoder: small}
stages:
  - {kind: ppo, total_steps: 40, n_envs: 1, rollouts_per_env: 1, workers: 0, epochs: 1, seq_len: 10, checkpoint_every: 1, torch_threads: 1, init: scratch}
"""

STUDY = """
name: tiny
setup:
  houses: {seed: 0, train: 1, test: 1}
  demos: null
trainings:
  - {name: tiny, recipe: tiny.yaml, out: runs/tiny}
evaluations:
  - {task: coverage, agents: [random, tiny/ppo], steps: 25, runs: 1, episodes: 2, workers: 1}
  - {task: noise, agents: [straight], noise: [0.05], steps: 25, runs: 1, episodes: 2, workers: 1}
figures: null
"""


def _write_study(root: Path, text: str = STUDY) -> Path:
    (root / "tiny.yaml").write_text(RECIPE)
    (root / "study.yaml").write_text(text)
    return root / "study.yaml"


def _results(root: Path) -> dict[str, bytes]:
    """Every result file (episodes, summaries, curves), house and episode set, by path."""
    files = [*root.glob("results/*/*/**/*.json"), *root.glob("results/*/*/*.csv"), *root.glob("data/**/*.json")]
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(files)}


def _cli(root: Path, *args: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    return subprocess.Popen([sys.executable, "-m", "explorenav.cli", *args], cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def test_study_file_errors_are_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = _write_study(tmp_path, STUDY.replace("figures: null", "figures: null\nbogus: 1"))
    with pytest.raises(ExploreNavError, match=r"^study .*study.yaml: bogus: unknown key"):
        load_study(path)
    path = _write_study(tmp_path, STUDY.replace("tiny/ppo", "other/ppo"))
    with pytest.raises(ExploreNavError, match="agent 'other/ppo' names no training of this study"):
        expand(load_study(path))
    path = _write_study(tmp_path, STUDY.replace("noise: [0.05]", "noise: [0.05, 0.05]"))
    with pytest.raises(ExploreNavError, match="distinct eta values"):
        load_study(path)
    with pytest.raises(ExploreNavError, match="no such file"):
        load_study(tmp_path / "missing.yaml")
    path = _write_study(tmp_path, STUDY.replace("out: runs/tiny}", "out: runs/tiny, set: [seed=-2]}"))
    with pytest.raises(ExploreNavError, match=r"^training tiny: recipe tiny.yaml with --set overrides: seed: ") as err:
        expand(load_study(path))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "old,new,message",
    [
        ("name: tiny\n", "name: ..\n", "name: Value error, name '..' cannot name a file"),
        ("name: tiny\n", "name: a/b\n", "name: Value error, name 'a/b' cannot name a file"),
        ("{name: tiny,", "{name: ../up,", "trainings.0.name: Value error, name '../up' cannot name a file"),
        ("out: runs/tiny", "out: ../../runs/tiny", "trainings.0.out: Value error, output path '../../runs/tiny' must be a relative path"),
        ("workers: 1}", "workers: 1, results: ../../../../../tmp/x}", "evaluations.0.results: Value error, output path '../../../../../tmp/x'"),
        ("name: tiny\n", "name: tiny\nresults: /tmp/elsewhere\n", "results: Value error, output path '/tmp/elsewhere' must be a relative path"),
        ("figures: null", "figures: {out: figs/../../x}", "figures.out: Value error, output path 'figs/../../x'"),
    ],
    ids=["name-dotdot", "name-slash", "training-name", "training-out", "evaluation-results", "absolute-results", "figures-out"],
)
def test_study_names_and_output_paths_stay_inside_the_working_directory(tmp_path, old, new, message):
    with pytest.raises(ExploreNavError, match="^study ") as err:
        load_study(_write_study(tmp_path, STUDY.replace(old, new, 1)))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_plan_links_jobs_by_paths_and_reports_states(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    study = load_study(_write_study(tmp_path))
    jobs = {j.id: j for j in expand(study)}
    assert jobs["train/tiny/ppo"].deps == ["houses/train"]
    assert sorted(jobs["coverage/tiny-ppo-last"].deps) == ["houses/test", "train/tiny/ppo"]
    assert jobs["coverage/tiny-ppo-last"].argv[:5] == ("eval", "--task", "coverage", "--agent", "runs/tiny/ppo/last.pt")
    report = plan_json(plan(study))
    states = {j["id"]: j["state"] for j in report["jobs"]}
    assert states == {"houses/train": "ready", "houses/test": "ready", "train/tiny/ppo": "waiting", "coverage/random": "waiting",
                      "coverage/tiny-ppo-last": "waiting", "noise/straight": "waiting"}  # fmt: skip
    assert report["remaining"]["jobs_without_estimate"]  # nothing measured yet: no made-up estimate
    json.dumps(report)


def test_finished_training_stays_done_when_its_inputs_are_deleted(tmp_path, monkeypatch):
    """A fresh clone ships finished checkpoints but no generated data: they must not wait on it."""
    import shutil

    monkeypatch.chdir(tmp_path)
    study = load_study(_write_study(tmp_path))
    outcome = run(study, only=("houses/train", "train/"), say=lambda _line: None)
    assert outcome["ran"] == ["houses/train", "train/tiny/ppo"] and not outcome["failed"]
    shutil.rmtree(tmp_path / "data/houses/train")
    states = {j["id"]: j["state"] for j in plan_json(plan(study))["jobs"]}
    assert states["houses/train"] == "not needed" and states["train/tiny/ppo"] == "done"  # its only reader is done
    assert states["coverage/tiny-ppo-last"] == "waiting"  # an evaluation still needs its test houses
    outcome = run(study, only=("houses/train",), say=lambda _line: None)
    assert outcome["ran"] == [] and "houses/train" not in outcome["skipped"] and not (tmp_path / "data/houses/train").exists()


def test_map_study_job_follows_its_recorded_evaluation_and_checks_the_frames(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    slam = "  - {task: noise, agents: [straight], noise: [0, 0.05], steps: 25, runs: 1, episodes: 2, workers: 1, save_frames: true, results: slam/rec, map_study: slam}\n"
    with pytest.raises(ExploreNavError, match="map_study needs task noise with save_frames"):
        load_study(_write_study(tmp_path, STUDY.replace("figures: null", slam.replace("save_frames: true, ", "") + "figures: null")))
    with pytest.raises(ExploreNavError, match="save_frames applies to the coverage tasks, not spl"):
        load_study(_write_study(tmp_path, STUDY.replace("figures: null", "  - {task: spl, agents: [straight], save_frames: true}\nfigures: null")))
    study = load_study(_write_study(tmp_path, STUDY.replace("figures: null\n", slam + "figures: {out: figs}\n")))
    jobs = {j.id: j for j in expand(study)}
    record, scores = jobs["slam/rec/straight"], jobs["slam/straight"]
    assert "--save-frames" in record.argv and scores.argv == ("map", "study", "results/slam/rec/straight", "--out", "results/slam/straight")
    assert scores.deps == ["slam/rec/straight"] and scores.size == 2  # the eta > 0 episodes only
    assert not {"slam/straight", "slam/rec/straight"} & set(jobs["figures"].deps)  # the figures read neither
    assert scores.check().detail == "not run yet"
    out = tmp_path / "results/slam/straight"
    out.mkdir(parents=True)
    (out / "summary.json").write_text("{}")
    assert scores.check().name == "done"  # a fresh checkout: frames are not shipped, the written summary stands
    states = {j["id"]: j["state"] for j in plan_json(plan(study))["jobs"]}
    assert states["slam/rec/straight"] == "not needed"  # so the frames are not recorded again for nothing
    frames = tmp_path / "results/slam/rec/straight/eta_0.05/run0/ep000.frames.npz"
    frames.parent.mkdir(parents=True)
    frames.write_bytes(b"recorded again")
    assert (scores.check().name, scores.check().detail) == ("ready", "1 of 1 episodes to score")
    from explorenav.io import file_sha256

    (out / "rows").mkdir()
    (out / "rows/eta_0.05_run0_ep000.json").write_text(json.dumps({"frames_sha256": file_sha256(frames), "row": {}}))
    assert scores.check().name == "done"


def test_evaluations_on_training_houses_are_their_own_jobs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ExploreNavError, match="features applies to localization, not spl"):
        load_study(_write_study(tmp_path, STUDY.replace("figures: null", "  - {task: spl, agents: [straight], features: colour-layout}\nfigures: null")))
    extra = "".join(f"  - {{task: localization, split: train, houses: 1, agents: [straight], features: {f}}}\n" for f in ("colour-layout", "resnet18-random"))
    jobs = {j.id: j for j in expand(load_study(_write_study(tmp_path, STUDY.replace("figures: null", extra + "figures: null"))))}
    first, second = jobs["localization_train/straight/colour-layout"], jobs["localization_train/straight/resnet18-random"]
    assert first.argv == ("eval", "--task", "localization", "--agent", "straight", "--workers", "2", "--houses", "1", "--features", "colour-layout",
                          "--split", "train")  # fmt: skip
    assert first.reads == ("data/houses/train",) and first.deps == ["houses/train"] and first.size == 1
    assert first.writes == ("results/localization_train/straight", "results/localization_train/straight/explore")
    assert second.deps == ["houses/train", first.id]  # same folder: one after the other
    assert (first.check().detail, first.check().units) == ("1 houses to run (their houses are not generated yet)", 1)
    from conftest import box_room

    from explorenav.io import canonical_json

    (tmp_path / "data/houses/train").mkdir(parents=True)
    (tmp_path / "data/houses/train/train_000.json").write_text(canonical_json(box_room().to_json_dict()))
    (tmp_path / "results/localization_train/straight/colour-layout").mkdir(parents=True)
    (tmp_path / "results/localization_train/straight/colour-layout/box.json").write_text("{}")
    # a fresh clone: a house file is checked by where its queries come from, without building the set; this one is not the job's
    assert (first.check().detail, first.check().units) == ("query set to build; 1 of 1 houses to run", 1) and second.check().units == 1
    extra = "  - {task: spl, split: train, houses: 1, agents: [straight]}\n"
    spl = {j.id: j for j in expand(load_study(_write_study(tmp_path, STUDY.replace("figures: null", extra + "figures: null"))))}["spl_train/straight"]
    assert spl.check().units == 1 and not (tmp_path / "data/episodes/train_downstream.json").exists()
    # the coverage tasks too: the training houses' episode set, in COVERAGE_train
    extra = "  - {task: coverage, split: train, agents: [straight], steps: 25, runs: 1, episodes: 2, workers: 1}\n"
    jobs = {j.id: j for j in expand(load_study(_write_study(tmp_path, STUDY.replace("figures: null", extra + "figures: null"))))}
    job = jobs["coverage_train/straight"]
    assert "--split train" in job.command and "results/coverage_train/straight" in job.argv and job.deps == ["houses/train"]


def test_an_evaluation_is_estimated_at_its_own_agent_s_speed_where_measured(tmp_path):
    from explorenav.study.estimate import job_hours, measured_rates
    from explorenav.study.jobs import Job, State

    def job(jid: str, agent: str) -> Job:
        return Job(jid, "eval", (), (), (str(tmp_path / jid),), 2, "episode steps", "episodes:policy", lambda: State("ready"), agent=agent)

    jobs = [job("coverage/fast", "fast"), job("coverage/slow", "slow"), job("noise/fast", "fast"), job("noise/new", "new")]
    records = [{"job": "coverage/fast", "rate_class": "episodes:policy", "units": 1000, "wall_s": 10, "cpus": 2},
               {"job": "coverage/slow", "rate_class": "episodes:policy", "units": 1000, "wall_s": 30, "cpus": 2}]  # fmt: skip
    rates = measured_rates(jobs, records)
    assert job_hours(jobs[2], 3_600_000, rates) == pytest.approx((10.0, 20.0))  # the same agent's 0.02 CPU s a step, not the class's 0.04
    assert job_hours(jobs[3], 3_600_000, rates) == pytest.approx((20.0, 40.0))  # an agent never measured: its class


def test_a_class_no_record_of_this_study_measured_takes_its_siblings_speed_on_this_host(tmp_path):
    import socket

    from explorenav.study.estimate import job_hours, measured_rates, sibling_records
    from explorenav.study.jobs import Job, State

    def job(jid: str, rate_class: str) -> Job:
        return Job(jid, "eval", (), (), (str(tmp_path / jid),), 2, "episode steps", rate_class, lambda: State("ready"))

    root = tmp_path / "results" / "study"
    for name, host, wall in (("paper", socket.gethostname(), 10), ("elsewhere", "another-host", 1000)):
        (root / name).mkdir(parents=True)
        (root / name / "records.jsonl").write_text(json.dumps(
            {"job": "coverage/x", "rate_class": "episodes:frontier", "units": 1000, "wall_s": wall, "cpus": 2, "host": host}) + "\n")
    with open(root / "paper" / "records.jsonl", "a") as f:  # lines no estimate can use: skipped, not a traceback
        f.write("[1]\n\"x\"\n" + json.dumps({"rate_class": ["episodes:frontier"], "units": 5, "wall_s": 1, "cpus": 2, "host": socket.gethostname()}) + "\n")
        f.write(json.dumps({"job": ["coverage/f"], "rate_class": "episodes:frontier", "units": "many", "wall_s": 1, "cpus": 2, "host": socket.gethostname()}) + "\n")
        f.write('{"job": "coverage/x", "rate_cl')  # torn by a kill
    own = root / "new" / "records.jsonl"
    siblings = sibling_records(own)
    assert [r["wall_s"] for r in siblings] == [10, 1]  # another machine's speed is left out; so is what is not a record
    (root / "elsewhere" / "records.jsonl").write_bytes(b"\xff\xfe\x00")  # not text: no records
    assert sibling_records(own) == siblings  # the record whose class is a list stays, and counts for no class:
    jobs = [job("coverage/f", "episodes:frontier"), job("coverage/p", "episodes:policy")]
    rates = measured_rates(jobs, [], siblings)
    assert job_hours(jobs[0], 3_600_000, rates) == pytest.approx((10.0, 20.0))
    assert job_hours(jobs[1], 1000, rates) is None  # no study measured it: no guess
    ours = [{"job": "coverage/f", "rate_class": "episodes:frontier", "units": 1000, "wall_s": 30, "cpus": 2}]
    assert job_hours(jobs[0], 3_600_000, measured_rates(jobs, ours, siblings)) == pytest.approx((30.0, 60.0))  # its own records first


def test_a_new_seed_s_training_stage_takes_the_speed_of_the_finished_stage_of_its_class_beside_it(tmp_path):
    import socket

    from explorenav.learn.recipe import recipe_yaml
    from explorenav.learn.train import resolve_recipe
    from explorenav.study.estimate import job_hours, measured_rates
    from explorenav.study.jobs import Job, State, stage_rate_class

    recipe = resolve_recipe(Path(__file__).parent.parent / "recipes/cpu/il_map_rgb.yaml")
    bc_class = stage_rate_class(recipe, recipe.stage("bc"))
    for run, status, time_s in (("shipped", "done", 7200), ("killed", "running", 60)):  # an unfinished log says nothing
        (tmp_path / run / "bc").mkdir(parents=True)
        (tmp_path / run / "recipe.resolved.yaml").write_text(recipe_yaml(recipe))
        (tmp_path / run / "meta.json").write_text(json.dumps({"stages": {"bc": {"status": status}}}))
        (tmp_path / run / "bc" / "metrics.csv").write_text(f"epoch,time_s\n1,{time_s / 10}\n10,{time_s}\n")
    seed = Job("train/s1/bc", "bc", (), (), (str(tmp_path / "s1" / "bc" / "best.pt"),), 2, "epochs", bc_class, lambda: State("ready"))
    other = Job("train/s1/ppo", "ppo", (), (), (str(tmp_path / "s1" / "ppo" / "last.pt"),), 2, "env steps", "ppo:map_rgb:small:cpu:coverage",
                lambda: State("ready"))
    rates = measured_rates([seed, other], [])
    assert job_hours(seed, 10, rates) == pytest.approx((2.0, 4.0))  # 10 epochs in 7200 s on 2 CPUs
    assert job_hours(other, 1000, rates) is None  # no finished PPO log of its class beside it
    # a log that records its CPUs counts at them; one from another machine says nothing of this one
    (tmp_path / "shipped" / "meta.json").write_text(json.dumps({"stages": {"bc": {"status": "done", "cpus": 1, "host": socket.gethostname()}}}))
    assert job_hours(seed, 10, measured_rates([seed], [])) == pytest.approx((1.0, 2.0))  # 10 epochs in 7200 s on 1 CPU
    (tmp_path / "shipped" / "meta.json").write_text(json.dumps({"stages": {"bc": {"status": "done", "cpus": 1, "host": "another-host"}}}))
    assert job_hours(seed, 10, measured_rates([seed], [])) is None


def test_only_selects_a_job_a_folder_or_a_pattern_and_refuses_a_typo(tmp_path, monkeypatch):

    assert selected("noise/frontier", ("noise/frontier",)) and not selected("noise/frontier_pg", ("noise/frontier",))
    assert selected("train/tiny/ppo", ("train/tiny",)) and selected("train/tiny/ppo", ("train/",))
    assert not selected("train/tiny/ppo", ("train/ti",)) and selected("train/tiny/ppo", ("train/ti*",))
    monkeypatch.chdir(tmp_path)
    study = load_study(_write_study(tmp_path))
    with pytest.raises(ExploreNavError, match="--only coverage/rand selects no job"):
        run(study, only=("coverage/random", "coverage/rand"), say=lambda _line: None)
    assert not (tmp_path / "data").exists()  # refused before any work


def test_only_runs_the_chosen_job_and_with_deps_also_what_it_needs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    study = load_study(_write_study(tmp_path))
    outcome = run(study, only=("coverage/tiny-ppo-last",), say=lambda _line: None)
    assert outcome["ran"] == [] and "coverage/tiny-ppo-last" in outcome["skipped"]  # its training is not done: not run, and said
    outcome = run(study, only=("coverage/tiny-ppo-last",), with_deps=True, say=lambda _line: None)
    assert sorted(outcome["ran"]) == ["coverage/tiny-ppo-last", "houses/test", "houses/train", "train/tiny/ppo"] and not outcome["skipped"]
    assert not (tmp_path / "results/coverage/random").exists()  # what it does not need stays unrun


def test_study_runs_here_and_on_ray_killed_and_resumed_byte_identical(tmp_path):
    ray = pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    # 1. This machine, no Ray.
    here = tmp_path / "here"
    here.mkdir()
    _write_study(here)
    done = _cli(here, "study", "run", "study.yaml", "--json")
    out, err = done.communicate(timeout=600)
    assert done.returncode == 0, err
    outcome = json.loads(out)
    assert sorted(outcome["ran"]) == sorted(["houses/train", "houses/test", "train/tiny/ppo", "coverage/random", "coverage/tiny-ppo-last", "noise/straight"])
    records = [json.loads(x) for x in (here / "results/study/tiny/records.jsonl").read_text().splitlines()]
    assert {r["job"] for r in records} == set(outcome["ran"]) and all(r["wall_s"] > 0 for r in records)
    again = _cli(here, "study", "run", "study.yaml", "--json")
    assert json.loads(again.communicate(timeout=300)[0])["ran"] == []  # resumed: nothing left
    plan_out = _cli(here, "study", "plan", "study.yaml", "--json").communicate(timeout=300)[0]
    assert {j["state"] for j in json.loads(plan_out)["jobs"]} == {"done"}

    # 2. A two-node Ray cluster on 127.0.0.1; the runner is killed midway, then resumed.
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"  # keep Ray on the loopback address
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    try:
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False})
        cluster.add_node(num_cpus=1, node_ip_address="127.0.0.1")
    except Exception as err:  # noqa: BLE001 - a machine where Ray itself cannot start (no shared memory, ports)
        pytest.skip(f"Ray cannot start a local cluster on this machine: {type(err).__name__}: {err}")
    try:
        there = tmp_path / "there"
        there.mkdir()
        _write_study(there)
        first = _cli(there, "study", "run", "study.yaml", "--ray", cluster.address)
        records_file = there / "results/study/tiny/records.jsonl"
        deadline = time.time() + 300
        while time.time() < deadline and first.poll() is None:
            if records_file.exists() and len(records_file.read_text().splitlines()) >= 3:
                break
            time.sleep(0.2)
        assert first.poll() is None, first.communicate()[1]
        first.send_signal(signal.SIGKILL)
        first.communicate()
        finished_before = {json.loads(x)["job"] for x in records_file.read_text().splitlines()}
        assert 3 <= len(finished_before) < 6
        second = _cli(there, "study", "run", "study.yaml", "--ray", cluster.address, "--json")
        out, err = second.communicate(timeout=600)
        assert second.returncode == 0, err
        outcome = json.loads(out)
        assert not set(outcome["ran"]) & finished_before  # finished work is not redone
        assert outcome["done"] == outcome["jobs"] == 6, err  # the runner's lines say why not
        nodes = {json.loads(x)["node"] for x in records_file.read_text().splitlines()}
        assert nodes  # where each job ran is recorded
    finally:
        cluster.shutdown()
        if ray.is_initialized():
            ray.shutdown()

    ours, theirs = _results(here), _results(there)
    assert ours.keys() == theirs.keys() and any("tiny-ppo-last" in k for k in ours)
    assert [k for k in ours if ours[k] != theirs[k]] == []
    a, b = (torch.load(root / "runs/tiny/ppo/last.pt", weights_only=True)["model"] for root in (here, there))
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_job_another_process_holds_is_waited_for_then_run_or_skipped(tmp_path, monkeypatch):
    """A killed runner's job that lives on a little (a Ray task not stopped yet) is run once it lets go;
    one that holds on past the wait is skipped, and nothing of it is written."""
    from explorenav import locks
    from explorenav.study import runner
    from explorenav.study.runner import _lock_path

    monkeypatch.chdir(tmp_path)
    study = load_study(_write_study(tmp_path))
    job = {j.id: j for j in expand(study)}["houses/train"]

    def held_by(seconds: float) -> subprocess.Popen:
        holder = subprocess.Popen(["sleep", str(seconds)])
        _lock_path(study, job).parent.mkdir(parents=True, exist_ok=True)
        _lock_path(study, job).write_text(json.dumps({"pid": holder.pid, "host": socket.gethostname(), "started": "now"}))
        return holder

    monkeypatch.setattr(runner, "HELD_WAIT_S", 1.0)
    holder = held_by(30)
    try:
        lines = []
        outcome = run(study, only=("houses/train",), say=lines.append)
        assert outcome["skipped"] == {"houses/train": "another process is running it"} and outcome["ran"] == []
        assert any(line.startswith("wait   houses/train: another process runs it (pid") for line in lines)
        assert not (tmp_path / "data/houses/train").exists()
    finally:
        holder.kill()
        holder.wait()

    monkeypatch.setattr(runner, "HELD_WAIT_S", 60.0)
    holder = held_by(1.5)
    reaper = threading.Thread(target=holder.wait)  # reaped as it exits: a zombie's pid still answers
    reaper.start()
    outcome = run(study, only=("houses/train",), say=lambda _line: None)
    reaper.join()
    assert outcome["ran"] == ["houses/train"] and not outcome["skipped"] and (tmp_path / "data/houses/train/train_000.json").exists()
    assert locks.holder(_lock_path(study, job)) is None


def test_failed_job_stops_only_its_dependents(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    study = load_study(_write_study(tmp_path, STUDY.replace("tiny.yaml", "broken.yaml")))
    broken = RECIPE.replace("encoder: small", "encoder: resnet18, imagenet_weights: missing.pth")  # train fails in its preflight
    (tmp_path / "broken.yaml").write_text(broken)
    lines = []
    outcome = run(study, 1, say=lines.append)
    assert list(outcome["failed"]) == ["train/tiny/ppo"]
    assert outcome["skipped"]["coverage/tiny-ppo-last"].startswith("needs train/tiny/ppo")
    assert {"houses/train", "houses/test", "coverage/random", "noise/straight"} <= set(outcome["ran"])
    failure = next(line for line in lines if line.startswith("FAILED train/tiny/ppo"))
    assert "missing.pth not found" in failure  # the end of the job's log is shown


def test_train_refuses_a_folder_another_live_process_trains(tmp_path, monkeypatch):
    from explorenav.learn.train import TRAIN_LOCK, train

    monkeypatch.chdir(tmp_path)
    _write_study(tmp_path)
    sleeper = subprocess.Popen(["sleep", "30"])
    try:
        out = tmp_path / "runs" / "busy"
        out.mkdir(parents=True)
        (out / TRAIN_LOCK).write_text(json.dumps({"pid": sleeper.pid, "host": socket.gethostname(), "started": "now"}))
        with pytest.raises(ExploreNavError, match=rf"is being trained by pid {sleeper.pid}"):
            train(tmp_path / "tiny.yaml", [], out, resume=True, progress=False)
        assert sorted(p.name for p in out.iterdir()) == [TRAIN_LOCK]  # nothing written
    finally:
        sleeper.kill()
        sleeper.wait()
    study = load_study(tmp_path / "study.yaml")
    (tmp_path / "runs/tiny").mkdir(parents=True)
    (tmp_path / "runs/tiny" / TRAIN_LOCK).write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "started": "now"}))
    states = {p.job.id: p.state for p in plan(study)}
    assert states["train/tiny/ppo"].name == "running" and f"pid {os.getpid()}" in states["train/tiny/ppo"].detail
    assert all(s.name != "running" for jid, s in states.items() if jid != "train/tiny/ppo")


def test_a_continued_training_is_planned_from_its_init_checkpoint_s_steps(tmp_path, monkeypatch):
    from explorenav.learn.checkpoint import CHECKPOINT_FORMAT

    monkeypatch.chdir(tmp_path)
    init = {"format": CHECKPOINT_FORMAT, "stage": "ppo", "model_config": {}, "model": {}, "optimizer": {}, "counters": {"steps": 30}}
    torch.save(init, tmp_path / "done.pt")
    (tmp_path / "cont.yaml").write_text(RECIPE.replace("init: scratch", "init: done.pt, init_mode: continue"))
    path = _write_study(tmp_path, STUDY.replace("evaluations:", "  - {name: cont, recipe: cont.yaml, out: runs/cont}\nevaluations:"))
    job = {j.id: j for j in expand(load_study(path))}["train/cont/ppo"]
    assert (job.check().detail, job.check().units) == ("not started; continues from 30 steps", 10)  # 40 in all, 30 already trained
    assert {j.id: j for j in expand(load_study(path))}["train/tiny/ppo"].check().units == 40


def test_the_shipped_paper_study_expands(monkeypatch):
    root = Path(__file__).resolve().parent.parent
    monkeypatch.chdir(root)
    jobs = {j.id: j for j in expand(load_study(root / "recipes/study/paper.yaml"))}
    # the shared BC stage is one job, and the PPO-only agents that start from it wait for it
    assert "train/il_rl_curiosity/bc" not in jobs
    assert "train/il_rl_map_rgb/bc" in jobs["train/il_rl_curiosity/ppo"].deps
    assert "train/il_rl_map_rgb/ppo" in jobs["coverage/il_rl_map_rgb-ppo-last"].deps
    assert jobs["figures"].deps and all(j in jobs for j in jobs["figures"].deps)
    assert sum(j.kind in ("bc", "ppo") for j in jobs.values()) == 14
    assert jobs["train/il_rl_map_rgb_3m2/ppo"].deps == ["houses/train", "train/il_rl_map_rgb/ppo"]  # continues the finished run
    # a noise sweep takes its eta = 0 pass from the coverage results of the same agent: after them
    assert "coverage/frontier" in jobs["noise/frontier"].deps and "coverage/frontier" not in jobs["noise_high/frontier"].deps
    assert jobs["noise/frontier"].size == 5 * jobs["coverage/frontier"].size  # eta = 2..10%: its own work, the plan's cost
    # the no-exploration SPL episodes are the same for every agent: made by the first SPL job, which alone the others wait for
    assert jobs["spl/straight"].deps == ["houses/test", "localization/straight", "spl/il_rl_map_rgb-ppo-last"]
    # docs/slam.md's tables: the recording, then its map study; the descriptor choice on training houses
    assert jobs["slam/frontier_tuned"].deps == ["slam/noise_first20/frontier_tuned"]
    assert jobs["localization_train/straight/resnet18-random"].deps == ["houses/train", "localization_train/straight/colour-layout"]


def test_a_finished_trainings_evaluations_run_before_the_next_training(monkeypatch):
    root = Path(__file__).resolve().parent.parent
    monkeypatch.chdir(root)
    jobs = {j.id: j for j in expand(load_study(root / "recipes/study/paper.yaml"))}
    ready = [jobs[j] for j in ("train/il_rl_extrinsic_1/ppo", "train/rl_rgb/ppo", "coverage/random", "coverage/il_rl_curiosity-ppo-last",
                               "affordance/il_rl_curiosity-ppo-last", "coverage/straight")]  # fmt: skip
    order = lambda finished: [j.id for j in depth_first(ready, finished)]  # noqa: E731
    assert order({}) == [j.id for j in ready]  # nothing finished in this run: the file's order
    assert order({"houses/test": 0, "train/il_rl_curiosity/ppo": 1}) == [
        "coverage/il_rl_curiosity-ppo-last", "affordance/il_rl_curiosity-ppo-last",  # unlocked last: first, in the file's order
        "coverage/random", "coverage/straight",  # unlocked by houses/test
        "train/il_rl_extrinsic_1/ppo", "train/rl_rgb/ppo"]  # fmt: skip


def test_ray_missing_is_a_one_line_error_naming_the_extra(monkeypatch):
    from explorenav.study.runner import connect_ray

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now raises ImportError
    monkeypatch.setenv("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "1")
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    with pytest.raises(ExploreNavError, match=r"needs the ray package: pip install 'explorenav\[study\]'"):
        connect_ray("local")


def test_a_training_listed_before_the_one_it_starts_from_is_planned_after_it(tmp_path, monkeypatch):
    """Jobs run in dependency order whatever order the study file lists them in (it used to be a KeyError)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "from_tiny.yaml").write_text(RECIPE.replace("init: scratch", "init: runs/tiny/ppo/last.pt"))
    text = STUDY.replace("  - {name: tiny, recipe: tiny.yaml, out: runs/tiny}",
                         "  - {name: later, recipe: from_tiny.yaml, out: runs/later}\n  - {name: tiny, recipe: tiny.yaml, out: runs/tiny}")
    ids = [j.id for j in expand(load_study(_write_study(tmp_path, text)))]
    assert ids.index("train/tiny/ppo") < ids.index("train/later/ppo")
    states = {p.job.id: p.state.name for p in plan(load_study(tmp_path / "study.yaml"))}
    assert states["train/later/ppo"] == "waiting" and states["houses/train"] == "ready"


def test_a_result_waiting_only_on_regenerated_houses_is_found_done_not_rerun(tmp_path, monkeypatch):
    """A fresh clone ships results but not the houses: once they are generated again, each
    evaluation is checked before it starts and counted done, never rerun."""
    monkeypatch.chdir(tmp_path)
    text = STUDY.replace("  - {name: tiny, recipe: tiny.yaml, out: runs/tiny}\n", "").replace("trainings:\n", "trainings: []\n")
    text = text.replace("agents: [random, tiny/ppo]", "agents: [random]")
    study = load_study(_write_study(tmp_path, text))
    first = run(study, 1, say=lambda _line: None)
    assert {"coverage/random", "noise/straight"} <= set(first["ran"])
    before = _results(tmp_path)
    for house in (tmp_path / "data/houses").rglob("*"):
        if house.is_file():
            house.unlink()
    waiting = plan_json(plan(study))["remaining"]["results_on_disk"]
    assert sorted(waiting) == ["coverage/random", "noise/straight"]  # the plan says their results exist, to be checked
    lines = []
    again = run(study, 1, say=lines.append)
    assert sorted(again["ran"]) == ["houses/test", "houses/train"] and not again["failed"]
    assert any(line.startswith("done   coverage/random: already done") for line in lines)
    assert _results(tmp_path) == before  # the same houses again, the results untouched
