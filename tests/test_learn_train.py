"""Training (learn/train.py): smoke runs of every recipe, resume after a kill, NaN stops, init, continue, ship."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from learn_helpers import FakeDemoDataset, tiny_sets

import explorenav.learn.ppo as ppo_mod
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.errors import ExploreNavError
from explorenav.learn.agent import PolicyAgent
from explorenav.learn.train import train

torch.set_num_threads(1)  # the learner's setting on small machines; 2 threads on a busy 2-core box crawl

ROOT = Path(__file__).resolve().parent.parent
RECIPES = sorted(p for p in (ROOT / "recipes").rglob("*.yaml") if p.parent.name != "study")


def _kinds(path: Path) -> list[str]:
    return [s["kind"] for s in yaml.safe_load(path.read_text())["stages"]]


@pytest.fixture(scope="module")
def demos():
    return FakeDemoDataset(n_demos=4, demo_len=30)


@pytest.mark.parametrize("recipe", RECIPES, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_recipe_smoke_run(recipe, two_rooms_path, tmp_path, demos):
    kinds = _kinds(recipe)
    out = tmp_path / "run"
    sets = tiny_sets(two_rooms_path, bc="bc" in kinds, ppo="ppo" in kinds)
    if "init_mode: continue" in recipe.read_text():
        sets.append("ppo.init_mode=weights")  # a tiny budget cannot continue a 1.6M-step run (tested on its own below)
    summary = train(recipe, sets, out, demo_dataset=demos, progress=False)
    meta = json.loads((out / "meta.json").read_text())
    assert list(meta["stages"]) == kinds and all(s["status"] == "done" for s in meta["stages"].values())
    assert meta["seed"] == 0 and meta["code_version"]
    assert all(s["cpus"] >= 1 and s["host"] for s in meta["stages"].values())  # what `study plan` credits its speed to
    resolved = yaml.safe_load((out / "recipe.resolved.yaml").read_text())
    assert resolved["env"]["houses"] == [str(two_rooms_path)] and resolved["model"]["encoder"] == "small"
    if "bc" in kinds:
        rows = [json.loads(x) for x in (out / "bc/metrics.jsonl").read_text().splitlines()]
        assert rows and {"train_accuracy", "val_accuracy", "best_val_accuracy"} <= set(rows[-1])
        assert (out / "bc/metrics.csv").read_text().startswith("epoch,")
        assert (out / "bc/best.pt").is_file()
    if "ppo" in kinds:
        rows = [json.loads(x) for x in (out / "ppo/metrics.jsonl").read_text().splitlines()]
        assert [r["iteration"] for r in rows] == [1] and rows[0]["steps"] == 160
        assert all(np.isfinite(rows[0][k]) for k in ("pg_loss", "value_loss", "entropy", "true_coverage_m2", "reward_mean"))
        assert rows[0]["true_coverage_m2"] > 0
    ckpt = out / ("ppo/last.pt" if "ppo" in kinds else "bc/best.pt")
    assert summary["stages"][kinds[-1]]["checkpoint"] == str(ckpt)
    agent = PolicyAgent(ckpt, seed=0)
    env = ExploreNavEnv(houses=(str(two_rooms_path),), max_steps=3)
    obs, info = env.reset(seed=0)
    agent.reset(obs, info)
    assert 0 <= agent.act(obs) < 6


def test_resnet18_paper_recipe_runs_a_few_steps(two_rooms_path, tmp_path):
    sets = tiny_sets(two_rooms_path, steps=20, rollouts=1, bc=False)
    sets = [s for s in sets if not s.startswith("model.encoder")] + ["ppo.epochs=1", "ppo.init=scratch"]
    train(ROOT / "recipes/paper/rl_rgb.yaml", sets, tmp_path / "run", progress=False)
    data = torch.load(tmp_path / "run/ppo/last.pt", weights_only=True)
    assert data["model_config"]["encoder"] == "resnet18" and "encoders.rgb.net.layer4.1.conv2.weight" in data["model"] and data["counters"]["steps"] == 20



def test_imagenet_weights_flag_loads_the_policy_and_curiosity_resnets(two_rooms_path, tmp_path, demos):
    from explorenav.learn.resnet import ResNet18

    torch.manual_seed(2)
    source = ResNet18()
    weights = tmp_path / "resnet18-imagenet.pth"
    torch.save(source.state_dict(), weights)
    sets = tiny_sets(two_rooms_path, steps=20, rollouts=1, bc=False)
    sets = [s for s in sets if not s.startswith("model.encoder")] + ["ppo.epochs=1", "ppo.init=scratch"]
    train(ROOT / "recipes/paper/rl_rgb.yaml", sets, tmp_path / "run", progress=False, imagenet_weights=weights)
    got = torch.load(tmp_path / "run/ppo/last.pt", weights_only=True)["model"]["encoders.rgb.net.layer4.1.conv2.weight"]
    want = source.state_dict()["layer4.1.conv2.weight"]
    assert (got - want).abs().max() < 1e-3 < (got - ResNet18().state_dict()["layer4.1.conv2.weight"]).abs().max()  # a few lr-1e-5 steps away
    resolved = yaml.safe_load((tmp_path / "run/recipe.resolved.yaml").read_text())
    assert resolved["model"]["imagenet_weights"] == str(weights)

    # the small-encoder curiosity recipe takes them for its frozen features only
    small = tiny_sets(two_rooms_path, steps=20, rollouts=1) + ["ppo.epochs=1"]
    shared_bc = tiny_sets(two_rooms_path, steps=20, rollouts=1, bc=False) + ["ppo.epochs=1"]  # it reuses the shipped BC stage
    train(ROOT / "recipes/cpu/il_rl_curiosity.yaml", shared_bc, tmp_path / "cur", progress=False, imagenet_weights=weights)
    resolved = yaml.safe_load((tmp_path / "cur/recipe.resolved.yaml").read_text())
    assert resolved["model"]["imagenet_weights"] is None
    assert [s for s in resolved["stages"] if s["kind"] == "ppo"][0]["reward"]["curiosity"]["weights"] == str(weights)

    # and a recipe with no ResNet-18 refuses them, writing nothing
    with pytest.raises(ExploreNavError, match="no ResNet-18") as err:
        train(ROOT / "recipes/cpu/il_rl_map_rgb.yaml", small, tmp_path / "none", demo_dataset=demos, progress=False, imagenet_weights=weights)
    assert "\n" not in str(err.value) and not (tmp_path / "none").exists()


# -- resume -----------------------------------------------------------------------------------------
RESUME_RECIPE = """
seed: 3
env: {max_steps: 40}
model: {variant: map_rgb, encoder: small, use_bump: true}
stages:
  - {kind: bc, epochs: 2, batch_windows: 2, window_segments: 2, torch_threads: 1}
  - kind: ppo
    total_steps: 160
    n_envs: 1
    rollouts_per_env: 1
    workers: 0
    epochs: 2
    checkpoint_every: 2
    torch_threads: 1
"""


class Killed(Exception):
    """Stands for SIGKILL: nothing after the raise point runs, and train() records nothing."""


def _kill_at(counter: str, when: int):
    def hook(trainer):
        if getattr(trainer, counter) == when:
            raise Killed()

    return hook


def _state(path):
    return torch.load(path, weights_only=True)["model"]


def _rows(path):
    drop = {"time_s", "steps_per_s"}
    return [{k: v for k, v in json.loads(x).items() if k not in drop} for x in Path(path).read_text().splitlines()]


def test_resume_after_kill_equals_uninterrupted_run(two_rooms_path, tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RESUME_RECIPE)
    sets = [f"env.houses=[{two_rooms_path}]"]
    ds = FakeDemoDataset(n_demos=4, demo_len=30)
    train(recipe, sets, tmp_path / "a", demo_dataset=ds, progress=False)

    b = tmp_path / "b"
    with pytest.raises(Killed):  # killed after bc epoch 1 (its checkpoint is on disk)
        train(recipe, sets, b, demo_dataset=ds, progress=False, hooks={"after_epoch": _kill_at("epoch", 1)})
    with pytest.raises(ExploreNavError, match="already holds a run"):
        train(recipe, sets, b, demo_dataset=ds, progress=False)
    with pytest.raises(ExploreNavError, match="differs from the one .* at stages.1.lr"):
        train(recipe, sets + ["ppo.lr=0.1"], b, resume=True, demo_dataset=ds, progress=False)
    with pytest.raises(Killed):  # killed after ppo iteration 3: the last checkpoint is iteration 2's
        train(recipe, sets, b, resume=True, demo_dataset=ds, progress=False, hooks={"after_iteration": _kill_at("iteration", 3)})
    assert torch.load(b / "ppo/last.pt", weights_only=True)["counters"]["iteration"] == 2
    assert [r["iteration"] for r in _rows(b / "ppo/metrics.jsonl")] == [1, 2, 3]
    meta = json.loads((b / "meta.json").read_text())
    assert meta["stages"]["bc"]["status"] == "done" and meta["stages"]["ppo"]["status"] == "running"
    log, ckpt, meta_bytes = b / "ppo/metrics.jsonl", (b / "ppo/last.pt").read_bytes(), (b / "meta.json").read_bytes()
    kept = log.read_bytes()
    for damage in (b'{"iteration": 2, "st', b"[2]"):  # a damaged row before the checkpoint: one line, nothing touched
        log.write_bytes(b"\n".join([kept.splitlines()[0], damage, *kept.splitlines()[2:]]) + b"\n")
        damaged = log.read_bytes()
        with pytest.raises(ExploreNavError, match=r"metrics.jsonl line 2: not a metrics row") as err:
            train(recipe, sets, b, resume=True, demo_dataset=ds, progress=False)
        assert "\n" not in str(err.value) and log.read_bytes() == damaged and (b / "ppo/last.pt").read_bytes() == ckpt
        assert (b / "meta.json").read_bytes() == meta_bytes
    log.write_bytes(kept)
    train(recipe, sets, b, resume=True, demo_dataset=ds, progress=False)

    for name in ("bc/best.pt", "bc/last.pt", "ppo/last.pt"):
        sa, sb = _state(tmp_path / "a" / name), _state(b / name)
        assert sa.keys() == sb.keys()
        for k in sa:
            assert torch.equal(sa[k], sb[k]), (name, k)
    assert _rows(tmp_path / "a/ppo/metrics.jsonl") == _rows(b / "ppo/metrics.jsonl")  # no iteration lost or repeated
    assert _rows(tmp_path / "a/bc/metrics.jsonl") == _rows(b / "bc/metrics.jsonl")
    for stage, first in (("ppo", "iteration,steps,"), ("bc", "epoch,updates,")):  # one column order, resumed or not
        header = (b / stage / "metrics.csv").read_text().splitlines()[0]
        assert header == (tmp_path / "a" / stage / "metrics.csv").read_text().splitlines()[0] and header.startswith(first)
    ca = torch.load(tmp_path / "a/ppo/last.pt", weights_only=True)
    cb = torch.load(b / "ppo/last.pt", weights_only=True)
    assert ca["counters"]["steps"] == cb["counters"]["steps"] == 160
    assert all(torch.equal(ca["optimizer"]["state"][i]["exp_avg"], cb["optimizer"]["state"][i]["exp_avg"]) for i in ca["optimizer"]["state"])
    assert json.loads((b / "meta.json").read_text())["stages"]["ppo"]["status"] == "done"


def test_resume_may_change_threads_and_unfinished_budgets_only(two_rooms_path, tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RESUME_RECIPE)
    sets = [f"env.houses=[{two_rooms_path}]", f"bc.demos={tmp_path / 'no_demos_here'}"]
    run = tmp_path / "run"
    with pytest.raises(Killed):
        train(recipe, sets, run, demo_dataset=FakeDemoDataset(n_demos=4, demo_len=30), progress=False,
              hooks={"after_iteration": _kill_at("iteration", 2)})  # fmt: skip
    with pytest.raises(ExploreNavError, match="bc.* already finished"):
        train(recipe, sets + ["bc.epochs=3"], run, resume=True, progress=False)
    with pytest.raises(ExploreNavError, match="differs .* at stages.1.epochs"):
        train(recipe, sets + ["ppo.epochs=3"], run, resume=True, progress=False)
    # bc is done, so its (missing) demos are not needed; threads and the ppo budget may change
    out = train(recipe, sets + ["ppo.total_steps=240", "ppo.torch_threads=2"], run, resume=True, progress=False)
    assert out["stages"]["ppo"]["status"] == "done"
    assert torch.load(run / "ppo/last.pt", weights_only=True)["counters"]["steps"] == 240
    meta = json.loads((run / "meta.json").read_text())
    assert meta["resumed"][-1]["changes"] == {"stages.1.total_steps": [160, 240], "stages.1.torch_threads": [1, 2]}
    assert "total_steps: 240" in (run / "recipe.resolved.yaml").read_text()


def test_nan_loss_stops_and_keeps_last_good_checkpoint(two_rooms_path, tmp_path, monkeypatch):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RESUME_RECIPE)
    calls = {"n": 0}
    real = ppo_mod.ppo_loss

    def poisoned(*args, **kw):
        loss, stats = real(*args, **kw)
        calls["n"] += 1
        return (loss * float("nan") if calls["n"] > 4 else loss), stats  # iteration 1 = 2 chunks x 2 epochs

    monkeypatch.setattr(ppo_mod, "ppo_loss", poisoned)
    out = tmp_path / "run"
    sets = [f"env.houses=[{two_rooms_path}]", "ppo.checkpoint_every=1", "bc.max_updates=2"]
    with pytest.raises(ExploreNavError) as err:
        train(recipe, sets, out, demo_dataset=FakeDemoDataset(n_demos=3, demo_len=20), progress=False)
    msg = str(err.value)
    assert "nan" in msg and "iteration 2" in msg and "last good checkpoint" in msg and "\n" not in msg
    data = torch.load(out / "ppo/last.pt", weights_only=True)
    assert data["counters"]["iteration"] == 1
    assert all(torch.isfinite(v).all() for v in data["model"].values() if v.is_floating_point())
    meta = json.loads((out / "meta.json").read_text())
    assert meta["stages"]["ppo"]["status"] == "failed" and "nan" in meta["stages"]["ppo"]["error"]
    PolicyAgent(out / "ppo/last.pt")  # the kept checkpoint is usable


def test_ppo_init_from_bc_checkpoint(two_rooms_path, tmp_path, monkeypatch):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RESUME_RECIPE)
    seen = {}
    real = ppo_mod.PPOTrainer.collect

    def spy(self, iteration):
        if iteration == 0:
            seen["w"] = self.net.fuse[0].weight.detach().clone()
        return real(self, iteration)

    monkeypatch.setattr(ppo_mod.PPOTrainer, "collect", spy)
    sets = [f"env.houses=[{two_rooms_path}]", "ppo.total_steps=40", "bc.max_updates=3"]
    train(recipe, sets, tmp_path / "run", demo_dataset=FakeDemoDataset(n_demos=3, demo_len=20), progress=False)
    assert torch.equal(seen["w"], _state(tmp_path / "run/bc/best.pt")["fuse.0.weight"])


def test_bc_keeps_the_best_validation_checkpoint(two_rooms_path, tmp_path, monkeypatch):
    import explorenav.learn.bc as bc_mod

    scores = iter([0.3, 0.6, 0.5])
    monkeypatch.setattr(bc_mod.BCTrainer, "evaluate", lambda self: (next(scores), 10))
    states = {}
    hook = {"after_epoch": lambda tr: states.__setitem__(tr.epoch, {k: v.clone() for k, v in tr.net.state_dict().items()})}
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RESUME_RECIPE)
    out = tmp_path / "run"
    sets = [f"env.houses=[{two_rooms_path}]", "bc.epochs=3", "ppo.total_steps=40"]
    train(recipe, sets, out, demo_dataset=FakeDemoDataset(n_demos=3, demo_len=20), progress=False, hooks=hook)
    best = torch.load(out / "bc/best.pt", weights_only=True)
    assert best["counters"]["best_epoch"] == 2 and best["counters"]["best_val_accuracy"] == 0.6
    assert all(torch.equal(best["model"][k], states[2][k]) for k in best["model"])
    assert not all(torch.equal(best["model"][k], states[3][k]) for k in best["model"])
    rows = _rows(out / "bc/metrics.jsonl")
    assert [r["val_accuracy"] for r in rows] == [0.3, 0.6, 0.5] and rows[-1]["best_epoch"] == 2
    assert all(0 <= r["train_accuracy"] <= 1 for r in rows)


def test_cuda_request_without_cuda_is_one_line_error(tmp_path, two_rooms_path):
    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    with pytest.raises(ExploreNavError, match="no CUDA device"):
        train(ROOT / "recipes/paper/rl_map_rgb.yaml", [], tmp_path / "x", progress=False)
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize(
    "sets, msg",
    [
        (["model.encoder=resnet18", "model.imagenet_weights=nowhere.pth"], "model.imagenet_weights: nowhere.pth not found"),
        (["env.houses=[nowhere.json]"], "env.houses: nowhere.json not found"),
        (["env.split=nosuchsplit"], "nosuchsplit"),
        (["bc.demos=nowhere/demos"], "bc.demos: demo dataset nowhere/demos not found"),
    ],
)
def test_missing_inputs_fail_before_anything_is_written(tmp_path, two_rooms_path, sets, msg):
    base = [] if any(s.startswith("env.") for s in sets) else [f"env.houses=[{two_rooms_path}]"]
    with pytest.raises(ExploreNavError) as err:
        train(ROOT / "recipes/cpu/il_rl_map_rgb.yaml", base + sets, tmp_path / "out", progress=False)
    assert msg in str(err.value) and "\n" not in str(err.value)
    assert not (tmp_path / "out").exists()


def _differences(a, b, where=""):
    """Paths at which two checkpoint payloads differ (tensors compared exactly)."""
    if isinstance(a, dict) and isinstance(b, dict):
        keys = set(a) | set(b)
        return [d for k in sorted(keys, key=str) for d in (_differences(a.get(k), b.get(k), f"{where}.{k}") if k in a and k in b else [f"{where}.{k}"])]
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return [f"{where}[len]"] if len(a) != len(b) else [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{where}[{i}]")]
    if isinstance(a, torch.Tensor):
        return [] if isinstance(b, torch.Tensor) and torch.equal(a, b) else [where]
    return [] if a == b else [where]


def test_two_fresh_runs_write_the_same_checkpoint_but_for_wall_time(two_rooms_path, tmp_path):
    import random

    sets = tiny_sets(two_rooms_path, steps=10, rollouts=1, bc=False) + ["ppo.init=scratch"]
    for name in ("a", "b"):
        random.seed(name)  # whatever the process did before must not leak into the checkpoint
        np.random.seed(len(name) + ord(name))
        train(ROOT / "recipes/cpu/rl_map_rgb.yaml", sets, tmp_path / name, progress=False)
    a, b = (torch.load(tmp_path / n / "ppo/last.pt", weights_only=False) for n in ("a", "b"))
    assert _differences(a, b) == [".counters.elapsed_s"]


def test_progress_off_a_terminal_is_plain_lines_on_stderr(capsys, monkeypatch):
    """A line at the start, one a minute, one at the end: a run shorter than a minute is not silent until it ends."""
    from explorenav.progress import LiveProgress

    p = LiveProgress("ppo", 4000, 0, enabled=True)  # pytest's stdout is not a terminal
    assert capsys.readouterr().err.startswith("ppo: 0/4,000 steps (0.0%)")
    p.update(1000)
    assert capsys.readouterr().err == ""  # within the minute
    monkeypatch.setattr(LiveProgress, "LINE_EVERY_S", 0.0)
    p.update(2000, "cov 12.0 m²")
    p.close()
    out = capsys.readouterr()
    lines = out.err.strip().splitlines()
    assert out.out == "" and len(lines) == 2
    assert lines[0].startswith("ppo: 2,000/4,000 steps (50.0%)") and "ETA" in lines[0] and lines[0].endswith("; cov 12.0 m²")


CONTINUE_RECIPE = """
seed: 5
env: {max_steps: 20}
model: {variant: map, encoder: small}
stages:
  - {kind: ppo, total_steps: 40, n_envs: 1, rollouts_per_env: 1, workers: 0, epochs: 1, seq_len: 10, torch_threads: 1, init: scratch}
"""


def test_ppo_continue_carries_a_finished_run_to_a_larger_budget(two_rooms_path, tmp_path):
    """init_mode continue: a new folder picks up a finished run's whole state; the result equals one longer run."""
    recipe = tmp_path / "r.yaml"
    recipe.write_text(CONTINUE_RECIPE)
    house = [f"env.houses=[{two_rooms_path}]"]
    train(recipe, house, tmp_path / "a", progress=False)
    more = [*house, "ppo.total_steps=80", f"ppo.init={tmp_path / 'a' / 'ppo' / 'last.pt'}", "ppo.init_mode=continue"]
    train(recipe, more, tmp_path / "b", progress=False)
    train(recipe, [*house, "ppo.total_steps=80"], tmp_path / "c", progress=False)
    b, c = _state(tmp_path / "b/ppo/last.pt"), _state(tmp_path / "c/ppo/last.pt")
    assert all(torch.equal(b[k], c[k]) for k in c)
    counters = torch.load(tmp_path / "b/ppo/last.pt", weights_only=True)["counters"]
    assert counters["steps"] == 80 and counters["iteration"] == 4
    assert [json.loads(x)["iteration"] for x in (tmp_path / "b/ppo/metrics.jsonl").read_text().splitlines()] == [3, 4]
    _card_shows_both_budgets(tmp_path / "a", tmp_path / "b", tmp_path / "results")
    with pytest.raises(ExploreNavError, match="leaves nothing to continue"):
        train(recipe, [*house, f"ppo.init={tmp_path / 'c' / 'ppo' / 'last.pt'}", "ppo.init_mode=continue", "ppo.total_steps=80"], tmp_path / "d", progress=False)
    assert not (tmp_path / "d").exists()  # refused before anything is written


def test_a_continued_run_resumes_after_the_run_it_continued_is_shipped(two_rooms_path, tmp_path):
    """A killed init_mode continue run resumes from its own checkpoint: its init, shipped weights only since,
    is not read again, and the result equals one uninterrupted longer run."""
    from explorenav.learn.card import ship_run

    recipe = tmp_path / "r.yaml"
    recipe.write_text(CONTINUE_RECIPE)
    house = [f"env.houses=[{two_rooms_path}]"]
    train(recipe, house, tmp_path / "a", progress=False)
    more = [*house, "ppo.total_steps=80", f"ppo.init={tmp_path / 'a' / 'ppo' / 'last.pt'}", "ppo.init_mode=continue"]
    with pytest.raises(Killed):  # after iteration 4 of 4: the checkpoint on disk is iteration 3's
        train(recipe, more, tmp_path / "b", progress=False, hooks={"after_iteration": _kill_at("iteration", 4)})
    assert len(ship_run(tmp_path / "a")) == 1  # a's last.pt is weights only now
    train(recipe, more, tmp_path / "b", resume=True, progress=False)
    train(recipe, [*house, "ppo.total_steps=80"], tmp_path / "c", progress=False)
    b, c = _state(tmp_path / "b/ppo/last.pt"), _state(tmp_path / "c/ppo/last.pt")
    assert all(torch.equal(b[k], c[k]) for k in c)
    assert train(recipe, more, tmp_path / "b", resume=True, progress=False)["stages"]["ppo"]["status"] == "done (earlier)"


def _card_shows_both_budgets(first, continued, results):
    """The continued run's card: the whole run's iterations, and an evaluation of each budget."""
    from explorenav.agents import agent_label
    from explorenav.learn.card import model_card

    for run, mean in ((first, 7.0), (continued, 9.0)):
        label = agent_label(str(run / "ppo/last.pt"))
        summary = {"episodes": 2, "runs": 3, "by_eta": {"0.00": {"at": {"1000": {"mean": mean, "min": mean - 1, "max": mean + 1}}}}}
        (results / "coverage" / label).mkdir(parents=True)
        (results / "coverage" / label / "summary.json").write_text(json.dumps(summary))
    text = model_card(continued, results)
    assert f"continues `{first / 'ppo/last.pt'}` (ppo.init_mode continue): its 2 iterations (40 steps" in text
    assert "ppo: 80 of 80 env steps, 4 iterations" in text
    own, earlier = text.split("## Evaluation of the budget it continues")
    assert "1000 steps 9.0 (8.0–10.0)" in own and "1000 steps 7.0 (6.0–8.0)" in earlier


def test_ship_makes_finished_checkpoints_weights_only_and_the_same_agent(two_rooms_path, tmp_path):
    """`card --ship`: a finished stage's checkpoint loses its optimiser, not its policy; a continue from it is refused in one line."""
    from explorenav.learn.card import ship_run
    from explorenav.learn.checkpoint import policy_digest

    recipe = tmp_path / "r.yaml"
    recipe.write_text(CONTINUE_RECIPE)
    house = [f"env.houses=[{two_rooms_path}]"]
    train(recipe, [*house, "ppo.total_steps=20"], tmp_path / "a", progress=False)
    last = tmp_path / "a" / "ppo" / "last.pt"
    before, size = policy_digest(last), last.stat().st_size
    assert torch.load(last, weights_only=True)["optimizer"] is not None
    assert len(ship_run(tmp_path / "a")) == 1 and ship_run(tmp_path / "a") == []  # once
    data = torch.load(last, weights_only=True)
    assert "optimizer" not in data and "rng" not in data and data["counters"]["steps"] == 20
    assert policy_digest(last) == before and last.stat().st_size < size / 2
    out = train(recipe, [*house, "ppo.total_steps=20"], tmp_path / "a", resume=True, progress=False)
    assert out["stages"]["ppo"]["status"] == "done (earlier)"
    with pytest.raises(ExploreNavError, match="weights only .* init_mode continue needs the run's resumable"):
        train(recipe, [*house, "ppo.total_steps=40", f"ppo.init={last}", "ppo.init_mode=continue"], tmp_path / "b", progress=False)
    assert not (tmp_path / "b").exists()


def test_ship_keeps_a_curiosity_run_reward_model_without_its_optimiser(two_rooms_path, tmp_path):
    """A shipped curiosity agent keeps its frozen features and forward model, so its reward can still be studied."""
    from explorenav.learn.card import ship_run

    recipe = tmp_path / "r.yaml"
    recipe.write_text(CONTINUE_RECIPE.replace("init: scratch}", "init: scratch, reward: {kind: curiosity, bump_penalty: false}}"))
    train(recipe, [f"env.houses=[{two_rooms_path}]", "ppo.total_steps=20"], tmp_path / "a", progress=False)
    last = tmp_path / "a" / "ppo" / "last.pt"
    trained = torch.load(last, weights_only=True)["extra"]["curiosity"]
    ship_run(tmp_path / "a")
    shipped = torch.load(last, weights_only=True)
    assert "optimizer" not in shipped and set(shipped["extra"]) == {"curiosity"}
    assert set(shipped["extra"]["curiosity"]) == {"phi", "model", "ret_rms"}  # no "opt"
    for part in ("phi", "model"):
        assert all(torch.equal(trained[part][k], shipped["extra"]["curiosity"][part][k]) for k in trained[part])
    assert shipped["extra"]["curiosity"]["ret_rms"] == trained["ret_rms"]
    # `probe curiosity` rebuilds the reward model from the shipped file: it pays what the trained one paid
    from explorenav.learn.curiosity_probe import Transitions, error_by_group, own_reward_model

    own = own_reward_model(last)
    size = int(shipped["rgb_size"])
    rng = np.random.default_rng(0)
    data = Transitions(rng.integers(0, 256, (6, 2, size, size, 3), dtype=np.uint8), rng.integers(0, 6, (5, 2)), np.zeros((5, 2), bool))
    from explorenav.learn.curiosity import Curiosity
    from explorenav.learn.recipe import CuriosityConfig

    fresh = Curiosity(CuriosityConfig(), 0.999, torch.device("cpu"), size)  # the recipe's curiosity settings: the defaults
    assert error_by_group(own, data, slice(0, 2)) != error_by_group(fresh, data, slice(0, 2))
    fresh.load_state_dict(trained)  # the run's own state, optimiser included
    assert error_by_group(own, data, slice(0, 2)) == error_by_group(fresh, data, slice(0, 2))
    damaged = dict(shipped, extra={"curiosity": {**shipped["extra"]["curiosity"], "model": {}}})  # a foreign reward model
    torch.save(damaged, tmp_path / "damaged.pt")
    with pytest.raises(ExploreNavError, match="damaged.pt: its curiosity reward model does not load"):
        own_reward_model(tmp_path / "damaged.pt")


def test_resume_accepts_a_run_saved_before_a_key_existed(two_rooms_path, tmp_path):
    """A run folder written before `ppo.init_mode` was added resumes: the key's default is what the older code did."""
    recipe = tmp_path / "r.yaml"
    recipe.write_text(CONTINUE_RECIPE)
    house = [f"env.houses=[{two_rooms_path}]"]
    train(recipe, [*house, "ppo.total_steps=20"], tmp_path / "a", progress=False)
    saved = tmp_path / "a" / "recipe.resolved.yaml"
    saved.write_text("".join(line for line in saved.read_text().splitlines(keepends=True) if "init_mode" not in line))
    out = train(recipe, [*house, "ppo.total_steps=20"], tmp_path / "a", resume=True, progress=False)
    assert out["stages"]["ppo"]["status"] == "done (earlier)"
    with pytest.raises(ExploreNavError, match="differs from the one .* at stages.0.clip"):
        train(recipe, [*house, "ppo.total_steps=20", "ppo.clip=0.3"], tmp_path / "a", resume=True, progress=False)


def test_code_version_is_dirty_only_for_code_changes(tmp_path, monkeypatch):
    import subprocess

    import explorenav
    from explorenav.learn.checkpoint import code_version

    def git(*args):
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True)

    (tmp_path / "explorenav").mkdir()
    (tmp_path / "results").mkdir()
    (tmp_path / "explorenav/__init__.py").write_text("x = 1\n")
    (tmp_path / "results/coverage.json").write_text("{}\n")
    git("init", "-q")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "base")
    monkeypatch.setattr(explorenav, "__file__", str(tmp_path / "explorenav/__init__.py"))
    assert code_version().startswith("git:") and not code_version().endswith("-dirty")
    (tmp_path / "results/coverage.json").write_text('{"mean": 1}\n')  # a result, not code
    assert not code_version().endswith("-dirty")
    (tmp_path / "explorenav/__init__.py").write_text("x = 2\n")
    assert code_version().endswith("-dirty")
