"""The downstream task: SPL, shortest paths, localisation matching, the query set, the orchestration."""

from __future__ import annotations

import json
import math
import os
from dataclasses import replace

import numpy as np
import pytest
from conftest import box_room, save, two_rooms

from explorenav.errors import ExploreNavError
from explorenav.figures.downstream import draw_downstream_figures
from explorenav.houses.world import World
from explorenav.planning.geodesic import geodesic_distance_m, plan_path
from explorenav.tasks.downstream import DownstreamSetup, load_query_set, make_query_set, run_localization, run_spl
from explorenav.navigation import GoalNavigator
from explorenav.tasks.downstream.localize import localization_errors, make_extractor, nearest_neighbours, success_curve
from explorenav.tasks.downstream.navigate import episode_spl, navigate, spl, summarise_episodes
from explorenav.tasks.downstream.queries import shortest_path_m, true_traversable


def corner_door_house():
    """Rooms [0,4]x[0,3] and [4,8]x[0,3]; the 0.9 m door in the wall x = 4 spans y in [1.95, 2.85]."""
    return two_rooms(door_y_m=2.4, name="corner_door")


# -- SPL ---------------------------------------------------------------------------------------------
def test_spl_by_hand():
    # l / max(p, l): a detour is penalised, a path shorter than l (stopping short) is not rewarded
    assert episode_spl(True, 2.0, 2.5) == pytest.approx(0.8)
    assert episode_spl(True, 2.0, 1.75) == 1.0
    assert episode_spl(False, 2.0, 2.0) == 0.0  # a failure contributes 0, however short its path
    assert spl([1, 1, 0], [2.0, 4.0, 3.0], [2.5, 4.0, 0.5]) == pytest.approx((0.8 + 1.0 + 0.0) / 3)
    with pytest.raises(ValueError):
        spl([], [], [])


def test_straight_line_episode_spl_matches_hand_computation():
    from explorenav.camera import CameraModel
    from explorenav.sim.simulator import Simulator

    house = box_room()
    start, goal = (0.8, 2.0, 0.0), (3.0, 2.0)
    trav, spec = true_traversable(World(house))
    ell = shortest_path_m(trav, spec, start[:2], goal)
    assert ell == pytest.approx(2.2, abs=0.03)  # straight line between the two cells' centres
    sim = Simulator(World(house, "open"), CameraModel())
    try:
        r = navigate(sim, GoalNavigator(goal), start, radii_m=(0.35, 0.5, 1.0), max_steps=50)
        # facing the goal: forward steps of 0.25 m until within 0.35 m: 2.2 - 0.25 k <= 0.35 -> k = 8
        # (turns, if any, to line up with the 0.1 m planning cells add steps but no path)
        assert r.path_m == pytest.approx(2.0) and r.collisions == 0 and r.steps <= 10
        assert r.final_distance_m == pytest.approx(0.2, abs=0.05)
        assert r.arrivals["0.50"]["path_m"] == 1.75 and r.arrivals["1.00"]["path_m"] == 1.25
        ep = {"geodesic_m": ell, **r.to_json()}
        s = summarise_episodes([ep], (0.35, 0.5, 1.0))["by_radius"]
        assert s["0.35"]["spl"] == pytest.approx(round(ell / max(2.0, ell), 4))
        assert s["0.35"]["path_ratio_mean"] == pytest.approx(2.0 / ell, abs=1e-4)
        # the same episode cut off after 3 steps fails and contributes 0
        failed = navigate(sim, GoalNavigator(goal), start, radii_m=(0.35,), max_steps=3)
        assert failed.steps == 3 and failed.arrivals["0.35"] is None
        both = summarise_episodes([ep, {"geodesic_m": ell, **failed.to_json()}], (0.35,))["by_radius"]["0.35"]
        assert both["success_rate"] == 0.5 and both["spl"] == pytest.approx(s["0.35"]["spl"] / 2, abs=1e-4)
    finally:
        sim.close()


def test_navigator_plan_layer_is_the_pooled_map():
    """The incremental 0.1 m planning layer (fused frames and a pasted prior) equals max-pooling the whole map."""
    from explorenav.agents.frontier_tuned import FrontierAgent
    from explorenav.navigation import PLAN_FACTOR
    from explorenav.navigation.planning_map import block_max
    from explorenav.camera import CameraModel
    from explorenav.sim.simulator import Simulator

    rng = np.random.default_rng(0)
    fine = rng.integers(0, 3, (24, 36)).astype(np.uint8)
    assert np.array_equal(block_max(fine, 2), fine.reshape(12, 2, 18, 2).max(axis=(1, 3)))
    assert np.array_equal(block_max(fine, 3), fine.reshape(8, 3, 12, 3).max(axis=(1, 3)))
    assert not isinstance(GoalNavigator((1.0, 1.0)), FrontierAgent)  # it composes the navigation parts only
    house = corner_door_house()
    sim = Simulator(World(house, "open"), CameraModel())
    try:
        first = GoalNavigator((6.0, 0.6))
        r = navigate(sim, first, (2.0, 0.6, 0.0), max_steps=60)
        second = GoalNavigator((2.0, 0.6), first.map.occupancy.labels, first.map.occupancy.spec)
        navigate(sim, second, (6.0, 0.6, math.pi), max_steps=5)
    finally:
        sim.close()
    assert r.arrivals["0.35"] is not None
    for nav in (first, second):
        s, f = nav.map.spec, PLAN_FACTOR
        whole = nav.map.occupancy.labels[: s.rows * f, : s.cols * f].reshape(s.rows, f, s.cols, f).max(axis=(1, 3))
        assert np.array_equal(nav.map.pooled, whole)
        rows, cols = np.nonzero(whole)
        assert nav.map.seen_box == (rows.min(), cols.min(), rows.max() + 1, cols.max() + 1)


def test_banded_goal_field_gives_the_full_fields_path():
    from explorenav.planning.geodesic import distance_field, path_from_field

    trav, spec = true_traversable(World(corner_door_house()))
    # through the door, well inside the band; just behind the wall, ~3.4 m round it: beyond the band
    for start, goal, banded_expected in (((2.0, 0.6), (6.0, 0.6), True), ((3.7, 0.3), (4.3, 0.3), False)):
        nav = GoalNavigator(goal)
        dist_m, banded = nav._goal_field(trav, spec, *start)
        full = distance_field(trav, spec, start)
        assert banded == banded_expected
        assert np.array_equal(dist_m[np.isfinite(dist_m)], full[np.isfinite(dist_m)])
        assert path_from_field(dist_m, spec, goal) == path_from_field(full, spec, goal)


def test_geodesic_around_a_wall_matches_planner():
    house = corner_door_house()
    trav, spec = true_traversable(World(house))
    start, goal = (2.0, 0.6), (6.0, 0.6)
    ell = shortest_path_m(trav, spec, start, goal)
    assert ell == geodesic_distance_m(trav, spec, start, goal)
    path = plan_path(trav, spec, start, goal)
    length = sum(math.dist(a, b) for a, b in zip(path, path[1:]))
    assert length == pytest.approx(ell, rel=0.05)  # the read-back path is as long as the field says
    assert max(y for _, y in path) > 1.95  # it goes through the door, not the wall
    # Analytic: tangent to a 0.15 m circle round each door jamb corner (x = 3.95 and 4.05, y = 1.95).
    d = math.hypot(1.95, 1.35)
    phi = math.atan2(1.35, 1.95) + math.asin(0.15 / d)
    analytic = 2 * (math.sqrt(d * d - 0.15**2) + 0.15 * phi) + 0.1
    assert ell == pytest.approx(analytic, abs=0.08)
    assert ell > 4.8  # far longer than the 4 m straight line through the wall


# -- localisation ------------------------------------------------------------------------------------
def test_nearest_neighbour_finds_planted_match():
    rng = np.random.default_rng(0)
    db = rng.normal(size=(200, 32))
    db_xy = rng.uniform(0, 20, size=(200, 2))
    # top-1: noisy copies of two database rows
    q = db[[17, 123]] * 3.0 + 0.01 * rng.normal(size=(2, 32))  # scale does not matter to cosine
    idx, sim = nearest_neighbours(q, db, k=5)
    assert idx[:, 0].tolist() == [17, 123] and np.all(sim[:, 0] > 0.99) and np.all(np.diff(sim, axis=1) <= 0)
    err = localization_errors(db_xy[[17, 123]], db_xy, idx)
    assert np.allclose(err[:, 0], 0.0)
    # top-5 only: a decoy far away is most similar, the planted match ranks third
    onehot = np.eye(10)
    xy = np.array([[10.0 * i, 0.0] for i in range(10)])
    query = np.zeros((1, 10))
    query[0, [0, 1, 2, 3, 4, 5]] = [0.9, 0.7, 0.5, 0.3, 0.2, 0.1]
    idx, _ = nearest_neighbours(query, onehot, k=5)
    assert idx[0].tolist() == [0, 1, 2, 3, 4]
    err = localization_errors(xy[[2]], xy, idx)  # the goal is where item 2 is
    top1, top5 = err[:, 0], err.min(axis=1)
    assert top1[0] == 20.0 and top5[0] == 0.0
    assert success_curve(top1, (0.0, 1.0, 25.0)) == [0.0, 0.0, 1.0]
    assert success_curve(top5, (0.0, 1.0, 25.0)) == [1.0, 1.0, 1.0]


def test_missing_imagenet_weights_is_a_clear_error(tmp_path):
    with pytest.raises(ExploreNavError, match="resnet18-imagenet need ImageNet weights: pass --weights"):
        make_extractor("resnet18-imagenet")
    with pytest.raises(ExploreNavError, match="no such file"):
        make_extractor("resnet18-imagenet", tmp_path / "nope.pth")
    with pytest.raises(ExploreNavError, match="unknown features"):
        make_extractor("sift")
    # the orchestration fails the same way before doing any work
    with pytest.raises(ExploreNavError, match="need ImageNet weights"):
        run_localization("random", DownstreamSetup(results=tmp_path, queries_file=tmp_path / "q.json"), features="resnet18-imagenet")
    assert not (tmp_path / "q.json").exists()


# -- the query set and the orchestration -------------------------------------------------------------
@pytest.fixture
def one_house(tmp_path):
    houses = tmp_path / "houses"
    houses.mkdir()
    save(box_room(), houses)
    return houses


def test_queries_are_identical_across_runs(one_house, tmp_path):
    a = make_query_set(one_house, queries_per_house=6, seed=3)
    b = make_query_set(one_house, queries_per_house=6, seed=3)
    assert a == b
    assert make_query_set(one_house, queries_per_house=6, seed=4)["houses"][0]["queries"] != a["houses"][0]["queries"]
    qs = a["houses"][0]["queries"]
    assert len(qs) == 6 and all(q["geodesic_m"] >= 1.0 for q in qs)
    assert all(0.2 <= q["goal_pose"][0] <= 3.8 and 0.2 <= q["goal_pose"][1] <= 3.8 for q in qs)  # inside, clear of walls
    path = tmp_path / "q.json"
    from explorenav.io import write_json_atomic

    write_json_atomic(path, a)
    assert load_query_set(path) == a


def test_run_localization_and_spl_resume_and_figures(one_house, tmp_path):
    root = tmp_path / "results"
    common = DownstreamSetup(results=root, workers=1, queries=2, queries_file=tmp_path / "q.json", house_dir=one_house, explore_steps=40)
    loc = run_localization("straight", common)
    e = loc["by_features"]["colour-layout"]
    assert e["houses"] == 1 and e["queries"] == 2 and e["experience_frames_mean"] == 41
    assert 0.0 <= e["at"]["1.0"]["top1"] <= e["at"]["1.0"]["top5"] <= 1.0
    assert len(e["curve"]["top1"]) == 51 and e["curve"]["top5"][-1] >= e["curve"]["top1"][-1]
    explore_file = root / "downstream_explore" / "straight" / "box.npz"
    house_file = root / "localization" / "straight" / "colour-layout" / "box.json"
    assert explore_file.exists() and house_file.exists()
    spl_sum = run_spl("straight", common, max_steps=150)
    assert spl_sum["queries"] == 2 and set(spl_sum["with_exploration"]["by_radius"]) == {"0.20", "0.35", "0.50", "1.00"}
    w, n = spl_sum["with_exploration"]["by_radius"]["0.35"], spl_sum["no_exploration"]["by_radius"]["0.35"]
    assert w["success_rate"] == 1.0 and n["success_rate"] == 1.0 and 0.5 < w["spl"] <= 1.0
    none_file = root / "spl" / "no-exploration" / "box.json"
    stamps = {p: os.stat(p).st_mtime_ns for p in (explore_file, house_file, none_file)}
    # a re-run reuses everything (one exploration serves both tasks) and rewrites the same summaries
    summaries = {p: p.read_bytes() for p in (root / "localization" / "straight" / "summary.json", root / "spl" / "straight" / "summary.json")}
    assert run_localization("straight", common)["houses_run_now"] == 1  # the run that made the results
    run_spl("straight", common, max_steps=150)
    assert all(os.stat(p).st_mtime_ns == t for p, t in stamps.items())
    assert all(p.read_bytes() == b for p, b in summaries.items())
    assert json.loads((root / "spl" / "straight" / "summary.json").read_text())["max_steps"] == 150
    # a damaged localization summary holds other feature sets' results: refused in one line, not dropped
    loc_summary = root / "localization" / "straight" / "summary.json"
    kept_summary = loc_summary.read_bytes()
    loc_summary.write_text("[]")
    with pytest.raises(ExploreNavError, match="not a localization summary .*move it away") as err:
        run_localization("straight", common)
    assert "\n" not in str(err.value) and loc_summary.read_text() == "[]"
    loc_summary.unlink()  # moved away: rebuilt from the kept per-house results
    assert run_localization("straight", common)["houses_run_now"] == 0 and loc_summary.read_bytes() != b"[]"
    loc_summary.write_bytes(kept_summary)
    # a damaged exploration cache is explored again, never a traceback
    import numpy as np

    from explorenav.tasks.downstream.exploration import explore
    from explorenav.tasks.downstream.queries import load_query_set

    entry = load_query_set(tmp_path / "q.json")["houses"][0]
    kept = explore("straight", entry, 40, explore_file)
    assert os.stat(explore_file).st_mtime_ns == stamps[explore_file]  # read from the cache
    for damage in ("meta not an object", "spec too short", "truncated"):
        if damage == "truncated":
            explore_file.write_bytes(explore_file.read_bytes()[:100])
        else:
            spec = np.array([0.0, 0.0, 0.1, 4, 4]) if damage == "meta not an object" else np.array([0.0])
            with open(explore_file, "wb") as f:
                np.savez(f, poses=kept.poses, labels=kept.labels, spec=spec, meta=np.array("[1]"))
        again = explore("straight", entry, 40, explore_file)
        assert np.array_equal(again.poses, kept.poses) and again.meta["key"] == kept.meta["key"], damage
    with pytest.raises(ExploreNavError, match="--queries must be between 1 and 50"):
        run_spl("straight", replace(common, queries=51))
    with pytest.raises(ExploreNavError, match="unknown agent"):
        run_spl("nobody", common)
    # --out keeps the no-exploration episodes beside it, away from the shared results
    mine = run_spl("straight", replace(common, out=tmp_path / "elsewhere" / "mine"), max_steps=150)
    assert mine["no_exploration"]["by_radius"] == spl_sum["no_exploration"]["by_radius"] and (tmp_path / "elsewhere" / "no-exploration" / "box.json").exists()
    assert (tmp_path / "elsewhere" / "mine" / "explore" / "box.npz").exists()  # with --out, the exploration cache is kept under it
    assert os.stat(none_file).st_mtime_ns == stamps[none_file]
    with pytest.raises(ExploreNavError, match="for the no-exploration results"):
        run_spl("straight", replace(common, out=tmp_path / "elsewhere" / "no-exploration"))
    figs = draw_downstream_figures(root, tmp_path / "figs")
    assert all(isinstance(v, list) for v in figs.values()), figs
    assert {p.name for v in figs.values() for p in v} >= {"localization_success.png", "localization_success.pdf", "localization_success.csv", "spl_table.png", "spl_table.pdf", "spl_table.csv"}
    assert isinstance(draw_downstream_figures(tmp_path / "empty", tmp_path / "figs2")["spl_table"], str)


def test_exploration_key_names_a_checkpoint_by_content_and_action_mode(tmp_path):
    """PATH#argmax used to crash here (the raw spec was hashed as a path)."""
    from explorenav.tasks.downstream import explore_key

    import torch

    from explorenav.learn.checkpoint import save_checkpoint

    from explorenav.learn.policy import PolicyNet
    from explorenav.learn.recipe import ModelConfig

    cfg = ModelConfig(variant="map", encoder="small")
    net = PolicyNet(cfg, rgb_size=80, load_pretrained=False)
    payload = {"model_config": cfg.model_dump(mode="json"), "model": net.state_dict()}
    ckpt = tmp_path / "run" / "ppo" / "last.pt"
    save_checkpoint(ckpt, {**payload, "counters": {"elapsed_s": 1.0}})
    entry = {"house_sha256": "h", "explore_start": [0.0, 0.0, 0.0], "explore_seed": 1}
    sampled = explore_key(str(ckpt), entry, 10, "open")
    greedy = explore_key(f"{ckpt}#argmax", entry, 10, "open")
    assert greedy["agent"]["action_mode"] == "argmax" and sampled["agent"]["action_mode"] == "sample"
    assert greedy["agent"]["policy_sha256"] == sampled["agent"]["policy_sha256"]
    save_checkpoint(ckpt, {**payload, "counters": {"elapsed_s": 9.0}})
    assert explore_key(str(ckpt), entry, 10, "open") == sampled  # the same policy, whatever else the file holds
    with torch.no_grad():
        next(net.parameters()).add_(1.0)
    save_checkpoint(ckpt, {**payload, "model": net.state_dict()})
    assert explore_key(str(ckpt), entry, 10, "open") != sampled  # same path, new weights: explored again


def test_localization_on_the_training_split_keeps_its_own_queries_and_results(tmp_path, monkeypatch):
    """--split train: a method is chosen on training houses, with their own query set, never the test houses'."""
    from typer.testing import CliRunner

    from explorenav.cli import app

    monkeypatch.chdir(tmp_path)
    save(box_room(), tmp_path / "data" / "houses" / "train")
    args = ["eval", "--task", "localization", "--agent", "straight", "--split", "train", "--houses", "1", "--queries", "2", "--workers", "1", "--json"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    assert (tmp_path / "data/episodes/train_downstream.json").is_file() and not (tmp_path / "data/episodes/test_downstream.json").exists()
    summary = json.loads((tmp_path / "results/localization_train/straight/summary.json").read_text())
    assert summary["by_features"]["colour-layout"]["queries"] == 2


def test_a_house_id_that_would_write_outside_the_results_folder_is_refused(one_house, tmp_path):
    """A query set edited by hand (its house ids are not pinned by the house hashes): no task writes outside its folders."""
    from explorenav.io import write_json_atomic
    from explorenav.tasks.downstream import plan_localization, plan_spl

    qset = make_query_set(one_house, queries_per_house=2)
    qset["houses"][0]["house_id"] = "../../../../../../../tmp/x"
    write_json_atomic(tmp_path / "q.json", qset)
    setup = DownstreamSetup(results=tmp_path / "results", workers=1, queries_file=tmp_path / "q.json", house_dir=one_house)
    for plan in (plan_localization, plan_spl):
        with pytest.raises(ExploreNavError, match=r"x\.(json|npz): outside its output folder") as err:
            plan("straight", setup)
        assert "\n" not in str(err.value)
    assert not (tmp_path / "results").exists()


def test_the_query_set_is_built_for_the_houses_asked_and_grows_unchanged(tmp_path):
    """eval --task spl --houses 1 builds one house's queries, and says so; asking for more adds the rest."""
    import io

    from rich.console import Console

    from explorenav.tasks.downstream import ensure_query_set

    houses = tmp_path / "houses"
    save(box_room(), houses)
    save(two_rooms(), houses)
    path, said = tmp_path / "q.json", io.StringIO()
    one = ensure_query_set(path, houses, Console(file=said, width=200), houses=1)
    assert [h["house_id"] for h in one["houses"]] == ["box"] and "for houses 1-1 of" in said.getvalue()
    both = ensure_query_set(path, houses, Console(file=said, width=200), houses=2)
    assert both["houses"][0] == one["houses"][0] and "for houses 2-2 of" in said.getvalue()
    assert both == make_query_set(houses)  # the same set as built at once
    with pytest.raises(ExploreNavError, match="--houses must be between 1 and 2"):
        ensure_query_set(path, houses, houses=3)


def test_a_fresh_clone_s_plan_counts_shipped_results_without_the_query_set(tmp_path, monkeypatch):
    """The query set is not shipped: the plan checks each house file by where its queries come from, builds nothing,
    and `study run` runs nothing; a changed house makes the job not done."""
    from typer.testing import CliRunner

    from explorenav.cli import app
    from explorenav.study.runner import plan, run
    from explorenav.study.spec import load_study

    monkeypatch.chdir(tmp_path)
    assert CliRunner().invoke(app, ["houses", "generate", "--split", "test", "--count", "1"]).exit_code == 0
    setup = DownstreamSetup(workers=1, houses=1, queries=2, explore_steps=40)  # short: the plan reads the results, it does not explore
    run_localization("straight", setup)
    run_spl("straight", setup)
    (tmp_path / "study.yaml").write_text(
        "name: fresh\nsetup: {houses: {seed: 0, train: 1, test: 1}, demos: null}\ntrainings: []\nfigures: null\nevaluations:\n"
        "  - {task: localization, agents: [straight], houses: 1, queries: 2, workers: 1}\n  - {task: spl, agents: [straight], houses: 1, queries: 2, workers: 1}\n"
    )
    study = load_study(tmp_path / "study.yaml")
    states = lambda: {p.job.id: p.state for p in plan(study) if p.job.kind in ("spl", "localization")}  # noqa: E731
    assert {s.name for s in states().values()} == {"done"}  # with the query set
    queries = tmp_path / "data/episodes/test_downstream.json"
    queries.unlink()  # a fresh clone: no query set
    assert {s.name for s in states().values()} == {"done"} and not queries.exists()
    outcome = run(study, say=lambda _line: None, only=("localization/", "spl/"))
    assert outcome["ran"] == [] and not queries.exists()
    assert CliRunner().invoke(app, ["houses", "generate", "--split", "test", "--count", "1", "--seed", "7"]).exit_code == 0  # the house changed
    changed = states()
    assert changed["localization/straight"].name == "ready" and changed["localization/straight"].detail == "query set to build; 1 of 1 houses to run"
