"""Behavioural cloning on a real (tiny) replayed demo dataset, with and without loader processes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import save, two_rooms

from explorenav.demos.dataset import DemoDataset
from explorenav.demos.generate import generate_demos
from explorenav.demos.replay import replay_demos
from explorenav.demos.schema import write_demos
from explorenav.learn.demo_stream import WindowStream
from explorenav.learn.train import train

torch.set_num_threads(1)

RECIPE = """
seed: 1
env: {max_steps: 40}
model: {variant: map_rgb, encoder: small, use_bump: true}
stages:
  - {kind: bc, epochs: 2, batch_windows: 2, window_segments: 2, torch_threads: 1}
"""


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("bcdemos")
    houses = root / "houses"
    save(two_rooms(), houses)
    demos = generate_demos(houses, count=3, seed=0, workers=1, max_steps=110)
    write_demos(root / "demos.jsonl", demos)
    replay_demos(root / "demos.jsonl", houses, root / "dataset", workers=1, val_fraction=0.4)
    return root / "dataset", houses / "two_rooms.json"


def test_window_stream_order_does_not_depend_on_loader_workers(dataset):
    path, _ = dataset
    ds = DemoDataset(path)
    ref = [w["action"].tolist() for w in WindowStream(ds, str(path), "train", 2, 20, seed=5, workers=0)]
    assert len(ref) == ds.num_windows("train", 2, 20) > 2
    for workers in (2, 3):
        got = [w["action"].tolist() for w in WindowStream(ds, str(path), "train", 2, 20, seed=5, workers=workers)]
        assert got == ref


def test_bc_on_replayed_demos(dataset, tmp_path):
    path, house = dataset
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    sets = [f"env.houses=[{house}]", f"bc.demos={path}"]
    train(recipe, sets, tmp_path / "a", progress=False)
    train(recipe, sets + ["bc.loader_workers=2"], tmp_path / "b", progress=False)
    rows = [json.loads(x) for x in (tmp_path / "a/bc/metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in rows] == [1, 2]
    assert rows[-1]["val_steps"] > 0 and 0 <= rows[-1]["val_accuracy"] <= 1 and rows[-1]["train_loss"] > 0
    a = torch.load(tmp_path / "a/bc/last.pt", weights_only=True)["model"]
    b = torch.load(tmp_path / "b/bc/last.pt", weights_only=True)["model"]
    assert all(torch.equal(a[k], b[k]) for k in a)  # loader processes change nothing but speed


def test_bc_nan_loss_stops_in_epoch_two_and_keeps_epoch_one(dataset, tmp_path, monkeypatch):
    import torch.nn.functional as F

    from explorenav.errors import ExploreNavError
    from explorenav.learn import bc as bc_mod

    path, house = dataset
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    sets = [f"env.houses=[{house}]", f"bc.demos={path}"]
    train(recipe, sets, tmp_path / "ok", progress=False)  # how many updates one epoch makes
    per_epoch = json.loads((tmp_path / "ok/bc/metrics.jsonl").read_text().splitlines()[0])["updates"]
    calls = {"n": 0}
    real = F.cross_entropy

    def poisoned(*args, **kw):
        calls["n"] += 1
        out = real(*args, **kw)
        return out * float("nan") if calls["n"] > per_epoch else out

    monkeypatch.setattr(bc_mod.F, "cross_entropy", poisoned)
    with pytest.raises(ExploreNavError) as err:
        train(recipe, sets, tmp_path / "run", progress=False)
    msg = str(err.value)
    assert "nan" in msg and "epoch 2" in msg and "last good checkpoint" in msg and "\n" not in msg
    data = torch.load(tmp_path / "run/bc/last.pt", weights_only=True)
    assert data["counters"]["epoch"] == 1
    assert all(torch.isfinite(v).all() for v in data["model"].values() if v.is_floating_point())


def test_bench_bc_reports_samples_and_breakdown(dataset, tmp_path):
    from explorenav.errors import ExploreNavError
    from explorenav.bench import bench_bc

    path, house = dataset
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    out = bench_bc(recipe, [f"env.houses=[{house}]", f"bc.demos={path}"], updates=3, val_windows=1)
    assert out["updates"] == 3 and out["samples"] > 0 and out["samples_per_s"] > 0
    assert out["breakdown_s"]["train"] > 0 and out["val_samples"] > 0
    with pytest.raises(ExploreNavError, match="no bc stage"):
        bench_bc(Path(__file__).parents[1] / "recipes/cpu/rl_map_rgb.yaml", [], updates=1)


def test_windows_decode_only_the_images_a_model_reads(dataset):
    path, _ = dataset
    full = next(iter(DemoDataset(path).windows("train", 2, 20, rng=None)))
    only_rgb = next(iter(DemoDataset(path).windows("train", 2, 20, rng=None, image_keys=("rgb",))))
    assert set(only_rgb) == {"rgb", "bump", "action", "mask"} and set(full) >= {"coarse_map", "fine_map"}
    assert all((only_rgb[k] == full[k]).all() for k in only_rgb)
    for workers in (0, 2):
        got = [w["rgb"].sum() for w in WindowStream(DemoDataset(path), str(path), "train", 2, 20, seed=3, workers=workers, image_keys=("rgb",))]
        assert got == [w["rgb"].sum() for w in DemoDataset(path).windows("train", 2, 20, rng=np.random.default_rng(3))]


def test_bc_refuses_demos_replayed_with_other_doors_before_writing(dataset, tmp_path):
    """Passable-door replays train only a recipe whose env draws passable doors, and open ones only an open-door recipe."""
    from explorenav.errors import ExploreNavError

    path, house = dataset
    passable = tmp_path / "passable"
    replay_demos(path.parent / "demos.jsonl", house.parent, passable, workers=1, val_fraction=0.4, door_mode="passable")
    assert DemoDataset(passable).door_modes() == {"passable"} and DemoDataset(path).door_modes() == {"open"}
    recipe = tmp_path / "r.yaml"
    recipe.write_text(RECIPE)
    for demos, mode in ((passable, "open"), (path, "passable")):
        with pytest.raises(ExploreNavError, match=f"bc.demos: demo dataset {demos} was replayed with door_mode .*, but env.door_mode is {mode}"):
            train(recipe, [f"env.houses=[{house}]", f"bc.demos={demos}", f"env.door_mode={mode}"], tmp_path / "run", progress=False)
        assert not (tmp_path / "run").exists()
    train(recipe, [f"env.houses=[{house}]", f"bc.demos={passable}", "env.door_mode=passable", "bc.epochs=1"], tmp_path / "ok", progress=False)
    assert (tmp_path / "ok" / "bc" / "best.pt").is_file()
