"""Outside agents on the benchmark: factories from files and modules, SB3 policies, the Python API, registration."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import cli_error as _error
from conftest import save, two_rooms
from typer.testing import CliRunner

from explorenav.cli import app
from explorenav.errors import ExploreNavError

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_AGENT = ROOT / "examples/agents/bump_turn.py"
EXAMPLE_HOUSE = ROOT / "examples/houses/two_rooms.json"


def _bench(root: Path, episodes: int = 3, steps: int = 12, workers: int = 1) -> list[str]:
    return ["--episodes-file", str(root / "episodes.json"), "--episodes", str(episodes), "--steps", str(steps), "--runs", "1", "--workers", str(workers)]


def _eval_json(args: list[str], task: str = "coverage") -> dict:
    r = runner.invoke(app, ["eval", "--task", task, *map(str, args), "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout[r.stdout.index("{") :])


@pytest.fixture
def agent_file(tmp_path) -> Path:
    path = tmp_path / "my_agent.py"
    shutil.copy(EXAMPLE_AGENT, path)
    yield path
    sys.modules.pop("my_agent", None)  # the next test's my_agent.py is another file


def test_a_file_agent_with_two_workers_matches_the_documented_loop(bench_set, agent_file):
    """The loop uses only what docs/python.md documents: the episode set, episode_seed, agent_seed, start_pose."""
    import gymnasium as gym

    from explorenav.seeding import agent_seed
    from explorenav.tasks.episodes import load_episode_set
    from explorenav.tasks.evaluate import episode_seed

    root, _ = bench_set
    spec = f"{agent_file}:BumpTurnAgent"
    summary = _eval_json(["--agent", spec, "--agent-arg", "turns=4", "--out", root / "res", *_bench(root, steps=30, workers=2)])
    sys.path.insert(0, str(agent_file.parent))
    try:
        from my_agent import BumpTurnAgent
    finally:
        sys.path.remove(str(agent_file.parent))
    finals = []
    for ep in load_episode_set(root / "episodes.json")[:3]:
        seed = episode_seed(0, ep["index"])
        env = gym.make("ExploreNav-v0", houses=[ep["house_file"]], max_steps=30)
        obs, info = env.reset(seed=seed, options={"start_pose": ep["start_pose"]})
        agent = BumpTurnAgent(turns=4, seed=agent_seed(seed))
        agent.reset(obs, info)
        for _ in range(30):
            obs, _, _, _, info = env.step(agent.act(obs))
        finals.append(round(info["true_coverage_m2"], 3))
        env.close()
    assert summary["by_eta"]["0.00"]["final_by_episode"]["runs"] == [finals]
    assert summary["agent"] == spec + '{"args":{"turns":4}}'


def test_editing_the_file_reruns_its_episodes_and_agents_never_share_a_folder(bench_set, agent_file):
    root, _ = bench_set
    args = ["--agent", f"{agent_file}:BumpTurnAgent", "--out", root / "res", *_bench(root, episodes=2)]
    first = _eval_json(args)
    files = sorted((root / "res").glob("eta_*/run*/ep*.json"))
    stamps = [f.stat().st_mtime_ns for f in files]
    assert len(files) == 2 and _eval_json(args) == first  # unchanged: nothing runs
    assert [f.stat().st_mtime_ns for f in files] == stamps
    agent_file.write_text(agent_file.read_text() + "\n# an edit\n")
    r = runner.invoke(app, ["eval", "--task", "coverage", *map(str, args)])
    assert r.exit_code == 0 and "rerunning 2 episode(s): 2 made by another job" in r.output
    assert all(f.stat().st_mtime_ns != t for f, t in zip(files, stamps))
    assert _eval_json(args)["jobs_digest"] != first["jobs_digest"]
    # other arguments, or another file, are another agent: refused in this folder
    assert "holds episodes of another agent" in _error(["eval", "--task", "coverage", *map(str, args), "--agent-arg", "turns=3"])
    other = agent_file.with_name("other.py")
    shutil.copy(agent_file, other)
    assert "choose another --out or --label" in _error(["eval", "--task", "coverage", *map(str, args[2:]), "--agent", f"{other}:BumpTurnAgent"])


def test_a_module_spec_with_arguments_and_label_in_every_task_folder(bench_set, agent_file, monkeypatch):
    """`module:factory` imports from the working folder (as `python -m` would); the label names the folder."""
    from explorenav.agents import agent_label
    from explorenav.tasks.results import agent_identity

    root, _ = bench_set
    monkeypatch.chdir(agent_file.parent)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", os.getcwd())])  # as a console script's
    summary = _eval_json(["--agent", "my_agent:BumpTurnAgent", "--agent-arg", "turns=3", "--label", "bump3", *_bench(root, episodes=1)])
    assert Path("results/coverage/bump3/summary.json").is_file()  # the label, not the factory, names the folder
    assert agent_label(summary["agent"]) == "bump3"
    identity = agent_identity(summary["agent"])
    assert identity["factory"] == "my_agent:BumpTurnAgent" and identity["args"] == {"turns": 3}
    assert len(identity["source_sha256"]) == 64
    default = _eval_json(["--agent", "my_agent:BumpTurnAgent", *_bench(root, episodes=1)])
    assert agent_label(default["agent"]) == "BumpTurnAgent" and Path("results/coverage/BumpTurnAgent").is_dir()


def test_a_spec_works_in_every_eval_task(bench_set, agent_file, tmp_path, monkeypatch):
    root, _ = bench_set
    spec = f"{agent_file}:BumpTurnAgent"
    noise = _eval_json(["--agent", spec, "--out", tmp_path / "noise", "--noise", "0,0.1", *_bench(root, episodes=1, steps=5)], task="noise")
    assert set(noise["by_eta"]) == {"0.00", "0.10"}
    doors = _eval_json(["--agent", spec, "--out", tmp_path / "doors", *_bench(root, episodes=1, steps=5)], task="affordance")
    assert doors["door_mode"] == "passable"
    monkeypatch.chdir(tmp_path)  # the downstream tasks' query sets come from data/houses/test
    save(two_rooms(), tmp_path / "data/houses/test")
    for task in ("spl", "localization"):
        r = runner.invoke(app, ["eval", "--task", task, "--agent", spec, "--label", "bt", "--houses", "1", "--queries", "1", "--workers", "1", "--json"])
        assert r.exit_code == 0, r.output
        assert json.loads(r.stdout)["label"] == "bt" and Path(f"results/{task}/bt/summary.json").is_file()


def test_rollout_with_video_and_bench_eval_take_a_spec(agent_file, tmp_path, monkeypatch):
    from explorenav.tasks.episodes import ensure_episode_set

    house = save(two_rooms(), tmp_path / "data/houses/test")
    spec = f"{agent_file}:BumpTurnAgent"
    r = runner.invoke(app, ["rollout", "--house", str(house), "--agent", spec, "--label", "bt", "--steps", "6", "--out", str(tmp_path / "ro"), "--video", str(tmp_path / "ro.mp4")])
    assert r.exit_code == 0, r.output
    assert json.loads((tmp_path / "ro/summary.json").read_text())["agent"] == spec + '{"label":"bt"}'
    assert (tmp_path / "ro.mp4").stat().st_size > 0
    monkeypatch.chdir(tmp_path)  # bench eval reads the default episode set
    ensure_episode_set(Path("data/episodes/test_coverage.json"), Path("data/houses/test"))
    r = runner.invoke(app, ["bench", "eval", "--agent", spec, "--agent-arg", "turns=2", "--steps", "5", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["same_episode_files"] is True


def test_agent_args_are_yaml_values():
    from explorenav.agents.spec import parse_agent_args

    assert parse_agent_args(["turns=3", "side=left", "sizes=[1, 2.5]", "on=true", "none="]) == {"turns": 3, "side": "left", "sizes": [1, 2.5], "on": True, "none": None}
    with pytest.raises(ExploreNavError, match="given twice"):
        parse_agent_args(["a=1", "a=2"])


@pytest.mark.parametrize(
    ("source", "extra", "message"),
    [
        ("import not_a_module_anywhere\n", [], "importing {path} failed: ModuleNotFoundError"),
        ("x = 1\n", [], "defines no 'Agent'"),
        ("class Agent:\n    def reset(self, obs, info): pass\n", [], "without act()"),
        ("class Agent:\n    def __init__(self):\n        raise ValueError('no\\nway')\n", [], "Agent(**{}) failed: ValueError: no way"),
        ("class Agent:\n    def __init__(self, turns): pass\n", ["--agent-arg", "turns"], "expected KEY=VALUE"),
    ],
    ids=["import-fails", "no-factory", "no-act", "factory-raises", "bad-agent-arg"],
)
def test_an_unusable_spec_is_a_one_line_error_before_any_work(tmp_path, bench_set, source, extra, message):
    root, _ = bench_set
    path = tmp_path / "bad_agent.py"
    path.write_text(source)
    err = _error(["eval", "--task", "coverage", "--agent", f"{path}:Agent", *extra, "--out", tmp_path / "res", *_bench(root)])
    assert message.replace("{path}", str(path)) in err
    assert not (tmp_path / "res").exists()


def test_bad_specs_and_actions_are_named(tmp_path, bench_set):
    root, _ = bench_set
    assert "no module named 'nowhere_mod'" in _error(["eval", "--task", "coverage", "--agent", "nowhere_mod:Agent", *_bench(root)])
    assert "not found" in _error(["eval", "--task", "coverage", "--agent", f"{tmp_path}/missing.py:Agent", *_bench(root)])
    assert "apply to outside agents" in _error(["eval", "--task", "coverage", "--agent", "random", "--agent-arg", "a=1", *_bench(root)])
    assert "seeds each episode's agent itself" in _error(["rollout", "--house", "h.json", "--agent", "m:F", "--agent-arg", "seed=1"])
    assert "is a built-in agent's" in _error(["eval", "--task", "coverage", "--agent", f"{EXAMPLE_AGENT}:BumpTurnAgent", "--label", "random", *_bench(root)])
    path = tmp_path / "wild.py"
    path.write_text("class Wild:\n    def reset(self, obs, info): pass\n    def act(self, obs): return 7\n")
    assert "act() returned 7, not an action id in 0..5" in _error(["eval", "--task", "coverage", "--agent", f"{path}:Wild", "--out", tmp_path / "w", *_bench(root)])


def test_the_python_api_returns_what_eval_json_prints(bench_set, agent_file, monkeypatch):
    import explorenav
    from explorenav.api import factory_spec

    root, _ = bench_set
    out = root / "api"
    spec = f"{agent_file}:BumpTurnAgent"
    got = explorenav.evaluate(spec, "coverage", episodes=2, steps=12, runs=1, out=out, agent_args={"turns": 4}, episodes_file=root / "episodes.json")
    printed = _eval_json(["--agent", spec, "--agent-arg", "turns=4", "--out", out, *_bench(root, episodes=2)])
    assert got == printed and got["episodes"] == 2
    monkeypatch.syspath_prepend(str(agent_file.parent))
    from my_agent import BumpTurnAgent

    assert factory_spec(BumpTurnAgent) == "my_agent:BumpTurnAgent"  # a class names its module for the workers
    with pytest.raises(ExploreNavError, match="top level"):
        factory_spec(lambda seed: None)


def test_gymnasium_makes_the_env_in_a_fresh_interpreter_without_importing_explorenav():
    code = (
        "import sys, gymnasium\n"
        "assert 'explorenav' not in sys.modules\n"
        f"env = gymnasium.make('explorenav:ExploreNav-v0', houses=[{str(EXAMPLE_HOUSE)!r}], max_steps=3)\n"
        "obs, info = env.reset(seed=0)\n"
        "print(sorted(obs), info['house_id'])\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd="/")
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.split() == ["['bump',", "'coarse_map',", "'depth',", "'fine_map',", "'pose_estimate',", "'rgb']", "example_two_rooms"]


def test_houses_schema_accepts_the_example_house_and_names_bad_fields(tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    from explorenav.houses.schema import load_house

    r = runner.invoke(app, ["houses", "schema"])
    assert r.exit_code == 0, r.output
    schema = json.loads(r.stdout)
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    example = json.loads(EXAMPLE_HOUSE.read_text())
    assert list(validator.iter_errors(example)) == [] and load_house(EXAMPLE_HOUSE).id == "example_two_rooms"
    generated = json.loads(save(two_rooms(), tmp_path).read_text())
    assert list(validator.iter_errors(generated)) == []
    example["rooms"][0]["floor_rgb"] = [1.5, 0.2, 0.2]  # colours are in [0, 1]
    assert [list(e.absolute_path) for e in validator.iter_errors(example)] == [["rooms", 0, "floor_rgb", 0]]


def _train_sb3(path: Path, recurrent: bool) -> None:
    """A few hundred (Recurrent)PPO steps on ExploreNav-v0, small networks (as docs/python.md, only smaller)."""
    import gymnasium as gym
    import torch

    pytest.importorskip("stable_baselines3")
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny networks on a shared machine: one thread is fastest
    try:
        env = gym.make("ExploreNav-v0", houses=[str(EXAMPLE_HOUSE)], max_steps=100)
        small = {"net_arch": [16], "features_extractor_kwargs": {"cnn_output_dim": 16}}
        algo, policy = (RecurrentPPO, "MultiInputLstmPolicy") if recurrent else (PPO, "MultiInputPolicy")
        kwargs = {**small, "lstm_hidden_size": 16} if recurrent else small
        model = algo(policy, env, n_steps=100, batch_size=50, n_epochs=1, seed=0, device="cpu", policy_kwargs=kwargs)
        model.learn(total_timesteps=200)
        model.save(path)
        env.close()
    finally:
        torch.set_num_threads(threads)


def test_an_sb3_recurrent_policy_is_evaluated_the_same_with_workers_or_not(bench_set, tmp_path):
    """A RecurrentPPO policy (docs/python.md's test trains and evaluates a plain PPO one)."""
    root, _ = bench_set
    zip_path = tmp_path / "policy.zip"
    _train_sb3(zip_path, recurrent=True)
    sampled = _eval_json(["--agent", f"sb3:{zip_path}", "--out", tmp_path / "two", *_bench(root, episodes=2, steps=10, workers=2)])
    again = _eval_json(["--agent", f"sb3:{zip_path}", "--out", tmp_path / "one", *_bench(root, episodes=2, steps=10)])
    assert sampled["by_eta"]["0.00"]["final_by_episode"] == again["by_eta"]["0.00"]["final_by_episode"]  # seeded per episode
    argmax = _eval_json(["--agent", f"sb3:{zip_path}#argmax", "--out", tmp_path / "argmax", *_bench(root, episodes=2, steps=10)])
    assert argmax["episodes"] == 2 and argmax["agent"].endswith("#argmax")
    from explorenav.agents import agent_label

    assert agent_label(argmax["agent"]) == "sb3-policy-argmax"  # its default results label


def test_a_missing_sb3_extra_is_named(monkeypatch, tmp_path):
    import builtins

    real_import = builtins.__import__

    def no_sb3(name, *args, **kwargs):
        if name.split(".")[0] in ("stable_baselines3", "sb3_contrib"):
            raise ImportError(f"No module named {name!r}", name=name)
        return real_import(name, *args, **kwargs)

    zip_path = tmp_path / "policy.zip"
    zip_path.write_bytes(b"PK")
    monkeypatch.setattr(builtins, "__import__", no_sb3)
    from explorenav.agents.sb3 import load_sb3_policy

    load_sb3_policy.cache_clear()
    with pytest.raises(ExploreNavError, match=r"need the \[sb3\] extra .*pip install 'explorenav\[sb3\]'"):
        load_sb3_policy(str(zip_path), "digest")
