"""Training: smoke runs of every recipe, resume after a kill, NaN stops, rewards, env workers, bench."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from test_learn_helpers import FakeDemoDataset, tiny_sets

import explorenav.learn.ppo as ppo_mod
from explorenav.env.explore_env import ExploreNavEnv
from explorenav.errors import ExploreNavError
from explorenav.houses.raster import house_raster
from explorenav.houses.schema import load_house
from explorenav.learn.agent import PolicyAgent
from explorenav.learn.envpool import EnvPool
from explorenav.learn.rewards import ExtrinsicReward
from explorenav.bench import bench_train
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


# -- rewards ----------------------------------------------------------------------------------------
def test_extrinsic_locations_spread_evenly_and_pay_once(two_rooms_path):
    house = load_house(two_rooms_path)
    free_m2 = house_raster(house).traversable_area_m2()
    for density in (1.0, 4.0):
        env = ExtrinsicReward(ExploreNavEnv(houses=(str(two_rooms_path),), max_steps=200), density, 0.5, None, bump_penalty=True)
        obs, info = env.reset(seed=1)
        n = info["extrinsic_locations"]
        assert abs(n - density * free_m2) <= 0.25 * density * free_m2 + 2
        rng = np.random.default_rng(0)
        total, collected0 = 0.0, info["extrinsic_collected"]
        for _ in range(200):
            obs, r, _, _, info = env.step(int(rng.choice([0, 0, 0, 4, 5, 2, 3])))
            total += r
        gained = info["extrinsic_collected"] - collected0
        assert gained > 0 and info["extrinsic_collected"] <= n
        assert total == pytest.approx(gained * 0.2 / density - 0.006 * info["collisions"], abs=1e-6)


def test_curiosity_rewards_and_forward_model_learns():
    from explorenav.learn.curiosity import Curiosity
    from explorenav.learn.recipe import CuriosityConfig

    torch.manual_seed(0)
    cur = Curiosity(CuriosityConfig(feature_size=32, hidden=64, lr=1e-3, batch_size=64), 0.99, torch.device("cpu"), 80)
    rgb = torch.randint(0, 256, (21, 2, 80, 80, 3), dtype=torch.uint8)
    actions = torch.randint(0, 6, (20, 2))
    r, feats = cur.rewards(rgb, actions)
    assert r.shape == (20, 2) and torch.isfinite(r).all() and (r >= 0).all()
    frozen = [p.clone() for p in cur.phi.parameters()]
    losses = [cur.update(feats, actions, torch.Generator().manual_seed(i)) for i in range(30)]
    assert losses[-1] < losses[0]
    assert all(torch.equal(a, b) for a, b in zip(frozen, cur.phi.parameters()))  # the feature space is fixed
    r2, _ = cur.rewards(rgb, actions)
    assert float(r2.mean()) < float(r.mean())  # seen transitions become less surprising


# -- env workers ------------------------------------------------------------------------------------
def test_worker_processes_match_in_process_envs(two_rooms_path):
    kwargs = {"houses": (str(two_rooms_path),), "max_steps": 15}
    keys = ("coarse_map", "fine_map", "rgb", "bump")
    runs = []
    for workers in (0, 2):
        with EnvPool(kwargs, 2, workers, keys=keys) as pool:
            obs, _, infos = pool.reset([5, 6])
            trace = [obs]
            for t in range(15):
                obs, rewards, infos = pool.step([t % 6, (t * 5) % 6])
                trace.append({**obs, "r": rewards})
            runs.append((trace, infos))
    (ta, ia), (tb, ib) = runs
    assert ia == ib
    for a, b in zip(ta, tb):
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert ta[0]["rgb"].shape == (2, 80, 80, 3) and ta[0]["rgb"].dtype == np.uint8


@pytest.mark.parametrize("acting,workers", [("learner", 2), ("workers", 0), ("workers", 2)])
def test_rollout_matches_in_process_learner_rollout(two_rooms_path, tmp_path, acting, workers):
    """Pipelined learner-side acting over 2 workers, and copies of the policy playing in this process or
    in 2 workers, all fill the buffer that the learner acting for 4 in-process episodes fills."""
    from explorenav.learn.ppo import PPOTrainer, episode_seeds
    from explorenav.learn.train import resolve_recipe

    bufs = []
    for mode, w in (("learner", 0), (acting, workers)):
        sets = tiny_sets(two_rooms_path, steps=12, rollouts=2, n_envs=2, bc=False) + [f"ppo.workers={w}", "ppo.init=scratch", f"ppo.acting={mode}"]
        recipe = resolve_recipe(ROOT / "recipes/cpu/rl_map_rgb.yaml", sets)
        trainer = PPOTrainer(recipe, tmp_path / f"{mode}{w}")
        try:
            trainer.open_pool()
            assert len(trainer.pool.groups) == max(w, 1)
            trainer.collect(0)
        finally:
            trainer.close()
        bufs.append(trainer.buf)
    a, b = bufs
    for k in a.obs:
        assert torch.equal(a.obs[k], b.obs[k]), k
    assert torch.equal(a.actions, b.actions) and torch.equal(a.rewards, b.rewards)
    assert len(set(a.actions[:, 0].tolist())) > 1  # a real policy's samples, not one action
    # other batch sizes through the network: equal up to float summation order
    assert torch.allclose(a.values, b.values, atol=1e-5) and torch.allclose(a.logp, b.logp, atol=1e-5)
    assert a.episode_stats == b.episode_stats and len(a.episode_stats) == 4
    # column j = rollout j // 2, env j % 2 keeps its documented reset seed
    env = ExploreNavEnv(houses=(str(two_rooms_path),), max_steps=12)
    for j in range(4):
        obs, _ = env.reset(seed=episode_seeds(0, 0, j // 2, 2)[j % 2])
        assert np.array_equal(obs["rgb"], a.obs["rgb"][0, j].numpy())
    env.close()


def test_sampled_actions_follow_the_softmax_and_their_own_streams():
    from explorenav.learn.acting import sample_actions

    logits = torch.log(torch.tensor([[0.7, 0.1, 0.1, 0.05, 0.05, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]))
    rngs = [np.random.default_rng(1), np.random.default_rng(2)]
    draws = np.array([sample_actions(logits, rngs)[0] for _ in range(4000)])
    freq = np.bincount(draws[:, 0], minlength=6) / len(draws)
    assert np.allclose(freq, [0.7, 0.1, 0.1, 0.05, 0.05, 0.0], atol=0.025)
    assert (draws[:, 1] == 5).all()  # a zero-probability action is never drawn
    _, logp = sample_actions(logits, [np.random.default_rng(3)] * 2)
    assert logp[1] == pytest.approx(0.0)
    # column 0's draws do not depend on what column 1 draws
    again = [sample_actions(logits[:1], [r])[0][0] for r in [np.random.default_rng(1)] for _ in range(4000)]
    assert np.array_equal(np.array(again), draws[:, 0])


def test_worker_failure_is_one_line_error(tmp_path):
    with pytest.raises(ExploreNavError) as err:
        EnvPool({"houses": (str(tmp_path / "missing.json"),), "max_steps": 5}, 1, 1).reset([0])
    assert "env worker failed" in str(err.value) and "\n" not in str(err.value)


def test_bench_train_reports_throughput_and_breakdown(two_rooms_path):
    sets = tiny_sets(two_rooms_path, steps=40, rollouts=1, bc=False)
    out = bench_train(ROOT / "recipes/cpu/il_rl_map_rgb.yaml", sets, steps=40)
    assert out["steps"] == 40 and out["steps_per_s"] > 0
    b = out["breakdown_s"]
    assert b["rollout"] > 0 and b["update"] > 0 and b["env"] > 0 and b["policy"] > 0
    assert abs(b["env"] + b["policy"] - b["rollout"]) < 1e-2
    assert set(out["rollout_frac"]) == {"env", "policy"}
    with pytest.raises(ExploreNavError, match="no ppo stage"):
        bench_train(ROOT / "recipes/cpu/il_map_rgb.yaml", [], steps=10)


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


def test_model_card_reports_the_run_and_its_evaluation(two_rooms_path, tmp_path, demos):
    from explorenav.learn.card import write_model_card

    out = tmp_path / "il_rl"
    train(ROOT / "recipes/cpu/il_rl_map_rgb.yaml", tiny_sets(two_rooms_path), out, demo_dataset=demos, progress=False)
    results = tmp_path / "results"
    label = "il_rl-ppo-last"
    summary = {"task": "coverage", "agent": str(out / "ppo/last.pt"), "episodes": 2, "runs": 3, "steps": 1000,
               "by_eta": {"0.00": {"at": {"500": {"mean": 11.0, "min": 10.0, "max": 12.0},
                                          "1000": {"mean": 21.0, "min": 20.0, "max": 22.5}}}}}  # fmt: skip
    (results / "coverage" / label).mkdir(parents=True)
    (results / "coverage" / label / "summary.json").write_text(json.dumps(summary))
    noise = {"task": "noise", "agent": str(out / "ppo/last.pt"), "episodes": 2, "runs": 3, "steps": 1000,
             "by_eta": {"0.00": {"final": {"mean": 21.0, "min": 20.0, "max": 22.5}},
                        "0.10": {"final": {"mean": 15.5, "min": 14.0, "max": 17.0}}}}  # fmt: skip
    (results / "noise" / label).mkdir(parents=True)
    (results / "noise" / label / "summary.json").write_text(json.dumps(noise))
    (results / "affordance" / label).mkdir(parents=True)
    (results / "affordance" / label / "summary.json").write_text(json.dumps({**summary, "task": "affordance", "by_eta": {"0.00": {"at": {"1000": {"mean": 9.5, "min": 9.0, "max": 10.0}}}}}))
    at = {"1.0": {"top1": 0.25, "top5": 0.5}, "2.0": {"top1": 0.5, "top5": 0.75}}
    localization = {"by_features": {"colour-layout": {"at": at, "houses": 2, "explore_coverage_m2_mean": 30.0,
                                                      "per_house": {"a": {"top1_1m": 0.0}, "b": {"top1_1m": 0.5}}}}}  # fmt: skip
    spl = {"default_radius": "0.20", "houses": 2, "queries": 4, "per_house": {"a": {"with_spl": 0.5}, "b": {"with_spl": 0.9}},
           "no_exploration": {"by_radius": {"0.20": {"spl": 0.6, "success_rate": 0.75}}},
           "with_exploration": {"by_radius": {"0.20": {"spl": 0.7, "success_rate": 1.0}}}}  # fmt: skip
    for task, payload in (("localization", localization), ("spl", spl)):
        (results / task / label).mkdir(parents=True)
        (results / task / label / "summary.json").write_text(json.dumps(payload))
    (out / "NOTES.md").write_text("## Findings\nhand-written")
    text = write_model_card(out, results).read_text()
    bc_rows = (out / "bc/metrics.csv").read_text().splitlines()
    best = max(float(r.split(",")[6]) for r in bc_rows[1:])
    assert f"best {best:.3f}" in text and "ppo: 160 of 160 env steps" in text
    assert "1000 steps 21.0 (20.0–22.5)" in text and "2 episodes × 3 runs" in text
    assert "η=0.00: 21.0 (20.0–22.5), η=0.10: 15.5 (14.0–17.0)" in text
    assert "doors drawn but passable, 2 episodes × 3 runs (m², mean and min–max over runs): 1000 steps 9.5 (9.0–10.0)" in text
    assert "within 1 m 0.250 / 0.500, within 2 m 0.500 / 0.750; top-1 within 1 m per house 0.00–0.50" in text
    assert "success within 0.20 m (2 test houses, 4 queries): 0.700 (per house 0.500–0.900; without exploration 0.600)" in text
    assert text.rstrip().endswith("hand-written") and "bc (done), ppo (done)" in text
    with pytest.raises(ExploreNavError, match="not a training run folder"):
        write_model_card(tmp_path / "nowhere", results)


def test_model_card_training_curve_is_window_means_of_the_metrics():
    """Columns every 100 iterations, each the mean of 25, plus the last 25; a metric the run does not log has no row."""
    from explorenav.learn.card import _ppo_lines

    keys = ("true_coverage_m2", "reward_mean", "collisions", "entropy", "explained_variance")
    rows = [{"iteration": str(i), "steps": str(i * 2000), "time_s": str(i * 10.0), "steps_per_s": str(100 + i % 7),
             **{k: str(float(i)) for k in keys}} for i in range(1, 231)]  # fmt: skip
    text = "\n".join(_ppo_lines(rows, 460_000))
    assert "| iterations | 1–25 | 101–125 | 201–225 | 206–230 |" in text
    assert "| true coverage, m² | 13.0 | 113.0 | 213.0 | 218.0 |" in text
    assert "| collisions per episode | 13.0 | 113.0 | 213.0 | 218.0 |" in text
    assert "locations collected" not in text and "curiosity" not in text
    assert "per iteration median 103, 100–106" in text
    assert "| iterations | 1–25 | 101–125 | 201–225 |" in "\n".join(_ppo_lines(rows[:225], None))  # no repeated last column
    short = "\n".join(_ppo_lines(rows[:24], None))  # too short for one window: first and last 10 iterations instead
    assert "iterations |" not in short and "first 5.5 m², last 19.5 m²" in short
    assert "first 5.5" not in text  # the table says it when there is one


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
