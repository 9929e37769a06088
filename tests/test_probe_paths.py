"""`explorenav probe paths`: one checkpoint, the same episodes, through PPO's rollout and the evaluation loop."""

from __future__ import annotations

import json

import pytest
import torch
from typer.testing import CliRunner

from conftest import cli_error, two_house_split
from explorenav.cli import app
from explorenav.learn.checkpoint import save_checkpoint
from explorenav.learn.policy import PolicyNet
from explorenav.learn.recipe import ModelConfig
from explorenav.tasks.paths_probe import episode_seeds, play_training

PATH_KEYS = {"group", "mean_coverage_m2", "mean_collisions", "coverage_m2", "collisions", "house_ids", "wall_s"}
PAIRED_KEYS = {"mean", "higher", "lower", "sign_test_p", "per_episode"}


@pytest.fixture
def setting(tmp_path):
    """A two-house train split (two_rooms, box) under tmp_path/houses and a random map_rgb policy checkpoint."""
    two_house_split(tmp_path, "train")
    torch.manual_seed(0)
    cfg = ModelConfig(variant="map_rgb", encoder="small")
    net = PolicyNet(cfg, load_pretrained=False)
    ckpt = tmp_path / "policy.pt"
    save_checkpoint(ckpt, {"stage": "ppo", "model_config": cfg.model_dump(mode="json"), "rgb_size": 80, "model": net.state_dict()})
    return tmp_path, ckpt, net.eval()


def test_batched_and_single_env_training_paths_agree_episode_by_episode(setting):
    tmp_path, _, net = setting
    kwargs = {"house_dir": str(tmp_path / "houses"), "split": "train", "max_steps": 12, "image_size": 80}
    seeds, rng_seeds = episode_seeds(0, 4), [11, 12, 13, 14]
    batched = play_training(net, kwargs, seeds, rng_seeds, 12, 4)
    single = play_training(net, kwargs, seeds, rng_seeds, 12, 1)
    assert batched == single
    assert {e["house_id"] for e in batched} <= {"box", "two_rooms"} and all(e["true_coverage_m2"] > 0 for e in batched)
    assert play_training(net, kwargs, seeds, [21, 22, 23, 24], 12, 4) != batched  # other action streams, other episodes


def test_json_report_has_its_keys_and_json_prints_only_json(setting):
    tmp_path, ckpt, _ = setting
    out = tmp_path / "probe" / "paths.json"
    r = CliRunner().invoke(app, ["probe", "paths", "--agent", str(ckpt), "--house-dir", str(tmp_path / "houses"), "--episodes", "4",
                                 "--steps", "10", "--group", "2", "--seed", "1", "--out", str(out), "--json"])  # fmt: skip
    assert r.exit_code == 0, r.output
    report = json.loads(r.stdout)  # nothing but the JSON on stdout
    assert json.loads(out.read_text()) == report
    assert report["episode_seeds"] == [100000, 100001, 100002, 100003]
    assert set(report["paths"]) == {"training", "training_single", "evaluation"}
    for name, p in report["paths"].items():
        assert set(p) == PATH_KEYS and len(p["coverage_m2"]) == len(p["collisions"]) == 4, name
    assert report["paths"]["training"]["group"] == 2 and report["paths"]["training_single"]["group"] == 1
    assert report["batched_equals_single"] is True and report["same_houses"] is True
    for key in ("coverage_m2", "collisions"):
        d = report["difference_evaluation_minus_training"][key]
        assert set(d) == PAIRED_KEYS and 0 < d["sign_test_p"] <= 1
        ev, tr = report["paths"]["evaluation"][key], report["paths"]["training"][key]
        assert d["per_episode"] == pytest.approx([a - b for a, b in zip(ev, tr)])


def test_episodes_not_a_multiple_of_group_is_one_line_and_writes_nothing(setting):
    tmp_path, ckpt, _ = setting
    out = tmp_path / "paths.json"
    msg = cli_error(["probe", "paths", "--agent", ckpt, "--house-dir", tmp_path / "houses", "--episodes", 5, "--group", 2, "--out", out])
    assert "--episodes 5 is not a multiple of --group 2" in msg and not out.exists()
    msg = cli_error(["probe", "paths", "--agent", tmp_path / "nope.pt", "--house-dir", tmp_path / "houses", "--episodes", 2, "--group", 2, "--out", out])
    assert "nope.pt: no such file" in msg and not out.exists()
    msg = cli_error(["probe", "paths", "--agent", ckpt, "--house-dir", tmp_path / "houses", "--split", "test", "--episodes", 2, "--group", 2, "--out", out])
    assert "contains no house files" in msg or "no such house directory" in msg
    assert not out.exists()
