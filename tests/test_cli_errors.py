"""Bad input is a one-line error before any work, and --json prints only JSON on stdout."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import cli_error as _error
from conftest import save, two_rooms
from learn_helpers import FakeDemoDataset, tiny_sets
from typer.testing import CliRunner

from explorenav.cli import app
from explorenav.errors import ExploreNavError
from explorenav.learn.train import train

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def a_file(tmp_path) -> Path:
    f = tmp_path / "taken"
    f.write_text("keep me")
    return f


@pytest.mark.parametrize(
    "args",
    [
        ["houses", "generate", "--split", "test", "--count", "1"],
        ["rollout", "--agent", "random", "--house", "HOUSE", "--steps", "5"],
        ["eval", "--task", "coverage", "--agent", "random", "--episodes", "1", "--runs", "1", "--steps", "5"],
        ["figures"],
        ["train", "--recipe", str(ROOT / "recipes/cpu/rl_map_rgb.yaml")],
        ["demos", "replay", "DEMOS"],
    ],
    ids=["houses-generate", "rollout", "eval", "figures", "train", "demos-replay"],
)
def test_out_on_an_existing_file_is_refused_before_any_work(args, a_file, tmp_path):
    house = save(two_rooms(), tmp_path)
    args = [str(house) if a == "HOUSE" else str(tmp_path / "d.jsonl") if a == "DEMOS" else a for a in args]
    assert "exists and is not a folder" in _error([*args, "--out", a_file])
    assert a_file.read_text() == "keep me"


def test_file_outputs_refuse_a_folder_and_a_file_parent(tmp_path, a_file):
    assert "is a folder, not a file" in _error(["demos", "generate", "--count", "1", "--out", tmp_path])
    assert "is a file, not a folder" in _error(["demos", "generate", "--count", "1", "--out", a_file / "demos.jsonl"])


def test_impossible_numbers_are_one_line_errors(tmp_path):
    house = save(two_rooms(), tmp_path)
    assert "--seed must be non-negative" in _error(["houses", "generate", "--split", "test", "--count", "1", "--seed", "-1", "--out", tmp_path / "h"])
    assert "--seed must be non-negative" in _error(["rollout", "--agent", "random", "--house", house, "--seed", "-3", "--out", tmp_path / "r"])
    assert "--steps must be at least 1" in _error(["bench", "env", "--house", house, "--steps", "0"])
    assert "--seed must be non-negative, got -5" in _error(["demos", "generate", "--count", "1", "--seed", "-5", "--workers", "1", "--houses", tmp_path,
                                                            "--out", tmp_path / "d.jsonl"])  # fmt: skip
    assert "--seed must be non-negative, got -5" in _error(["demos", "record", "--house", house, "--seed", "-5", "--out", tmp_path / "rec.jsonl"])
    assert not any((tmp_path / p).exists() for p in ("h", "r", "d.jsonl", "rec.jsonl"))


def test_eval_refuses_silent_clamps(tmp_path):
    episodes = tmp_path / "episodes.json"
    houses = tmp_path / "houses"
    save(two_rooms(), houses)
    base = ["eval", "--episodes-file", episodes, "--house-dir", houses, "--runs", "1", "--steps", "5", "--out", tmp_path / "res"]
    assert "has only 5" in _error([*base, "--task", "coverage", "--agent", "random", "--episodes", "100000"])
    assert "--noise is empty" in _error([*base, "--task", "noise", "--agent", "random", "--noise", ""])
    episodes.write_bytes(b"\xff\xfe{")  # a damaged episode set: named, with what to do
    assert f"{episodes}: unreadable episode set (UnicodeDecodeError); delete it to rebuild it" in _error([*base, "--task", "coverage", "--agent", "random"])
    assert not (tmp_path / "res").exists()


def test_missing_init_checkpoint_writes_nothing(two_rooms_path, tmp_path):
    sets = tiny_sets(two_rooms_path, steps=10, rollouts=1, bc=False) + ["ppo.init=/missing/ckpt.pt"]
    with pytest.raises(ExploreNavError, match="ppo.init: checkpoint /missing/ckpt.pt not found"):
        train(ROOT / "recipes/cpu/rl_map_rgb.yaml", sets, tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()  # a plain re-run is not refused as "already holds a run"


def test_meta_is_strict_json_when_validation_is_empty(two_rooms_path, tmp_path, capsys):
    ds = FakeDemoDataset(n_demos=3, demo_len=30)
    ds.split = {"train": [0, 1, 2], "val": []}
    sets = tiny_sets(two_rooms_path, ppo=False)
    train(ROOT / "recipes/cpu/il_map_rgb.yaml", sets, tmp_path / "run", demo_dataset=ds, progress=False)
    def no_constants(name):
        raise ValueError(f"{name} is not JSON")
    meta = json.loads((tmp_path / "run/meta.json").read_text(), parse_constant=no_constants)
    assert meta["stages"]["bc"]["last"]["val_accuracy"] is None
    for line in (tmp_path / "run/bc/metrics.jsonl").read_text().splitlines():
        json.loads(line, parse_constant=no_constants)
    assert "no validation windows" in capsys.readouterr().err


def test_non_finite_checkpoint_weights_are_refused_on_load(tmp_path):
    from explorenav.tasks.agents import make_agent
    from explorenav.learn.checkpoint import save_checkpoint
    from explorenav.learn.policy import PolicyNet
    from explorenav.learn.recipe import ModelConfig

    cfg = ModelConfig(variant="map", encoder="small")
    state = PolicyNet(cfg, load_pretrained=False).state_dict()
    state["fuse.0.weight"][0, 0] = float("nan")
    path = tmp_path / "run" / "ppo" / "last.pt"
    save_checkpoint(path, {"stage": "ppo", "model_config": cfg.model_dump(mode="json"), "rgb_size": 80, "model": state})
    with pytest.raises(ExploreNavError, match=r"weights are not finite \(fuse.0.weight"):
        make_agent(str(path))
    assert torch.isnan(state["fuse.0.weight"][0, 0])


def test_train_resume_refuses_a_checkpoint_whose_weights_are_not_finite(two_rooms_path, tmp_path):
    """At load, as eval does: not after an iteration on them, calling the NaN file "the last good checkpoint"."""
    from explorenav.learn.checkpoint import save_checkpoint

    sets = tiny_sets(two_rooms_path, steps=10, rollouts=1, bc=False) + ["ppo.total_steps=30", "ppo.checkpoint_every=1"]
    run = tmp_path / "run"

    def killed_after_the_first_iteration(trainer):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(ROOT / "recipes/cpu/rl_map_rgb.yaml", sets, run, progress=False, hooks={"after_iteration": killed_after_the_first_iteration})
    last = run / "ppo" / "last.pt"
    data = torch.load(last, weights_only=True)
    name = next(k for k, v in data["model"].items() if v.is_floating_point())
    data["model"][name].view(-1)[0] = float("inf")
    save_checkpoint(last, {k: v for k, v in data.items() if k != "format"})
    before, metrics = last.read_bytes(), (run / "ppo" / "metrics.csv").read_text()
    with pytest.raises(ExploreNavError, match=rf"ppo checkpoint {last}: weights are not finite \({name} holds NaN or Inf\)"):
        train(ROOT / "recipes/cpu/rl_map_rgb.yaml", sets, run, resume=True, progress=False)
    assert last.read_bytes() == before and (run / "ppo" / "metrics.csv").read_text() == metrics  # no iteration ran


def test_demos_import_that_keeps_nothing_fails(tmp_path):
    bad = tmp_path / "in.jsonl"
    bad.write_text('{"not": "a demo"}\n')
    save(two_rooms(), tmp_path / "houses")
    assert "kept none of the 1 records" in _error(["demos", "import", bad, "--houses", tmp_path / "houses", "--out", tmp_path / "out.jsonl"])
    assert not (tmp_path / "out.jsonl").exists()


def _json_stdout(args: list[str], cwd: Path) -> dict:
    r = subprocess.run([sys.executable, "-m", "explorenav.cli", *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout)  # nothing but one JSON document


def test_json_commands_print_only_json(tmp_path):
    from explorenav.demos.generate import generate_demos
    from explorenav.demos.schema import write_demos

    houses = tmp_path / "houses"
    save(two_rooms(), houses)
    write_demos(tmp_path / "demos.jsonl", generate_demos(houses, count=2, seed=0, workers=1, max_steps=110))
    common = ["--episodes-file", tmp_path / "ep.json", "--house-dir", houses, "--runs", "1", "--steps", "6", "--episodes", "2", "--workers", "1"]
    assert _json_stdout(["eval", "--task", "coverage", "--agent", "random", *common, "--out", tmp_path / "res", "--json"], tmp_path)["episodes"] == 2
    assert _json_stdout(["demos", "replay", tmp_path / "demos.jsonl", "--houses", houses, "--out", tmp_path / "ds", "--workers", "1", "--json"], tmp_path)["kept"] == 2
    assert _json_stdout(["houses", "stats", houses, "--json"], tmp_path)["count"] == 1
    assert _json_stdout(["demos", "stats", tmp_path / "demos.jsonl", "--json"], tmp_path)
    assert _json_stdout(["bench", "env", "--house", houses / "two_rooms.json", "--steps", "20", "--json"], tmp_path)["steps"] == 20
    recipe = Path(__file__).parents[1] / "recipes/cpu/il_rl_map_rgb.yaml"
    sets = [a for s in tiny_sets(houses / "two_rooms.json", steps=40, rollouts=1, bc=False) for a in ("--set", s)]
    assert _json_stdout(["bench", "train", "--recipe", recipe, *sets, "--steps", "40", "--json"], tmp_path)["steps"] == 40


def test_downstream_tasks_reject_coverage_options(tmp_path):
    assert "--episodes apply to the coverage tasks" in _error(["eval", "--task", "spl", "--agent", "random", "--episodes", "3", "--out", tmp_path / "s"])
    assert not (tmp_path / "s").exists()


def test_study_run_with_deps_needs_only():
    assert "--with-deps needs --only" in _error(["study", "run", ROOT / "recipes/study/paper.yaml", "--with-deps"])
